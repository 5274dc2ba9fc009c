// Conversions into RgbImage, the alpha composite over white, crops and their errors.
#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "runtime/image/image.h"
#include "taihri/error.h"

namespace taihri {
namespace {

std::vector<uint8_t> pixel(const RgbImage& image, int x, int y) {
  const uint8_t* p = image.row(y) + 3 * x;
  return {p[0], p[1], p[2]};
}

TEST(Image, GreyIsReplicated) {
  const uint8_t grey[] = {0, 17, 128, 255};
  const RgbImage image = to_rgb8(PixelBuffer{grey, 2, 2, 2, PixelFormat::Gray8});
  EXPECT_EQ(pixel(image, 1, 0), (std::vector<uint8_t>{17, 17, 17}));
  EXPECT_EQ(pixel(image, 1, 1), (std::vector<uint8_t>{255, 255, 255}));
}

TEST(Image, BgrIsSwappedAndStridePaddingSkipped) {
  // Two rows of one BGR pixel each, rows padded to 5 bytes.
  const uint8_t bgr[] = {1, 2, 3, 99, 99, 4, 5, 6, 99, 99};
  const RgbImage image = to_rgb8(PixelBuffer{bgr, 1, 2, 5, PixelFormat::Bgr8});
  EXPECT_EQ(image.stride, 3u);
  EXPECT_EQ(pixel(image, 0, 0), (std::vector<uint8_t>{3, 2, 1}));
  EXPECT_EQ(pixel(image, 0, 1), (std::vector<uint8_t>{6, 5, 4}));
}

TEST(Image, SixteenBitKeepsTheHighByte) {
  const uint16_t rgb[] = {0x12ff, 0xab00, 0xffff};
  const RgbImage image = to_rgb8(PixelBuffer{rgb, 1, 1, sizeof(rgb), PixelFormat::Rgb16});
  EXPECT_EQ(pixel(image, 0, 0), (std::vector<uint8_t>{0x12, 0xab, 0xff}));
  const uint16_t grey[] = {0x8001};
  EXPECT_EQ(pixel(to_rgb8(PixelBuffer{grey, 1, 1, 2, PixelFormat::Gray16}), 0, 0),
            (std::vector<uint8_t>{0x80, 0x80, 0x80}));
}

// Values worked by hand through Pillow's alpha_composite integer formula.
TEST(Image, AlphaIsCompositedOverWhiteAsPillowDoes) {
  const uint8_t rgba[] = {0, 0, 0, 128, 200, 10, 90, 100, 5, 6, 7, 0, 5, 6, 7, 255};
  const RgbImage image = to_rgb8(PixelBuffer{rgba, 4, 1, sizeof(rgba), PixelFormat::Rgba8});
  EXPECT_EQ(pixel(image, 0, 0), (std::vector<uint8_t>{127, 127, 127}));
  EXPECT_EQ(pixel(image, 1, 0)[0], 233);
  EXPECT_EQ(pixel(image, 2, 0), (std::vector<uint8_t>{255, 255, 255}));
  EXPECT_EQ(pixel(image, 3, 0), (std::vector<uint8_t>{5, 6, 7}));
}

TEST(Image, OpaqueAlphaLeavesEveryLevelUnchanged) {
  std::vector<uint8_t> bgra;
  for (int v = 0; v < 256; ++v)
    bgra.insert(bgra.end(), {uint8_t(v), uint8_t(v), uint8_t(255 - v), 255});
  const RgbImage image = to_rgb8(PixelBuffer{bgra.data(), 256, 1, bgra.size(), PixelFormat::Bgra8});
  for (int v = 0; v < 256; ++v) {
    ASSERT_EQ(pixel(image, v, 0), (std::vector<uint8_t>{uint8_t(255 - v), uint8_t(v), uint8_t(v)}));
  }
}

TEST(Image, RejectsBadBuffers) {
  const uint8_t data[12] = {};
  EXPECT_THROW(to_rgb8(PixelBuffer{nullptr, 1, 1, 3, PixelFormat::Rgb8}), Error);
  EXPECT_THROW(to_rgb8(PixelBuffer{data, 0, 1, 3, PixelFormat::Rgb8}), Error);
  EXPECT_THROW(to_rgb8(PixelBuffer{data, 2, -1, 6, PixelFormat::Rgb8}), Error);
  EXPECT_THROW(to_rgb8(PixelBuffer{data, 2, 1, 5, PixelFormat::Rgb8}), Error);  // stride < row
  EXPECT_THROW(to_rgb8(PixelBuffer{data, 1, 1, 4, PixelFormat::Rgb16}), Error);
  EXPECT_THROW(RgbImage::zeros(1 << 20, 1 << 20), Error);
}

TEST(Image, FromCvMatAcceptsImreadLayoutsAndRefusesOthers) {
  cv::Mat bgr(1, 2, CV_8UC3, cv::Scalar(10, 20, 30));
  EXPECT_EQ(pixel(from_cv_mat(bgr), 1, 0), (std::vector<uint8_t>{30, 20, 10}));
  cv::Mat grey(2, 1, CV_8UC1, cv::Scalar(7));
  EXPECT_EQ(pixel(from_cv_mat(grey), 0, 1), (std::vector<uint8_t>{7, 7, 7}));
  cv::Mat bgra16(1, 1, CV_16UC4, cv::Scalar(0x1000, 0x2000, 0x3000, 0xffff));
  EXPECT_EQ(pixel(from_cv_mat(bgra16), 0, 0), (std::vector<uint8_t>{0x30, 0x20, 0x10}));
  // A region of a larger Mat has a step wider than its row.
  cv::Mat wide(3, 4, CV_8UC3, cv::Scalar(1, 2, 3));
  wide.at<cv::Vec3b>(1, 2) = cv::Vec3b(40, 50, 60);
  EXPECT_EQ(pixel(from_cv_mat(wide(cv::Rect(2, 1, 2, 2))), 0, 0),
            (std::vector<uint8_t>{60, 50, 40}));

  EXPECT_THROW(from_cv_mat(cv::Mat()), Error);
  EXPECT_THROW(from_cv_mat(cv::Mat(2, 2, CV_32FC3)), Error);
  EXPECT_THROW(from_cv_mat(cv::Mat(2, 2, CV_8SC3)), Error);
  EXPECT_THROW(from_cv_mat(cv::Mat(2, 2, CV_8UC(5))), Error);
  EXPECT_THROW(from_cv_mat(cv::Mat(2, 2, CV_16UC2)), Error);
}

TEST(Image, BgrMatRoundTrips) {
  RgbImage image = RgbImage::zeros(3, 2);
  for (size_t i = 0; i < image.pixels.size(); ++i) image.pixels[i] = static_cast<uint8_t>(i * 7);
  const RgbImage back = from_cv_mat(to_bgr_mat(image));
  EXPECT_EQ(back.pixels, image.pixels);
}

TEST(Image, CropCopiesTheRectangle) {
  RgbImage image = RgbImage::zeros(4, 3);
  for (size_t i = 0; i < image.pixels.size(); ++i) image.pixels[i] = static_cast<uint8_t>(i);
  const RgbImage part = crop(image, CropRect{1, 1, 2, 2});
  EXPECT_EQ(part.width, 2);
  EXPECT_EQ(part.height, 2);
  EXPECT_EQ(pixel(part, 0, 0), pixel(image, 1, 1));
  EXPECT_EQ(pixel(part, 1, 1), pixel(image, 2, 2));
  EXPECT_THROW(crop(image, CropRect{3, 0, 2, 1}), Error);
  EXPECT_THROW(crop(image, CropRect{0, -1, 1, 1}), Error);
  EXPECT_THROW(crop(image, CropRect{0, 0, 0, 1}), Error);
}

TEST(Image, CentreCropFollowsTaihri) {
  const CropRect wide = centre_crop_rect(2000, 1000, 1400, 1400);
  EXPECT_EQ(wide.left, 300);
  EXPECT_EQ(wide.top, 0);
  EXPECT_EQ(wide.width, 1400);
  EXPECT_EQ(wide.height, 1000);
  const CropRect odd = centre_crop_rect(1403, 1501, 1400, 1400);
  EXPECT_EQ(odd.left, 1);  // (1403 - 1400) // 2
  EXPECT_EQ(odd.top, 50);
  const CropRect small = centre_crop_rect(640, 480, 1400, 1400);
  EXPECT_EQ(small.left, 0);
  EXPECT_EQ(small.width, 640);
  EXPECT_EQ(small.height, 480);
  EXPECT_THROW(centre_crop_rect(640, 480, 0, 1400), Error);
}

}  // namespace
}  // namespace taihri
