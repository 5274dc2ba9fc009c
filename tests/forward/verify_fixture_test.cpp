// `taihri verify-fixture` on the shared golden fixture, and the verifier's refusals: a golden
// file it cannot check and a golden tensor that disagrees must both fail.
#include "runtime/fixture/verify_fixture.h"

#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "runtime/image/image.h"
#include "taihri/error.h"
#include "weights_tools/convert.h"

namespace taihri {
namespace {

namespace fs = std::filesystem;

const std::string kShared = TAIHRI_SHARED_DIR;
const std::string kFixture = kShared + "/fixtures/qwen3vl-tiny";
const std::string kTokenizer = kShared + "/tokenizer/tokenizer.json";

std::string run_cli(const std::string& args, int* exit_code) {
  const std::string command = std::string(TAIHRI_CLI) + " " + args + " 2>&1";
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(command.c_str(), "r"), pclose);
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe.get())) > 0) out.append(buf.data(), n);
  const int status = pclose(pipe.release());
  *exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

TEST(VerifyFixture, SharedFixturePassesEveryStage) {
  int code = 0;
  const std::string out = run_cli("verify-fixture " + kFixture, &code);
  EXPECT_EQ(code, 0) << out;
  EXPECT_EQ(out.find("FAIL"), std::string::npos) << out;
  for (const char* stage :
       {"pixel_values", "vision_block3", "vision_deepstack1", "input_ids", "position_ids",
        "text_layer1_after_deepstack", "logits_last4", "prompt_top20", "generated_ids_rep105",
        "gen_rep130_step_top20", "full_position_ids"}) {
    EXPECT_NE(out.find(std::string(stage) + " "), std::string::npos) << stage << "\n" << out;
  }
}

TEST(VerifyFixture, CliRejectsAMissingFolder) {
  int code = 0;
  const std::string out = run_cli("verify-fixture /nonexistent/fixture", &code);
  EXPECT_EQ(code, 1) << out;
}

RgbImage load_image(const std::string& path) {
  return from_cv_mat(cv::imread(path, cv::IMREAD_UNCHANGED));
}

// A copy of the fixture made of links, where single files can be replaced or added.
class FixtureCopy {
 public:
  explicit FixtureCopy(const std::string& name)
      : dir_(fs::temp_directory_path() /
             ("taihri_verify_" + name + "_" + std::to_string(::getpid()))) {
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    for (const auto& entry : fs::directory_iterator(kFixture)) {
      fs::create_symlink(entry.path(), dir_ / entry.path().filename());
    }
  }
  ~FixtureCopy() { fs::remove_all(dir_); }

  // Replaces `name` by a real copy whose last float32 is shifted by `delta`.
  void perturb_last_float(const std::string& name, float delta) {
    const fs::path path = dir_ / name;
    fs::remove(path);
    fs::copy_file(fs::path(kFixture) / name, path);
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(-4, std::ios::end);
    float v;
    f.read(reinterpret_cast<char*>(&v), 4);
    v += delta;
    f.seekp(-4, std::ios::end);
    f.write(reinterpret_cast<const char*>(&v), 4);
  }

  void add_copy(const std::string& from, const std::string& to) {
    fs::copy_file(fs::path(kFixture) / from, dir_ / to);
  }

  std::string path() const { return dir_.string(); }

 private:
  fs::path dir_;
};

const VerifyRow* find_row(const std::vector<VerifyRow>& rows, const std::string& stage) {
  for (const VerifyRow& r : rows) {
    if (r.stage == stage) return &r;
  }
  return nullptr;
}

class VerifyFixtureRefusals : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    ConvertOptions convert;
    convert.fallback_tokenizer = kTokenizer;
    model_ = std::make_unique<ModelFile>(convert_hf_in_memory(kFixture, convert));
  }
  static void TearDownTestSuite() { model_.reset(); }

  std::vector<VerifyRow> verify(const std::string& dir) {
    VerifyOptions options;
    options.load_image = load_image;
    return verify_fixture(dir, *model_, options);
  }

  static std::unique_ptr<ModelFile> model_;
};

std::unique_ptr<ModelFile> VerifyFixtureRefusals::model_;

TEST_F(VerifyFixtureRefusals, UnknownGoldenFileFails) {
  FixtureCopy copy("unknown");
  // A fifth vision block does not exist in a depth-4 encoder: nothing can check it.
  copy.add_copy("vision_block0.npy", "vision_block4.npy");
  const std::vector<VerifyRow> rows = verify(copy.path());
  EXPECT_FALSE(all_pass(rows));
  const VerifyRow* row = find_row(rows, "vision_block4");
  ASSERT_NE(row, nullptr);
  EXPECT_FALSE(row->pass);
  EXPECT_TRUE(find_row(rows, "vision_block3")->pass);
}

TEST_F(VerifyFixtureRefusals, DisagreeingGoldenTensorFails) {
  FixtureCopy copy("perturbed");
  copy.perturb_last_float("text_layer1_out.npy", 2e-4f);
  copy.perturb_last_float("gen_rep130_step_top20_scores.npy", 1e-3f);
  const std::vector<VerifyRow> rows = verify(copy.path());
  EXPECT_FALSE(all_pass(rows));
  const VerifyRow* layer = find_row(rows, "text_layer1_out");
  ASSERT_NE(layer, nullptr);
  EXPECT_FALSE(layer->pass);
  EXPECT_NEAR(layer->max_error, 2e-4, 2e-5);
  const VerifyRow* scores = find_row(rows, "gen_rep130_step_top20");
  ASSERT_NE(scores, nullptr);
  EXPECT_FALSE(scores->pass);
  EXPECT_TRUE(find_row(rows, "text_layer0_out")->pass);
}

TEST_F(VerifyFixtureRefusals, WithoutManifestThePromptComesFromInputIds) {
  // The chat structure is recovered by decoding input_ids, the penalties from the file tags.
  FixtureCopy copy("nomanifest");
  fs::remove(fs::path(copy.path()) / "manifest.json");
  const std::vector<VerifyRow> rows = verify(copy.path());
  EXPECT_TRUE(all_pass(rows));
  ASSERT_NE(find_row(rows, "input_ids"), nullptr);
  ASSERT_NE(find_row(rows, "generated_ids_rep130"), nullptr);
  EXPECT_TRUE(find_row(rows, "gen_rep130_step_top20")->pass);
}

TEST_F(VerifyFixtureRefusals, FolderWithoutImageIsAnError) {
  FixtureCopy copy("noimage");
  fs::remove(fs::path(copy.path()) / "image.png");
  EXPECT_THROW(verify(copy.path()), Error);
}

}  // namespace
}  // namespace taihri
