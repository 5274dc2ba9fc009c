#include "runtime/npy.h"

#include <bit>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <string_view>

#include "taihri/error.h"

namespace taihri {

static_assert(std::endian::native == std::endian::little,
              "the .npy reader hands out little-endian data as native values");

namespace {

constexpr uint8_t kMagic[] = {0x93, 'N', 'U', 'M', 'P', 'Y'};

size_t itemsize(NpyDtype dtype) {
  switch (dtype) {
    case NpyDtype::Float32: return 4;
    case NpyDtype::Int64: return 8;
    case NpyDtype::Int32: return 4;
  }
  throw Error("unknown npy dtype " + std::to_string(static_cast<int>(dtype)));
}

// The header is a Python dict literal; only the subset numpy writes is accepted: string keys, and
// values that are strings, True/False or tuples of non-negative integers.
class HeaderParser {
 public:
  HeaderParser(std::string_view text, const std::string& source) : text_(text), source_(source) {}

  struct Value {
    enum Kind { String, Bool, Tuple } kind;
    std::string string;
    bool boolean = false;
    std::vector<int64_t> tuple;
  };

  std::map<std::string, Value> parse_dict() {
    std::map<std::string, Value> dict;
    expect('{');
    while (true) {
      skip_spaces();
      if (peek() == '}') break;
      const std::string key = parse_string();
      expect(':');
      if (!dict.emplace(key, parse_value()).second) fail("repeats the key '" + key + "'");
      skip_spaces();
      if (peek() == ',') {
        ++pos_;
        continue;
      }
      if (peek() != '}') fail("expects ',' or '}' after the value of '" + key + "'");
    }
    ++pos_;
    skip_spaces();
    if (pos_ != text_.size()) fail("has text after the closing '}'");
    return dict;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw Error(source_ + ": npy header " + what + " (at offset " + std::to_string(pos_) + ")");
  }
  char peek() const { return pos_ < text_.size() ? text_[pos_] : '\0'; }
  void skip_spaces() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\n')) ++pos_;
  }
  void expect(char c) {
    skip_spaces();
    if (peek() != c) fail(std::string("expects '") + c + "'");
    ++pos_;
  }
  std::string parse_string() {
    skip_spaces();
    const char quote = peek();
    if (quote != '\'' && quote != '"') fail("expects a quoted string");
    const size_t end = text_.find(quote, pos_ + 1);
    if (end == std::string_view::npos) fail("has an unterminated string");
    std::string s(text_.substr(pos_ + 1, end - pos_ - 1));
    pos_ = end + 1;
    return s;
  }
  int64_t parse_integer() {
    skip_spaces();
    if (peek() < '0' || peek() > '9') fail("expects a non-negative integer in the shape");
    int64_t v = 0;
    while (peek() >= '0' && peek() <= '9') {
      const int digit = peek() - '0';
      if (v > (std::numeric_limits<int64_t>::max() - digit) / 10) fail("has a dimension too large");
      v = v * 10 + digit;
      ++pos_;
    }
    return v;
  }
  Value parse_value() {
    skip_spaces();
    Value v{Value::String, {}, false, {}};
    if (peek() == '\'' || peek() == '"') {
      v.string = parse_string();
    } else if (text_.substr(pos_, 4) == "True") {
      v.kind = Value::Bool;
      v.boolean = true;
      pos_ += 4;
    } else if (text_.substr(pos_, 5) == "False") {
      v.kind = Value::Bool;
      pos_ += 5;
    } else if (peek() == '(') {
      v.kind = Value::Tuple;
      ++pos_;
      skip_spaces();
      while (peek() != ')') {
        v.tuple.push_back(parse_integer());
        skip_spaces();
        if (peek() == ',') {
          ++pos_;
          skip_spaces();
        } else if (peek() != ')') {
          fail("expects ',' or ')' in the shape");
        }
      }
      ++pos_;
    } else {
      fail("has a value that is not a string, a boolean or a tuple");
    }
    return v;
  }

  std::string_view text_;
  const std::string& source_;
  size_t pos_ = 0;
};

}  // namespace

std::string_view npy_dtype_name(NpyDtype dtype) {
  switch (dtype) {
    case NpyDtype::Float32: return "float32";
    case NpyDtype::Int64: return "int64";
    case NpyDtype::Int32: return "int32";
  }
  return "unknown";
}

int64_t NpyArray::num_elements() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

std::vector<float> NpyArray::to_float32() const {
  if (dtype != NpyDtype::Float32) {
    throw Error("npy array is " + std::string(npy_dtype_name(dtype)) + ", not float32");
  }
  std::vector<float> out(data.size() / sizeof(float));
  std::memcpy(out.data(), data.data(), out.size() * sizeof(float));
  return out;
}

std::vector<int64_t> NpyArray::to_int64() const {
  if (dtype == NpyDtype::Int64) {
    std::vector<int64_t> out(data.size() / sizeof(int64_t));
    std::memcpy(out.data(), data.data(), out.size() * sizeof(int64_t));
    return out;
  }
  if (dtype == NpyDtype::Int32) {
    std::vector<int64_t> out(data.size() / sizeof(int32_t));
    for (size_t i = 0; i < out.size(); ++i) {
      int32_t v;
      std::memcpy(&v, data.data() + i * sizeof(v), sizeof(v));
      out[i] = v;
    }
    return out;
  }
  throw Error("npy array is " + std::string(npy_dtype_name(dtype)) + ", not an integer type");
}

NpyArray parse_npy(std::span<const uint8_t> bytes, const std::string& source) {
  if (bytes.size() < sizeof(kMagic) + 2 || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    throw Error(source + ": not an npy file (bad magic)");
  }
  const uint8_t major = bytes[6];
  if (major < 1 || major > 3) {
    throw Error(source + ": unsupported npy format version " + std::to_string(major));
  }
  // Version 1 stores the header length in 2 bytes, versions 2 and 3 in 4.
  const size_t length_bytes = major == 1 ? 2 : 4;
  const size_t prefix = 8 + length_bytes;
  if (bytes.size() < prefix) throw Error(source + ": truncated npy header length");
  size_t header_length = 0;
  for (size_t i = 0; i < length_bytes; ++i) header_length |= size_t{bytes[8 + i]} << (8 * i);
  if (bytes.size() - prefix < header_length) {
    throw Error(source + ": truncated npy header (" + std::to_string(header_length) +
                " bytes announced, " + std::to_string(bytes.size() - prefix) + " present)");
  }
  const std::string_view header(reinterpret_cast<const char*>(bytes.data() + prefix),
                                header_length);
  const auto dict = HeaderParser(header, source).parse_dict();
  if (dict.size() != 3 || !dict.count("descr") || !dict.count("fortran_order") ||
      !dict.count("shape")) {
    throw Error(source + ": npy header must have exactly the keys descr, fortran_order, shape");
  }
  const auto& descr = dict.at("descr");
  const auto& fortran = dict.at("fortran_order");
  const auto& shape = dict.at("shape");
  if (descr.kind != HeaderParser::Value::String || fortran.kind != HeaderParser::Value::Bool ||
      shape.kind != HeaderParser::Value::Tuple) {
    throw Error(source + ": npy header has a descr, fortran_order or shape of the wrong type");
  }
  NpyArray array;
  if (descr.string == "<f4") {
    array.dtype = NpyDtype::Float32;
  } else if (descr.string == "<i8") {
    array.dtype = NpyDtype::Int64;
  } else if (descr.string == "<i4") {
    array.dtype = NpyDtype::Int32;
  } else {
    throw Error(source + ": unsupported npy dtype '" + descr.string +
                "' (only little-endian float32, int64 and int32 are read)");
  }
  if (fortran.boolean) throw Error(source + ": Fortran-order npy arrays are not supported");
  array.shape = shape.tuple;
  const size_t size = itemsize(array.dtype);
  uint64_t expected = size;
  for (int64_t d : array.shape) {
    if (d != 0 && expected > std::numeric_limits<uint64_t>::max() / static_cast<uint64_t>(d)) {
      throw Error(source + ": npy shape is too large");
    }
    expected *= static_cast<uint64_t>(d);
  }
  const size_t data_offset = prefix + header_length;
  const uint64_t present = bytes.size() - data_offset;
  if (present != expected) {
    throw Error(source + ": npy data is " + std::to_string(present) +
                " bytes but the shape needs " + std::to_string(expected) +
                (present < expected ? " (truncated file)" : ""));
  }
  array.data.assign(bytes.begin() + static_cast<std::ptrdiff_t>(data_offset), bytes.end());
  return array;
}

NpyArray read_npy(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) throw Error("cannot open " + path);
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(file)),
                             std::istreambuf_iterator<char>());
  if (file.bad()) throw Error("error reading " + path);
  return parse_npy(bytes, path);
}

}  // namespace taihri
