// The resampler against exact Pillow 9.4 outputs (../shared/fixtures/pillow-resize).
#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "runtime/image/image.h"
#include "runtime/image/resample.h"
#include "taihri/error.h"

namespace taihri {
namespace {

const std::string kFixtureDir = std::string(TAIHRI_SHARED_DIR) + "/fixtures/pillow-resize/";

RgbImage load_png(const std::string& path) {
  cv::Mat mat = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (mat.empty()) throw Error("cannot read " + path);
  return from_cv_mat(mat);
}

// Number of differing samples and the largest difference between two same-sized images.
struct Difference {
  long long samples = 0;
  long long pixels = 0;
  int max_abs = 0;
};

Difference compare(const RgbImage& a, const RgbImage& b) {
  Difference d;
  for (int y = 0; y < a.height; ++y) {
    for (int x = 0; x < a.width; ++x) {
      bool pixel_differs = false;
      for (int c = 0; c < 3; ++c) {
        const int diff = std::abs(a.row(y)[3 * x + c] - b.row(y)[3 * x + c]);
        if (diff != 0) {
          ++d.samples;
          pixel_differs = true;
          d.max_abs = std::max(d.max_abs, diff);
        }
      }
      d.pixels += pixel_differs;
    }
  }
  return d;
}

TEST(Resample, MatchesPillowOnEveryFixtureCase) {
  std::ifstream manifest_file(kFixtureDir + "manifest.json");
  ASSERT_TRUE(manifest_file) << "missing " << kFixtureDir << "manifest.json";
  const nlohmann::json manifest = nlohmann::json::parse(manifest_file);
  ASSERT_EQ(manifest.at("cases").size(), 12u);
  for (const auto& entry : manifest.at("cases")) {
    const std::string name = entry.at("output");
    SCOPED_TRACE(name);
    const RgbImage source = load_png(kFixtureDir + entry.at("input").get<std::string>());
    ASSERT_EQ(source.width, entry.at("src_w").get<int>());
    ASSERT_EQ(source.height, entry.at("src_h").get<int>());
    const RgbImage expected = load_png(kFixtureDir + name);
    const RgbImage actual =
        resize(source, entry.at("dst_w").get<int>(), entry.at("dst_h").get<int>(),
               parse_resample_filter(entry.at("filter").get<std::string>()));
    ASSERT_EQ(actual.width, expected.width);
    ASSERT_EQ(actual.height, expected.height);
    const Difference d = compare(actual, expected);
    std::printf("  %-30s differing pixels %lld (samples %lld, max |diff| %d)\n", name.c_str(),
                d.pixels, d.samples, d.max_abs);
    EXPECT_EQ(d.pixels, 0);
  }
}

// The comparison above can tell the filters apart: Lanczos where Pillow used bicubic is off.
TEST(Resample, TheOtherFilterDoesNotMatch) {
  const RgbImage source = load_png(kFixtureDir + "src_2_640x480.png");
  const RgbImage expected = load_png(kFixtureDir + "out_04_bicubic_448x320.png");
  EXPECT_GT(compare(resize(source, 448, 320, ResampleFilter::Lanczos), expected).pixels, 1000);
}

TEST(Resample, ExtremeScalesKeepConstantImagesConstant) {
  RgbImage flat = RgbImage::zeros(37, 5);
  for (size_t i = 0; i < flat.pixels.size(); i += 3) {
    flat.pixels[i] = 250;
    flat.pixels[i + 1] = 3;
    flat.pixels[i + 2] = 128;
  }
  for (ResampleFilter filter : {ResampleFilter::Bicubic, ResampleFilter::Lanczos}) {
    for (auto [w, h] : {std::pair{1, 1}, std::pair{1, 5}, std::pair{37, 1}, std::pair{400, 3},
                        std::pair{2, 300}}) {
      const RgbImage out = resize(flat, w, h, filter);
      ASSERT_EQ(out.width, w);
      ASSERT_EQ(out.height, h);
      for (size_t i = 0; i < out.pixels.size(); i += 3) {
        ASSERT_EQ(out.pixels[i], 250);
        ASSERT_EQ(out.pixels[i + 1], 3);
        ASSERT_EQ(out.pixels[i + 2], 128);
      }
    }
  }
}

TEST(Resample, RejectsBadTargetsAndNames) {
  const RgbImage image = RgbImage::zeros(4, 4);
  EXPECT_THROW(resize(image, 0, 4, ResampleFilter::Bicubic), Error);
  EXPECT_THROW(resize(image, 4, -1, ResampleFilter::Lanczos), Error);
  EXPECT_THROW(resize(RgbImage{}, 4, 4, ResampleFilter::Lanczos), Error);
  EXPECT_THROW(parse_resample_filter("BICUBIC"), Error);
  EXPECT_EQ(parse_resample_filter(resample_filter_name(ResampleFilter::Lanczos)),
            ResampleFilter::Lanczos);
}

}  // namespace
}  // namespace taihri
