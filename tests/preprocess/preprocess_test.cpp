// smart_resize rounding and limits, patch ordering, and the full preprocessing against the
// transformers goldens of ../shared/fixtures/qwen3vl-tiny.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "runtime/image/image.h"
#include "runtime/fixture/npy.h"
#include "runtime/image/preprocess.h"
#include "taihri/error.h"

namespace taihri {
namespace {

const std::string kTinyDir = std::string(TAIHRI_SHARED_DIR) + "/fixtures/qwen3vl-tiny/";

RgbImage load_png(const std::string& path) {
  cv::Mat mat = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (mat.empty()) throw Error("cannot read " + path);
  return from_cv_mat(mat);
}

void expect_size(ImageSize size, int64_t height, int64_t width) {
  EXPECT_EQ(size.height, height);
  EXPECT_EQ(size.width, width);
}

// Expected values are those of transformers' Python smart_resize for the same arguments.
TEST(SmartResize, RoundsHalfToEvenLikePython) {
  expect_size(smart_resize(720, 1280, 32, 65536, 16777216), 704, 1280);  // 22.5 -> 22
  expect_size(smart_resize(80, 2000, 32, 65536, 16777216), 64, 1984);    // 2.5 -> 2, 62.5 -> 62
  expect_size(smart_resize(112, 2016, 32, 65536, 16777216), 128, 2016);  // 3.5 -> 4
  expect_size(smart_resize(480, 640, 32, 65536, 16777216), 480, 640);
  expect_size(smart_resize(224, 320, 32, 65536, 16777216), 224, 320);
}

TEST(SmartResize, MaxPixelsBranch) {
  expect_size(smart_resize(3000, 4000, 32, 12544, 2007040), 1216, 1632);
  expect_size(smart_resize(1080, 1920, 32, 12544, 2007040), 1056, 1888);
  // A side that floors to 0 factors is kept at one factor.
  expect_size(smart_resize(100, 19000, 32, 3136, 100000), 32, 4352);
  // Within the limit after rounding: no shrink.
  expect_size(smart_resize(1400, 1400, 32, 12544, 2007040), 1408, 1408);
}

TEST(SmartResize, MinPixelsBranch) {
  expect_size(smart_resize(64, 96, 32, 65536, 16777216), 224, 320);
  expect_size(smart_resize(10, 10, 32, 65536, 16777216), 256, 256);
  expect_size(smart_resize(7, 9, 32, 65536, 16777216), 256, 320);
  expect_size(smart_resize(33, 47, 32, 65536, 16777216), 224, 320);
  expect_size(smart_resize(1, 200, 32, 65536, 16777216), 32,
              3648);  // aspect exactly 200 is allowed
}

TEST(SmartResize, RejectsBadInput) {
  EXPECT_THROW(smart_resize(1, 201, 32, 65536, 16777216), Error);
  EXPECT_THROW(smart_resize(201, 1, 32, 65536, 16777216), Error);
  EXPECT_THROW(smart_resize(0, 10, 32, 65536, 16777216), Error);
  EXPECT_THROW(smart_resize(10, -1, 32, 65536, 16777216), Error);
  EXPECT_THROW(smart_resize(10, 10, 0, 65536, 16777216), Error);
  EXPECT_THROW(smart_resize(10, 10, 32, 70000, 65536), Error);
  EXPECT_THROW(smart_resize(10, 10, 32, 0, 16777216), Error);  // rounds to 0 x 0 with no minimum
}

TEST(Preprocess, PixelLimitsCanBeOverridden) {
  const PreprocessConfig defaults;
  const PreprocessConfig task = with_pixel_limits(defaults, 12544, 2007040);
  EXPECT_EQ(task.min_pixels, 12544);
  EXPECT_EQ(task.max_pixels, 2007040);
  expect_size(model_input_size(4000, 3000, defaults), 3008, 4000);
  expect_size(model_input_size(4000, 3000, task), 1216, 1632);
  expect_size(model_input_size(96, 64, defaults), 224, 320);
  expect_size(model_input_size(96, 64, task), 96, 160);
}

// Every element of the output is found at the index the spec's formulas give (§1.5), written
// here as the nested loops of the 9-D permutation instead of the runtime's direct index.
TEST(Preprocess, PatchesAreInMergeBlockOrder) {
  PreprocessConfig config;
  config.patch_size = 2;
  config.merge_size = 2;
  config.temporal_patch_size = 3;
  config.rescale_factor = 1.0;
  config.image_mean = {0.0, 0.0, 0.0};
  config.image_std = {1.0, 1.0, 1.0};
  const int width = 12, height = 8;
  RgbImage image = RgbImage::zeros(width, height);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      image.row(y)[3 * x + 0] = static_cast<uint8_t>(x);
      image.row(y)[3 * x + 1] = static_cast<uint8_t>(y);
      image.row(y)[3 * x + 2] = static_cast<uint8_t>(100 + y * width + x);
    }
  }
  const PixelValues pv = patchify(image, config);
  ASSERT_EQ(pv.grid_t, 1);
  ASSERT_EQ(pv.grid_h, 4);
  ASSERT_EQ(pv.grid_w, 6);
  ASSERT_EQ(pv.num_patches, 24);
  ASSERT_EQ(pv.patch_dim, 3 * 3 * 2 * 2);
  ASSERT_EQ(pv.data.size(), 24u * 36u);
  size_t index = 0;
  for (int bi = 0; bi < 2; ++bi) {
    for (int bj = 0; bj < 3; ++bj) {
      for (int di = 0; di < 2; ++di) {
        for (int dj = 0; dj < 2; ++dj) {
          for (int c = 0; c < 3; ++c) {
            for (int tp = 0; tp < 3; ++tp) {
              for (int py = 0; py < 2; ++py) {
                for (int px = 0; px < 2; ++px, ++index) {
                  const int y = 2 * (2 * bi + di) + py;
                  const int x = 2 * (2 * bj + dj) + px;
                  ASSERT_EQ(pv.data[index], image.row(y)[3 * x + c])
                      << "block (" << bi << "," << bj << ") sub (" << di << "," << dj << ") c " << c
                      << " t " << tp << " y " << py << " x " << px;
                }
              }
            }
          }
        }
      }
    }
  }
}

TEST(Preprocess, RejectsSizesAndSettingsItCannotHandle) {
  const PreprocessConfig config;
  EXPECT_THROW(patchify(RgbImage::zeros(320, 200), config), Error);  // 200 is not a multiple of 32
  PreprocessConfig two_means;
  two_means.image_mean = {0.5, 0.5};
  EXPECT_THROW(patchify(RgbImage::zeros(64, 64), two_means), Error);
  PreprocessConfig zero_std;
  zero_std.image_std = {0.5, 0.0, 0.5};
  EXPECT_THROW(patchify(RgbImage::zeros(64, 64), zero_std), Error);
  PreprocessConfig no_merge;
  no_merge.merge_size = 0;
  EXPECT_THROW(patchify(RgbImage::zeros(64, 64), no_merge), Error);
  PreprocessConfig nearest;
  nearest.resample = "nearest";
  EXPECT_THROW(resize_for_model(RgbImage::zeros(50, 50), nearest), Error);
}

struct GoldenComparison {
  long long differing = 0;
  double max_abs = 0.0;
};

GoldenComparison compare_to_golden(const PixelValues& pv, const NpyArray& golden) {
  EXPECT_EQ(golden.shape, (std::vector<int64_t>{pv.num_patches, pv.patch_dim}));
  const std::vector<float> expected = golden.to_float32();
  EXPECT_EQ(expected.size(), pv.data.size());
  GoldenComparison result;
  for (size_t i = 0; i < std::min(expected.size(), pv.data.size()); ++i) {
    if (pv.data[i] != expected[i]) {
      ++result.differing;
      result.max_abs = std::max(result.max_abs, std::fabs(double{pv.data[i]} - expected[i]));
    }
  }
  return result;
}

std::vector<int64_t> grid_of(const PixelValues& pv) { return {pv.grid_t, pv.grid_h, pv.grid_w}; }

TEST(Preprocess, MatchesTransformersPixelValues) {
  const PixelValues pv = preprocess_image(load_png(kTinyDir + "image.png"), PreprocessConfig{});
  const NpyArray grid = read_npy(kTinyDir + "image_grid_thw.npy");
  EXPECT_EQ(grid.shape, (std::vector<int64_t>{1, 3}));
  EXPECT_EQ(grid.to_int64(), grid_of(pv));
  const GoldenComparison c = compare_to_golden(pv, read_npy(kTinyDir + "pixel_values.npy"));
  std::printf("  pixel_values: %lld differing elements, max |diff| %g\n", c.differing, c.max_abs);
  EXPECT_EQ(c.differing, 0);
}

// The slow processor upscales 96x64 to 320x224 with PIL's bicubic, so a Pillow-exact resampler
// reproduces its pixel values exactly too.
TEST(Preprocess, MatchesTransformersOnAnUpscaledImage) {
  const RgbImage image = load_png(kTinyDir + "resize_case_image.png");
  ASSERT_EQ(image.width, 96);
  ASSERT_EQ(image.height, 64);
  const PixelValues pv = preprocess_image(image, PreprocessConfig{});
  EXPECT_EQ(read_npy(kTinyDir + "resize_case_image_grid_thw.npy").to_int64(), grid_of(pv));
  const GoldenComparison c =
      compare_to_golden(pv, read_npy(kTinyDir + "resize_case_pixel_values.npy"));
  std::printf("  resize_case pixel_values: %lld differing elements, max |diff| %g\n", c.differing,
              c.max_abs);
  EXPECT_EQ(c.differing, 0);
}

}  // namespace
}  // namespace taihri
