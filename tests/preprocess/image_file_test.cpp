// The CLI's image reading (apps/image_file.h): the size each format's header declares, decoding
// to the same pixels as cv::imdecode, and the bound that stops a small file from asking for
// gigabytes before anything is decoded.
#include "apps/image_file.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "taihri/error.h"

namespace taihri::app {
namespace {

cv::Mat test_pattern(int width, int height) {
  cv::Mat bgr(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(uchar(x * 20), uchar(y * 25), uchar(x * y));
  }
  return bgr;
}

std::vector<uint8_t> encoded(const std::string& extension, const cv::Mat& image, std::vector<int> params = {}) {
  std::vector<uint8_t> bytes;
  EXPECT_TRUE(cv::imencode(extension, image, bytes, params)) << extension;
  return bytes;
}

std::string error_of(const std::vector<uint8_t>& bytes) {
  try {
    decode_image(bytes, "frame");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ImageFile, HeadersGiveTheSizeOfEveryFormat) {
  const cv::Mat image = test_pattern(13, 7);
  for (auto [extension, format] : {std::pair{".png", "PNG"}, std::pair{".jpg", "JPEG"}, std::pair{".bmp", "BMP"},
                                   std::pair{".webp", "WebP"}}) {
    const ImageHeader header = read_image_header(encoded(extension, image), "frame");
    EXPECT_STREQ(header.format, format);
    EXPECT_EQ(header.width, 13u) << format;
    EXPECT_EQ(header.height, 7u) << format;
  }
  // Lossless WebP (VP8L) and progressive JPEG keep their sizes elsewhere.
  EXPECT_EQ(read_image_header(encoded(".webp", image, {cv::IMWRITE_WEBP_QUALITY, 101}), "f").width, 13u);
  EXPECT_EQ(read_image_header(encoded(".jpg", image, {cv::IMWRITE_JPEG_PROGRESSIVE, 1}), "f").height, 7u);
}

TEST(ImageFile, DecodesLikeOpenCv) {
  const cv::Mat image = test_pattern(13, 7);
  const RgbImage decoded = decode_image(encoded(".png", image), "frame");
  ASSERT_EQ(decoded.width, 13);
  ASSERT_EQ(decoded.height, 7);
  const cv::Vec3b bgr = image.at<cv::Vec3b>(5, 9);
  const uint8_t* rgb = decoded.row(5) + 3 * 9;
  EXPECT_EQ(rgb[0], bgr[2]);
  EXPECT_EQ(rgb[1], bgr[1]);
  EXPECT_EQ(rgb[2], bgr[0]);
}

// A PNG whose IHDR claims 100000 x 100000 (OpenCV would allocate 30 GB for it) is refused from
// its header.
TEST(ImageFile, OversizedHeaderIsRefusedBeforeDecoding) {
  std::vector<uint8_t> png = encoded(".png", test_pattern(4, 4));
  for (size_t at : {16u, 20u}) {
    png[at] = 0x00, png[at + 1] = 0x01, png[at + 2] = 0x86, png[at + 3] = 0xA0;
  }
  const std::string message = error_of(png);
  EXPECT_NE(message.find("100000x100000"), std::string::npos) << message;
  EXPECT_NE(message.find("more than the"), std::string::npos) << message;
}

TEST(ImageFile, UnknownTruncatedAndCorruptBytesAreErrors) {
  EXPECT_NE(error_of({}).find("not a PNG, JPEG, BMP or WebP"), std::string::npos);
  EXPECT_NE(error_of({'G', 'I', 'F', '8', '9', 'a'}).find("not a PNG, JPEG, BMP or WebP"), std::string::npos);
  std::vector<uint8_t> png = encoded(".png", test_pattern(4, 4));
  EXPECT_NE(error_of({png.begin(), png.begin() + 20}).find("cut short"), std::string::npos);
  png.resize(png.size() - 20);
  EXPECT_NE(error_of(png).find("cannot be decoded"), std::string::npos);
  std::vector<uint8_t> jpeg = encoded(".jpg", test_pattern(4, 4));
  EXPECT_NE(error_of({jpeg.begin(), jpeg.begin() + 30}).find("cut short"), std::string::npos);
  EXPECT_THROW(load_image_file("no-such-frame.png"), Error);
}

}  // namespace
}  // namespace taihri::app
