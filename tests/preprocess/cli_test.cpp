// `taihri preprocess` end to end: what it writes equals Pillow's output, and bad input fails
// with exit code 1.
#include <gtest/gtest.h>

#include <filesystem>

#include <cstdlib>
#include <string>
#include <sys/wait.h>

#include <opencv2/imgcodecs.hpp>

#include "runtime/image/image.h"

namespace taihri {
namespace {

const std::string kFixtureDir = std::string(TAIHRI_SHARED_DIR) + "/fixtures/pillow-resize/";

int run_cli(const std::string& arguments) {
  const std::string command =
      std::string(TAIHRI_CLI) + " preprocess " + arguments + " >/dev/null 2>&1";
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

RgbImage load_png(const std::string& path) {
  return from_cv_mat(cv::imread(path, cv::IMREAD_UNCHANGED));
}

TEST(PreprocessCli, WritesPillowsLanczosResize) {
  const std::string out = ::testing::TempDir() + "cli_lanczos.png";
  ASSERT_EQ(run_cli("--image " + kFixtureDir +
                    "src_3_500x333.png --size 250x166 --filter lanczos --out " + out),
            0);
  EXPECT_EQ(load_png(out).pixels, load_png(kFixtureDir + "out_07_lanczos_250x166.png").pixels);
}

TEST(PreprocessCli, AppliesSmartResizeWithoutASize) {
  const std::string out = ::testing::TempDir() + "cli_smart.png";
  // 96x64 is below min_pixels, so smart_resize upscales it to 320x224, with bicubic.
  ASSERT_EQ(run_cli("--image " + kFixtureDir + "src_1_96x64.png --out " + out), 0);
  EXPECT_EQ(load_png(out).pixels, load_png(kFixtureDir + "out_00_bicubic_320x224.png").pixels);
}

TEST(PreprocessCli, FailsCleanlyOnBadInput) {
  const std::string out = ::testing::TempDir() + "cli_bad.png";
  const std::string image = kFixtureDir + "src_1_96x64.png";
  EXPECT_EQ(run_cli("--image /nonexistent/in.png --out " + out), 1);
  EXPECT_EQ(run_cli("--image " + image + " --size 64 --out " + out), 1);
  EXPECT_EQ(run_cli("--image " + image + " --size 64x32 --filter nearest --out " + out), 1);
  EXPECT_EQ(run_cli("--image " + image + " --size 64x32 --out " + out + ".unknown"), 1);
  EXPECT_EQ(run_cli("--image " + image + " --max-pixels 10 --min-pixels 20 --out " + out), 1);
  EXPECT_EQ(run_cli("--image " + image), 2);  // --out missing: a usage mistake
  // The input is never the output, however the path is written.
  const std::string copy = ::testing::TempDir() + "cli_in_place.png";
  std::filesystem::copy_file(image, copy, std::filesystem::copy_options::overwrite_existing);
  const auto before = std::filesystem::file_size(copy);
  EXPECT_EQ(run_cli("--image " + copy + " --size 32x16 --out " + ::testing::TempDir() + "./cli_in_place.png"), 1);
  EXPECT_EQ(std::filesystem::file_size(copy), before);
}

}  // namespace
}  // namespace taihri
