#include "runtime/image/image.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <string>

#include "taihri/error.h"

namespace taihri {

namespace {

struct FormatInfo {
  int channels;
  int bytes_per_sample;
  int red, green, blue, alpha;  // sample index of each within a pixel; alpha -1 when absent
};

FormatInfo format_info(PixelFormat format) {
  switch (format) {
    case PixelFormat::Gray8: return {1, 1, 0, 0, 0, -1};
    case PixelFormat::GrayAlpha8: return {2, 1, 0, 0, 0, 1};
    case PixelFormat::Rgb8: return {3, 1, 0, 1, 2, -1};
    case PixelFormat::Rgba8: return {4, 1, 0, 1, 2, 3};
    case PixelFormat::Bgr8: return {3, 1, 2, 1, 0, -1};
    case PixelFormat::Bgra8: return {4, 1, 2, 1, 0, 3};
    case PixelFormat::Gray16: return {1, 2, 0, 0, 0, -1};
    case PixelFormat::Rgb16: return {3, 2, 0, 1, 2, -1};
    case PixelFormat::Rgba16: return {4, 2, 0, 1, 2, 3};
    case PixelFormat::Bgr16: return {3, 2, 2, 1, 0, -1};
    case PixelFormat::Bgra16: return {4, 2, 2, 1, 0, 3};
  }
  throw Error("unknown pixel format " + std::to_string(static_cast<int>(format)));
}

uint8_t sample8(const uint8_t* pixel, int index, int bytes_per_sample) {
  if (bytes_per_sample == 1) return pixel[index];
  uint16_t value;
  std::memcpy(&value, pixel + 2 * index, sizeof(value));
  return static_cast<uint8_t>(value >> 8);
}

// Pillow's ImagingAlphaComposite (AlphaComposite.c) of `colour` with alpha `alpha` over an opaque
// white background: 7 extra bits of precision and its rounded division by 255.
uint8_t composite_over_white(uint8_t colour, uint8_t alpha) {
  if (alpha == 0) return 255;
  constexpr uint32_t kPrecisionBits = 7;
  const uint32_t blend = 255u * (255u - alpha);
  const uint32_t out_alpha255 = alpha * 255u + blend;
  const uint32_t coef1 = alpha * 255u * 255u * (1u << kPrecisionBits) / out_alpha255;
  const uint32_t coef2 = 255u * (1u << kPrecisionBits) - coef1;
  const uint32_t mixed = colour * coef1 + 255u * coef2 + (0x80u << kPrecisionBits);
  return static_cast<uint8_t>((((mixed >> 8) + mixed) >> 8) >> kPrecisionBits);
}

void check_size(int width, int height) {
  if (width <= 0 || height <= 0) {
    throw Error("image size " + std::to_string(width) + "x" + std::to_string(height) +
                " is not positive");
  }
  if (static_cast<uint64_t>(width) * static_cast<uint64_t>(height) * 3 >
      static_cast<uint64_t>(std::numeric_limits<int32_t>::max())) {
    throw Error("image size " + std::to_string(width) + "x" + std::to_string(height) +
                " is too large");
  }
}

}  // namespace

RgbImage RgbImage::zeros(int width, int height) {
  check_size(width, height);
  RgbImage image;
  image.width = width;
  image.height = height;
  image.stride = static_cast<size_t>(width) * 3;
  image.pixels.assign(image.stride * static_cast<size_t>(height), 0);
  return image;
}

RgbImage to_rgb8(const PixelBuffer& buffer) {
  if (buffer.data == nullptr) throw Error("image buffer is null");
  check_size(buffer.width, buffer.height);
  const FormatInfo info = format_info(buffer.format);
  const size_t pixel_bytes = static_cast<size_t>(info.channels * info.bytes_per_sample);
  if (buffer.stride < pixel_bytes * static_cast<size_t>(buffer.width)) {
    throw Error("image stride " + std::to_string(buffer.stride) + " is smaller than a row of " +
                std::to_string(buffer.width) + " pixels (" +
                std::to_string(pixel_bytes * static_cast<size_t>(buffer.width)) + " bytes)");
  }
  RgbImage image = RgbImage::zeros(buffer.width, buffer.height);
  const auto* base = static_cast<const uint8_t*>(buffer.data);
  for (int y = 0; y < buffer.height; ++y) {
    const uint8_t* in = base + static_cast<size_t>(y) * buffer.stride;
    uint8_t* out = image.row(y);
    for (int x = 0; x < buffer.width; ++x, in += pixel_bytes, out += 3) {
      uint8_t r = sample8(in, info.red, info.bytes_per_sample);
      uint8_t g = sample8(in, info.green, info.bytes_per_sample);
      uint8_t b = sample8(in, info.blue, info.bytes_per_sample);
      if (info.alpha >= 0) {
        const uint8_t a = sample8(in, info.alpha, info.bytes_per_sample);
        r = composite_over_white(r, a);
        g = composite_over_white(g, a);
        b = composite_over_white(b, a);
      }
      out[0] = r;
      out[1] = g;
      out[2] = b;
    }
  }
  return image;
}

RgbImage from_cv_mat(const cv::Mat& mat) {
  if (mat.empty()) throw Error("image is empty");
  if (mat.dims != 2) throw Error("image has " + std::to_string(mat.dims) + " dimensions, not 2");
  const int depth = mat.depth();
  if (depth != CV_8U && depth != CV_16U) {
    throw Error("unsupported image sample type (OpenCV depth " + std::to_string(depth) +
                "): only 8-bit and 16-bit unsigned images are accepted");
  }
  const bool wide = depth == CV_16U;
  PixelFormat format;
  switch (mat.channels()) {
    case 1: format = wide ? PixelFormat::Gray16 : PixelFormat::Gray8; break;
    case 3: format = wide ? PixelFormat::Bgr16 : PixelFormat::Bgr8; break;
    case 4: format = wide ? PixelFormat::Bgra16 : PixelFormat::Bgra8; break;
    case 2:
      if (wide) throw Error("unsupported image: 16-bit grey with alpha");
      format = PixelFormat::GrayAlpha8;
      break;
    default: throw Error("unsupported image with " + std::to_string(mat.channels()) + " channels");
  }
  return to_rgb8(PixelBuffer{mat.data, mat.cols, mat.rows, mat.step[0], format});
}

cv::Mat to_bgr_mat(const RgbImage& image) {
  cv::Mat mat(image.height, image.width, CV_8UC3);
  for (int y = 0; y < image.height; ++y) {
    const uint8_t* in = image.row(y);
    uint8_t* out = mat.ptr<uint8_t>(y);
    for (int x = 0; x < image.width; ++x) {
      out[3 * x + 0] = in[3 * x + 2];
      out[3 * x + 1] = in[3 * x + 1];
      out[3 * x + 2] = in[3 * x + 0];
    }
  }
  return mat;
}

RgbImage crop(const RgbImage& image, const CropRect& rect) {
  if (rect.width <= 0 || rect.height <= 0 || rect.left < 0 || rect.top < 0 ||
      rect.left > image.width - rect.width || rect.top > image.height - rect.height) {
    throw Error("crop rectangle (left " + std::to_string(rect.left) + ", top " +
                std::to_string(rect.top) + ", " + std::to_string(rect.width) + "x" +
                std::to_string(rect.height) + ") is empty or outside the " +
                std::to_string(image.width) + "x" + std::to_string(image.height) + " image");
  }
  RgbImage out = RgbImage::zeros(rect.width, rect.height);
  for (int y = 0; y < rect.height; ++y) {
    std::memcpy(out.row(y), image.row(rect.top + y) + static_cast<size_t>(rect.left) * 3,
                out.stride);
  }
  return out;
}

CropRect centre_crop_rect(int width, int height, int max_width, int max_height) {
  check_size(width, height);
  if (max_width <= 0 || max_height <= 0) {
    throw Error("crop limit " + std::to_string(max_width) + "x" + std::to_string(max_height) +
                " is not positive");
  }
  const int crop_width = std::min(width, max_width);
  const int crop_height = std::min(height, max_height);
  return CropRect{(width - crop_width) / 2, (height - crop_height) / 2, crop_width, crop_height};
}

}  // namespace taihri
