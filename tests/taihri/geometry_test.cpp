// Focal unification, crop and bin decoding against hand-computed cases (spec/taihri.md §2, §5).
#include <gtest/gtest.h>

#include <cmath>

#include "runtime/image/resample.h"
#include "runtime/taihri/input.h"
#include "taihri/error.h"
#include "taihri/geometry.h"

namespace taihri {
namespace {

TEST(Geometry, PlansTaihrisResizeAndCrop) {
  // 1280x720 at f = 600: s = 1000 / 600, int(2133.33) = 2133, int(1200.0) = 1200; a 1400 crop
  // keeps the height and takes left = (2133 - 1400) // 2 = 366.
  const InputGeometry g = plan_input_geometry(1280, 720, {600, 600, 640, 360}, {1000.0, 1400});
  EXPECT_DOUBLE_EQ(g.scale_x, 1000.0 / 600.0);
  EXPECT_DOUBLE_EQ(g.scale_y, 1000.0 / 600.0);
  EXPECT_EQ(g.scaled_width, 2133);
  EXPECT_EQ(g.scaled_height, 1200);
  EXPECT_EQ(g.crop.left, 366);
  EXPECT_EQ(g.crop.top, 0);
  EXPECT_EQ(g.crop.width, 1400);
  EXPECT_EQ(g.crop.height, 1200);
  EXPECT_DOUBLE_EQ(g.model_intrinsics.fx, 1000.0);
  EXPECT_DOUBLE_EQ(g.model_intrinsics.cx, 640 * (1000.0 / 600.0) - 366);
  EXPECT_DOUBLE_EQ(g.model_intrinsics.cy, 600.0);
}

TEST(Geometry, NoCropByDefaultAndOddCropOffsets) {
  const InputGeometry whole = plan_input_geometry(1000, 500, {2000, 2000, 500, 250}, {});
  EXPECT_EQ(whole.scaled_width, 500);
  EXPECT_EQ(whole.scaled_height, 250);
  EXPECT_EQ(whole.crop.left, 0);
  EXPECT_EQ(whole.crop.width, 500);
  EXPECT_EQ(whole.crop.height, 250);
  // 3000 / 3 = 1000 x 1001: crop 999 -> left (1000 - 999) // 2 = 0, top (1001 - 999) // 2 = 1.
  const InputGeometry odd = plan_input_geometry(3000, 3003, {3000, 3000, 0, 0}, {1000.0, 999});
  EXPECT_EQ(odd.scaled_width, 1000);
  EXPECT_EQ(odd.scaled_height, 1001);
  EXPECT_EQ(odd.crop.left, 0);
  EXPECT_EQ(odd.crop.top, 1);
  EXPECT_EQ(odd.crop.width, 999);
  EXPECT_EQ(odd.crop.height, 999);
}

TEST(Geometry, TruncatesTheScaledSizeLikePythonInt) {
  // 1000 * (1000 / 3000) = 333.33 -> 333; 1001 * (1000 / 1100) = 910.0 -> 910; 999 -> 908.18 -> 908.
  const InputGeometry g = plan_input_geometry(1000, 1001, {3000, 1100, 0, 0}, {});
  EXPECT_EQ(g.scaled_width, 333);
  EXPECT_EQ(g.scaled_height, 910);
  EXPECT_EQ(plan_input_geometry(999, 10, {1100, 1100, 0, 0}, {}).scaled_width, 908);
  // s = 1000 / 1940 first, then 2328 * s = 1199.9999999999998 -> 1199, as in Python; computing
  // 2328 * 1000 / 1940 instead would give 1200.
  EXPECT_EQ(plan_input_geometry(2328, 10, {1940, 1940, 0, 0}, {}).scaled_width, 1199);
}

TEST(Geometry, NonSquarePixelsScaleEachAxis) {
  const InputGeometry g = plan_input_geometry(640, 480, {500, 1000, 320, 240}, {});
  EXPECT_DOUBLE_EQ(g.scale_x, 2.0);
  EXPECT_DOUBLE_EQ(g.scale_y, 1.0);
  EXPECT_EQ(g.scaled_width, 1280);
  EXPECT_EQ(g.scaled_height, 480);
  EXPECT_DOUBLE_EQ(g.model_intrinsics.cx, 640.0);
  EXPECT_DOUBLE_EQ(g.model_intrinsics.cy, 240.0);
  // Bin 999 is the model input's right edge, 1280 px there, 640 px in the original.
  const auto p = bins_to_pixel({999, 999}, g);
  EXPECT_DOUBLE_EQ(p[0], 640.0);
  EXPECT_DOUBLE_EQ(p[1], 480.0);
}

TEST(Geometry, DecodesTwoDimensionalBinsByHand) {
  const InputGeometry g = plan_input_geometry(1280, 720, {600, 600, 640, 360}, {1000.0, 1400});
  const auto p = bins_to_pixel({500, 250}, g);
  EXPECT_DOUBLE_EQ(p[0], (500.0 / 999.0 * 1400 + 366) / (1000.0 / 600.0));
  EXPECT_DOUBLE_EQ(p[1], (250.0 / 999.0 * 1200 + 0) / (1000.0 / 600.0));
  const auto origin = bins_to_pixel({0, 0}, g);
  EXPECT_DOUBLE_EQ(origin[0], 366 * 0.6);
  EXPECT_DOUBLE_EQ(origin[1], 0.0);
  EXPECT_THROW(bins_to_pixel({1000, 0}, g), Error);
  EXPECT_THROW(bins_to_pixel({0, -1}, g), Error);
}

TEST(Geometry, PixelBinPixelRoundTripWithinHalfABin) {
  for (const GeometryOptions& options : {GeometryOptions{1000.0, 0}, GeometryOptions{1000.0, 900}}) {
    const InputGeometry g = plan_input_geometry(1920, 1080, {1400, 1300, 960, 540}, options);
    const double half_bin_u = 0.5 * g.crop.width / 999.0 / g.scale_x;
    const double half_bin_v = 0.5 * g.crop.height / 999.0 / g.scale_y;
    const double u0 = g.crop.left / g.scale_x, u1 = (g.crop.left + g.crop.width) / g.scale_x;
    const double v0 = g.crop.top / g.scale_y, v1 = (g.crop.top + g.crop.height) / g.scale_y;
    for (int i = 0; i <= 40; ++i) {
      const std::array<double, 2> pixel = {u0 + (u1 - u0) * i / 40.0, v0 + (v1 - v0) * (40 - i) / 40.0};
      const auto back = bins_to_pixel(pixel_to_bins(pixel, g), g);
      EXPECT_LE(std::abs(back[0] - pixel[0]), half_bin_u + 1e-9) << i;
      EXPECT_LE(std::abs(back[1] - pixel[1]), half_bin_v + 1e-9) << i;
    }
    // Outside the crop: the edge bins.
    EXPECT_EQ(pixel_to_bins({-100.0, 1e6}, g), (std::array<int, 2>{0, 999}));
  }
}

TEST(Geometry, ThreeDimensionalBinEdges) {
  const InteractionVolume v;
  EXPECT_EQ(bins_to_metres({0, 0, 0}, v), (std::array<double, 3>{-2.5, -2.5, 0.0}));
  EXPECT_EQ(bins_to_metres({999, 999, 999}, v), (std::array<double, 3>{2.5, 2.5, 4.0}));
  const auto mid = bins_to_metres({500, 499, 250}, v);
  // x and y near 0 are differences of two terms near 2.5, so they carry the terms' rounding, not
  // a few ulps of their own. Rounding N / 999 * 5 before subtracting 2.5, or fusing it into one
  // multiply-add (aarch64 compilers contract it), changes the result by at most half an ulp of
  // 2.5 (2.2e-16); either way it is within 5e-16 of the exact value (N / 999 is off by
  // <= 5.6e-17, times 5).
  const double cancel_tol = 1e-15;
  EXPECT_NEAR(mid[0], 500 / 999.0 * 5 - 2.5, cancel_tol);
  EXPECT_NEAR(mid[1], 499 / 999.0 * 5 - 2.5, cancel_tol);
  EXPECT_DOUBLE_EQ(mid[2], 250 / 999.0 * 4);
  EXPECT_EQ(metres_to_bins({-2.5, 2.5, 4.0}, v), (std::array<int, 3>{0, 999, 999}));
  EXPECT_EQ(metres_to_bins(mid, v), (std::array<int, 3>{500, 499, 250}));
  EXPECT_EQ(metres_to_bins({-9.0, 9.0, NAN}, v), (std::array<int, 3>{0, 999, 0}));
  const InteractionVolume other{-1, 1, -2, 0, 0.5, 2.5};
  EXPECT_EQ(bins_to_metres({0, 999, 999}, other), (std::array<double, 3>{-1.0, 0.0, 2.5}));
  EXPECT_THROW(bins_to_metres({0, 0, 1000}, v), Error);
  EXPECT_THROW(validate_volume({1, 1, 0, 1, 0, 1}), Error);
  EXPECT_THROW(validate_volume({0, 1, 0, NAN, 0, 1}), Error);
}

TEST(Geometry, RefusesBadIntrinsicsAndSizes) {
  const GeometryOptions o;
  EXPECT_THROW(plan_input_geometry(100, 100, {0, 1, 0, 0}, o), Error);
  EXPECT_THROW(plan_input_geometry(100, 100, {1, -5, 0, 0}, o), Error);
  EXPECT_THROW(plan_input_geometry(100, 100, {NAN, 1, 0, 0}, o), Error);
  EXPECT_THROW(plan_input_geometry(100, 100, {1, INFINITY, 0, 0}, o), Error);
  EXPECT_THROW(plan_input_geometry(100, 100, {100, 100, NAN, 0}, o), Error);
  EXPECT_THROW(plan_input_geometry(0, 100, {100, 100, 0, 0}, o), Error);
  EXPECT_THROW(plan_input_geometry(100, -1, {100, 100, 0, 0}, o), Error);
  EXPECT_THROW(plan_input_geometry(100, 100, {100, 100, 0, 0}, {1000.0, -1}), Error);
  EXPECT_THROW(plan_input_geometry(100, 100, {100, 100, 0, 0}, {0.0, 0}), Error);
  // Focal in metres (0.004) would ask for a 25-million-pixel-wide image.
  EXPECT_THROW(plan_input_geometry(100, 100, {0.004, 0.004, 0, 0}, o), Error);
  // A huge focal shrinks to nothing.
  EXPECT_THROW(plan_input_geometry(100, 100, {1e6, 1e6, 0, 0}, o), Error);
}

TEST(Geometry, UnifiesFocalAndCropsTheImage) {
  RgbImage image = RgbImage::zeros(60, 40);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width * 3; ++x) image.row(y)[x] = uint8_t((x * 7 + y * 13) & 255);
  }
  const ModelInput input = unify_focal_and_crop(image, {2000, 2000, 30, 20}, {1000.0, 24});
  EXPECT_EQ(input.geometry.scaled_width, 30);
  EXPECT_EQ(input.geometry.scaled_height, 20);
  ASSERT_EQ(input.image.width, 24);
  ASSERT_EQ(input.image.height, 20);
  const RgbImage expected = crop(resize(image, 30, 20, ResampleFilter::Lanczos), {3, 0, 24, 20});
  EXPECT_EQ(input.image.pixels, expected.pixels);
  // f = 1000 leaves the size alone: no resampling, the same pixels.
  const ModelInput same = unify_focal_and_crop(image, {1000, 1000, 30, 20}, {});
  EXPECT_EQ(same.image.pixels, image.pixels);
}

TEST(Geometry, TaskConfigSuppliesFocalAndVolume) {
  TaskConfig task;
  task.unified_focal = 800;
  task.volume_z_max = 6;
  EXPECT_DOUBLE_EQ(geometry_options(task, 1400).unified_focal, 800);
  EXPECT_EQ(geometry_options(task, 1400).crop, 1400);
  EXPECT_DOUBLE_EQ(interaction_volume(task).z_max, 6);
  EXPECT_DOUBLE_EQ(interaction_volume(task).x_min, -2.5);
}

}  // namespace
}  // namespace taihri
