// The resampler against exact Pillow 9.4 outputs (../shared/fixtures/pillow-resize).
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "runtime/image.h"
#include "runtime/resample.h"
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
    const RgbImage actual = resize(source, entry.at("dst_w").get<int>(), entry.at("dst_h").get<int>(),
                                   parse_resample_filter(entry.at("filter").get<std::string>()));
    ASSERT_EQ(actual.width, expected.width);
    ASSERT_EQ(actual.height, expected.height);
    const Difference d = compare(actual, expected);
    std::printf("  %-30s differing pixels %lld (samples %lld, max |diff| %d)\n", name.c_str(),
                d.pixels, d.samples, d.max_abs);
    EXPECT_EQ(d.pixels, 0);
  }
}

}  // namespace
}  // namespace taihri
