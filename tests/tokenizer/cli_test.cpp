// `taihri tokenize`: JSON lines in and out, from a tokenizer.json and from a .taihri file.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <unistd.h>

#include "test_util.h"
#include "weights_tools/model_writer.h"
#include "weights_tools/presets.h"

namespace taihri::tok::test {
namespace {

namespace fs = std::filesystem;

struct CliRun {
  int status;
  std::vector<nlohmann::json> lines;
};

CliRun run_cli(const std::string& flags, const std::string& input) {
  fs::path dir = fs::temp_directory_path() / ("taihri_tokenize_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  fs::path in = dir / "in.jsonl", out = dir / "out.jsonl";
  std::ofstream(in, std::ios::binary) << input;
  std::string command = std::string(TAIHRI_CLI) + " tokenize " + flags + " < " + in.string() + " > " + out.string() + " 2>/dev/null";
  int status = std::system(command.c_str());
  CliRun run{status, {}};
  std::istringstream lines(read_file(out.string()));
  std::string line;
  while (std::getline(lines, line)) run.lines.push_back(nlohmann::json::parse(line));
  fs::remove_all(dir);
  return run;
}

const std::string kTokenizerFlag = "--tokenizer " + shared_path("tokenizer/tokenizer.json");

TEST(Cli, EncodesEachLineAndReportsBadOnes) {
  CliRun run = run_cli(kTokenizerFlag,
                    "{\"text\": \"Hello<|im_end|>\"}\n"
                    "not json\n"
                    "{\"ids\": [1]}\n"
                    "\n"
                    "{\"text\": \"e\\u0301\"}\n");
  EXPECT_EQ(run.status, 0);
  ASSERT_EQ(run.lines.size(), 5u);
  EXPECT_EQ(run.lines[0], nlohmann::json::parse(R"({"ids": [9707, 151645]})"));
  EXPECT_TRUE(run.lines[1].contains("error"));
  EXPECT_TRUE(run.lines[2].contains("error"));
  EXPECT_TRUE(run.lines[3].contains("error"));
  EXPECT_EQ(run.lines[4], nlohmann::json::parse(R"({"ids": [963]})"));
}

TEST(Cli, DecodesWithAndWithoutSpecialTokens) {
  const std::string input = "{\"ids\": [151644, 9707, 151645]}\n{\"ids\": [1.5]}\n{\"ids\": [999999]}\n";
  CliRun keep = run_cli(kTokenizerFlag + " --decode", input);
  ASSERT_EQ(keep.lines.size(), 3u);
  EXPECT_EQ(keep.lines[0]["text"], "<|im_start|>Hello<|im_end|>");
  EXPECT_TRUE(keep.lines[1].contains("error"));
  EXPECT_TRUE(keep.lines[2].contains("error"));
  CliRun skip = run_cli(kTokenizerFlag + " --decode --skip-special-tokens", input);
  ASSERT_EQ(skip.lines.size(), 3u);
  EXPECT_EQ(skip.lines[0]["text"], "Hello");
}

TEST(Cli, ReadsTheTokenizerOfAModelFile) {
  fs::path model = fs::temp_directory_path() / ("taihri_tokenize_test_" + std::to_string(::getpid()) + ".taihri");
  ModelWriter writer = ModelWriter::to_file(model.string());
  writer.begin(preset_config("tiny"), taihri().to_blob());
  writer.finish();
  CliRun run = run_cli("--tokenizer " + model.string(), "{\"text\": \"<|kpt2d_start|><261>\"}\n");
  fs::remove(model);
  ASSERT_EQ(run.lines.size(), 1u);
  EXPECT_EQ(run.lines[0], nlohmann::json::parse(R"({"ids": [151669, 151956]})"));
}

TEST(Cli, UnreadableTokenizerFails) {
  EXPECT_NE(run_cli("--tokenizer /nonexistent/tokenizer.json", "").status, 0);
  EXPECT_NE(run_cli("", "").status, 0);
}

}  // namespace
}  // namespace taihri::tok::test
