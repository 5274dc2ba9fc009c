#include "apps/serve/image_bytes.h"

#include <opencv2/imgcodecs.hpp>

#include "apps/request_json.h"

namespace taihri::app {

namespace {

RequestError bad_image(const std::string& message) { return RequestError("invalid_image", message); }

uint32_t byte_at(std::string_view b, size_t i) { return static_cast<unsigned char>(b[i]); }
uint32_t be16(std::string_view b, size_t i) { return byte_at(b, i) << 8 | byte_at(b, i + 1); }
uint32_t be32(std::string_view b, size_t i) { return be16(b, i) << 16 | be16(b, i + 2); }
uint32_t le16(std::string_view b, size_t i) { return byte_at(b, i) | byte_at(b, i + 1) << 8; }
uint32_t le24(std::string_view b, size_t i) { return le16(b, i) | byte_at(b, i + 2) << 16; }
uint32_t le32(std::string_view b, size_t i) { return le24(b, i) | byte_at(b, i + 3) << 24; }

ImageHeader png_header(std::string_view b) {
  // Signature (8), then the IHDR chunk: length (4), "IHDR", width (4), height (4), big-endian.
  if (b.size() < 24 || b.substr(12, 4) != "IHDR") throw bad_image("the PNG has no IHDR header");
  return {ImageFormat::kPng, be32(b, 16), be32(b, 20)};
}

ImageHeader jpeg_header(std::string_view b) {
  size_t pos = 2;
  while (pos + 4 <= b.size()) {
    if (byte_at(b, pos) != 0xFF) throw bad_image("the JPEG is corrupt (no marker at byte " + std::to_string(pos) + ")");
    uint32_t marker = byte_at(b, pos + 1);
    if (marker == 0xFF) {  // fill byte before a marker
      ++pos;
      continue;
    }
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) {  // markers without a length
      pos += 2;
      continue;
    }
    if (marker == 0xD9 || marker == 0xDA) break;  // end of image or scan data before any frame header
    uint32_t length = be16(b, pos + 2);
    // SOF0..SOF15 carry the frame size; C4 (DHT), C8 (JPG) and CC (DAC) share the range but do not.
    bool frame = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
    if (frame) {
      if (pos + 9 > b.size()) break;
      return {ImageFormat::kJpeg, be16(b, pos + 7), be16(b, pos + 5)};
    }
    if (length < 2) throw bad_image("the JPEG is corrupt (a segment of length " + std::to_string(length) + ")");
    pos += 2 + length;
  }
  throw bad_image("the JPEG has no frame header (SOF)");
}

ImageHeader webp_header(std::string_view b) {
  if (b.size() < 30) throw bad_image("the WebP header is cut short");
  std::string_view chunk = b.substr(12, 4);
  if (chunk == "VP8 ") {
    if (b.substr(23, 3) != "\x9d\x01\x2a") throw bad_image("the WebP (VP8) frame header is corrupt");
    return {ImageFormat::kWebp, le16(b, 26) & 0x3FFF, le16(b, 28) & 0x3FFF};
  }
  if (chunk == "VP8L") {
    if (byte_at(b, 20) != 0x2F) throw bad_image("the WebP (VP8L) header is corrupt");
    uint32_t bits = le32(b, 21);
    return {ImageFormat::kWebp, (bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1};
  }
  if (chunk == "VP8X") return {ImageFormat::kWebp, le24(b, 24) + 1, le24(b, 27) + 1};
  throw bad_image("the WebP has an unknown first chunk");
}

}  // namespace

ImageHeader read_image_header(std::string_view b) {
  ImageHeader header;
  if (b.size() >= 8 && b.substr(0, 8) == "\x89PNG\r\n\x1a\n") {
    header = png_header(b);
  } else if (b.size() >= 3 && b.substr(0, 3) == "\xFF\xD8\xFF") {
    header = jpeg_header(b);
  } else if (b.size() >= 12 && b.substr(0, 4) == "RIFF" && b.substr(8, 4) == "WEBP") {
    header = webp_header(b);
  } else if (b.empty()) {
    throw bad_image("the image is empty");
  } else {
    throw bad_image("the image is not PNG, JPEG or WebP");
  }
  if (header.width == 0 || header.height == 0) throw bad_image("the image header declares a zero size");
  return header;
}

ImageHeader check_image_header(std::string_view bytes, const ImageLimits& limits) {
  ImageHeader header = read_image_header(bytes);
  if (header.width > limits.max_side || header.height > limits.max_side ||
      header.width * header.height > limits.max_pixels) {
    throw RequestError("image_too_large", "the image declares " + std::to_string(header.width) + "x" +
                                              std::to_string(header.height) + " pixels; at most " +
                                              std::to_string(limits.max_side) + " per side and " +
                                              std::to_string(limits.max_pixels) + " in all are decoded");
  }
  return header;
}

RgbImage decode_image(std::string_view bytes, const ImageLimits& limits) {
  check_image_header(bytes, limits);
  cv::Mat encoded(1, int(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  cv::Mat mat;
  try {
    mat = cv::imdecode(encoded, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    mat.release();
  }
  if (mat.empty()) throw bad_image("the image cannot be decoded (truncated or corrupt)");
  try {
    return from_cv_mat(mat);
  } catch (const Error& e) {
    throw bad_image(std::string("the image cannot be used: ") + e.what());
  }
}

}  // namespace taihri::app
