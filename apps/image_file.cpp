#include "apps/image_file.h"

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "taihri/error.h"

namespace taihri::app {
namespace {

uint32_t be16(const uint8_t* p) { return uint32_t(p[0]) << 8 | p[1]; }
uint32_t be32(const uint8_t* p) { return be16(p) << 16 | be16(p + 2); }
uint32_t le16(const uint8_t* p) { return uint32_t(p[1]) << 8 | p[0]; }
uint32_t le24(const uint8_t* p) { return le16(p) | uint32_t(p[2]) << 16; }
uint32_t le32(const uint8_t* p) { return le16(p) | le16(p + 2) << 16; }

bool starts_with(std::span<const uint8_t> bytes, size_t at, const char* text) {
  const size_t n = std::strlen(text);
  return bytes.size() >= at + n && std::memcmp(bytes.data() + at, text, n) == 0;
}

// The first frame header (SOF0..SOF15, not DHT C4, JPG C8 or DAC CC) after the markers before it;
// every marker segment up to it carries its own length.
bool jpeg_size(std::span<const uint8_t> b, ImageHeader& header) {
  size_t at = 2;
  while (at + 4 <= b.size()) {
    if (b[at] != 0xFF) return false;
    const uint8_t marker = b[at + 1];
    if (marker == 0xFF) {  // fill byte
      ++at;
      continue;
    }
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) {  // no length field
      at += 2;
      continue;
    }
    const uint32_t length = be16(&b[at + 2]);
    if (length < 2) return false;
    const bool frame = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 &&
                       marker != 0xCC;
    if (frame) {
      if (length < 7 || at + 9 > b.size()) return false;
      header.height = be16(&b[at + 5]);
      header.width = be16(&b[at + 7]);
      return true;
    }
    at += 2 + length;
  }
  return false;
}

// RIFF....WEBP then the first chunk: lossy VP8 (14-bit sizes after the key frame start code),
// lossless VP8L (two 14-bit sizes minus one) or extended VP8X (two 24-bit sizes minus one).
bool webp_size(std::span<const uint8_t> b, ImageHeader& header) {
  if (starts_with(b, 12, "VP8 ") && b.size() >= 30) {
    header.width = le16(&b[26]) & 0x3FFF;
    header.height = le16(&b[28]) & 0x3FFF;
    return true;
  }
  if (starts_with(b, 12, "VP8L") && b.size() >= 25) {
    const uint32_t bits = le32(&b[21]);
    header.width = (bits & 0x3FFF) + 1;
    header.height = ((bits >> 14) & 0x3FFF) + 1;
    return true;
  }
  if (starts_with(b, 12, "VP8X") && b.size() >= 30) {
    header.width = uint64_t(le24(&b[24])) + 1;
    header.height = uint64_t(le24(&b[27])) + 1;
    return true;
  }
  return false;
}

}  // namespace

ImageHeader read_image_header(std::span<const uint8_t> b, const std::string& label) {
  ImageHeader header;
  bool complete = false;
  if (starts_with(b, 0, "\x89PNG\r\n\x1a\n")) {
    header.format = "PNG";
    complete = starts_with(b, 12, "IHDR") && b.size() >= 24;
    if (complete) {
      header.width = be32(&b[16]);
      header.height = be32(&b[20]);
    }
  } else if (b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF) {
    header.format = "JPEG";
    complete = jpeg_size(b, header);
  } else if (starts_with(b, 0, "BM")) {
    header.format = "BMP";
    // BITMAPCOREHEADER (12 bytes) has 16-bit sizes, the later ones signed 32-bit (a negative
    // height is a top-down bitmap).
    complete = b.size() >= 26;
    if (complete && le32(&b[14]) == 12) {
      header.width = le16(&b[18]);
      header.height = le16(&b[20]);
    } else if (complete) {
      const auto magnitude = [](uint32_t v) { return int64_t(int32_t(v)) < 0 ? -int64_t(int32_t(v)) : int64_t(v); };
      header.width = uint64_t(magnitude(le32(&b[18])));
      header.height = uint64_t(magnitude(le32(&b[22])));
    }
  } else if (starts_with(b, 0, "RIFF") && starts_with(b, 8, "WEBP")) {
    header.format = "WebP";
    complete = webp_size(b, header);
  } else {
    throw Error("image '" + label + "' is not a PNG, JPEG, BMP or WebP file");
  }
  if (!complete) throw Error("image '" + label + "': the " + header.format + " header is cut short or malformed");
  return header;
}

RgbImage decode_image(std::span<const uint8_t> bytes, const std::string& label) {
  const ImageHeader header = read_image_header(bytes, label);
  const std::string size = std::to_string(header.width) + "x" + std::to_string(header.height);
  if (header.width == 0 || header.height == 0) {
    throw Error("image '" + label + "': its " + header.format + " header declares a size of " + size);
  }
  if (header.width * header.height > kMaxImagePixels) {
    throw Error("image '" + label + "' is " + size + ", more than the " + std::to_string(kMaxImagePixels) +
                " pixels taihri decodes");
  }
  if (bytes.size() > size_t(INT32_MAX)) throw Error("image '" + label + "' is larger than 2 GiB");
  const cv::Mat encoded(1, int(bytes.size()), CV_8UC1, const_cast<uint8_t*>(bytes.data()));
  cv::Mat mat;
  try {
    mat = cv::imdecode(encoded, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw Error("image '" + label + "' cannot be decoded: " + e.what());
  }
  if (mat.empty()) throw Error("image '" + label + "' cannot be decoded (a corrupt or unsupported " + header.format + " file)");
  try {
    return from_cv_mat(mat);
  } catch (const Error& e) {
    throw Error("image '" + label + "': " + e.what());
  }
}

RgbImage load_image_file(const std::string& path) {
  if (path == "-") {
    const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(std::cin)), std::istreambuf_iterator<char>());
    if (std::cin.bad()) throw Error("the image on standard input cannot be read");
    return decode_image(bytes, "standard input");
  }
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    throw Error("image '" + path + "' is a folder (--image-dir takes the images of a folder)");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("image '" + path + "' does not exist or cannot be opened");
  const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw Error("image '" + path + "' cannot be read");
  return decode_image(bytes, path);
}

}  // namespace taihri::app
