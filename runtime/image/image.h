// The runtime's image type: 8-bit interleaved RGB, what the Qwen3-VL processor works on after its
// convert-to-RGB step. Every other pixel layout enters through to_rgb8(), which converts or refuses
// with a clear error, so nothing downstream has to guess a channel order or a bit depth.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace taihri {

struct RgbImage {
  int width = 0;
  int height = 0;
  size_t stride = 0;  // bytes from one row to the next, >= 3 * width
  std::vector<uint8_t> pixels;

  // An image of the given size with tightly packed rows, every byte zero. Throws taihri::Error on a
  // non-positive or overflowing size.
  static RgbImage zeros(int width, int height);

  uint8_t* row(int y) { return pixels.data() + static_cast<size_t>(y) * stride; }
  const uint8_t* row(int y) const { return pixels.data() + static_cast<size_t>(y) * stride; }
};

// Channel layouts a caller can hand in. 16-bit samples are native-endian, as in memory.
enum class PixelFormat {
  Gray8,
  GrayAlpha8,
  Rgb8,
  Rgba8,
  Bgr8,
  Bgra8,
  Gray16,
  Rgb16,
  Rgba16,
  Bgr16,
  Bgra16,
};

// A borrowed pixel buffer of another layout, e.g. a camera frame or a decoded file.
struct PixelBuffer {
  const void* data = nullptr;
  int width = 0;
  int height = 0;
  size_t stride = 0;  // bytes per row
  PixelFormat format = PixelFormat::Rgb8;
};

// Converts to RGB8 the way transformers' convert_rgb does with Pillow: grey is replicated, an
// alpha channel is composited over white with Pillow's alpha_composite integer arithmetic.
// 16-bit samples keep their high byte (what Pillow does for 16-bit RGB/RGBA PNGs and OpenCV for
// IMREAD_COLOR); for 16-bit grey Pillow would clip at 255 instead, which destroys real 16-bit
// data, so the high byte is used there too. Throws taihri::Error on a null buffer, a
// non-positive size or a stride too small for the width.
RgbImage to_rgb8(const PixelBuffer& buffer);

// A cv::Mat as cv::imread(path, cv::IMREAD_UNCHANGED) returns it (1, 2, 3 or 4 channels in
// OpenCV's grey/BGR/BGRA order, 8 or 16 bits). Any other depth or channel count is refused with
// a message naming it.
RgbImage from_cv_mat(const cv::Mat& mat);

// A BGR cv::Mat (CV_8UC3) copy, ready for cv::imwrite.
cv::Mat to_bgr_mat(const RgbImage& image);

// A rectangle of pixels; left/top are the first column/row inside it.
struct CropRect {
  int left = 0;
  int top = 0;
  int width = 0;
  int height = 0;
};

// Copies the rectangle out of the image; throws taihri::Error unless it lies inside the image and
// is non-empty.
RgbImage crop(const RgbImage& image, const CropRect& rect);

// TAIHRI's centre crop (spec/taihri.md §2): at most max_width × max_height, left = (W - cw) // 2,
// top = (H - ch) // 2. An image already within the limits gives the whole image.
CropRect centre_crop_rect(int width, int height, int max_width, int max_height);

}  // namespace taihri
