// The command line as a new user meets it (issue 27): help on stdout for every command with a line
// per flag, usage mistakes as one line and exit 2, `-` for standard input and output, checks that
// catch a wrong camera or task before an answer is trusted, rounded numbers with problem codes and
// the model's identity, parse --model reproducing run, bench's default request and table, inspect.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

const std::string kModel = std::string(TAIHRI_DEMO_DIR) + "/taihri-demo-q8.taihri";
const std::string kImages = std::string(TAIHRI_DEMO_DIR) + "/images";
const std::string kFrame0 = kImages + "/frame0.png";
// frame0.json's camera.
const std::string kCamera0 = " --fx 976.783 --cx 441.041 --cy 321.067 ";

struct CliRun {
  int code;
  std::string out, err;
};

std::string slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

fs::path scratch_dir() {
  const fs::path dir = fs::path(testing::TempDir()) / ("cli_conventions_" + std::to_string(getpid()));
  fs::create_directories(dir);
  return dir;
}

// Runs `taihri ARGS` in `cwd` (the scratch folder by default).
CliRun cli(const std::string& args, const fs::path& cwd = scratch_dir()) {
  const fs::path out = scratch_dir() / "out.txt", err = scratch_dir() / "err.txt";
  const std::string cmd = "cd '" + cwd.string() + "' && " + std::string(TAIHRI_CLI) + " " + args + " > " +
                          out.string() + " 2> " + err.string();
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// The command names `taihri --help` lists under a heading that starts with `heading`.
std::vector<std::string> listed_commands(const std::string& overview, const std::string& heading) {
  std::vector<std::string> names;
  bool inside = false;
  for (const std::string& line : lines_of(overview)) {
    if (line.empty()) continue;
    if (line[0] != ' ') {
      inside = line.rfind(heading, 0) == 0;
      continue;
    }
    if (inside) names.push_back(line.substr(2, line.find(' ', 2) - 2));
  }
  return names;
}

TEST(CliHelp, EveryCommandPrintsALinePerFlagOnStdout) {
  const CliRun overview = cli("--help");
  ASSERT_EQ(overview.code, 0) << overview.err;
  EXPECT_TRUE(overview.err.empty());
  const std::vector<std::string> users = listed_commands(overview.out, "commands:");
  const std::vector<std::string> developers = listed_commands(overview.out, "developer commands");
  for (const char* name : {"run", "serve", "parse", "eval", "align", "bench", "inspect", "convert", "cpu"}) {
    EXPECT_NE(std::find(users.begin(), users.end(), name), users.end()) << name << "\n" << overview.out;
  }
  EXPECT_EQ(std::set<std::string>(developers.begin(), developers.end()),
            (std::set<std::string>{"make-random", "preprocess", "tokenize", "verify-fixture"}))
      << overview.out;

  std::vector<std::string> all = users;
  all.insert(all.end(), developers.begin(), developers.end());
  const std::regex flag_line(R"(^  (-., |    )--([a-z0-9-]+)( \S+)?(.*)$)");
  for (const std::string& name : all) {
    const CliRun help = cli(name + " --help");
    ASSERT_EQ(help.code, 0) << name << ": " << help.err;
    EXPECT_TRUE(help.err.empty()) << name;
    EXPECT_EQ(help.out.rfind("usage: taihri " + name, 0), 0u) << help.out;
    EXPECT_EQ(cli("help " + name).out, help.out) << name;
    EXPECT_EQ(cli(name + " -h").out, help.out) << name;
    // Every flag line has its meaning on the same line or on the next, indented one.
    const std::vector<std::string> lines = lines_of(help.out);
    int flags = 0;
    for (size_t i = 0; i < lines.size(); ++i) {
      std::smatch m;
      if (!std::regex_match(lines[i], m, flag_line)) continue;
      ++flags;
      const bool described_here = m[4].str().find_first_not_of(' ') != std::string::npos;
      const bool described_below = i + 1 < lines.size() && lines[i + 1].rfind(std::string(30, ' '), 0) == 0 &&
                                   lines[i + 1].find_first_not_of(' ') != std::string::npos;
      EXPECT_TRUE(described_here || described_below) << name << ": --" << m[2] << " has no description";
    }
    EXPECT_GE(flags, 1) << name << "\n" << help.out;
  }
  // The conventions a first-time user asked about, said where they apply.
  const std::string run_help = cli("run --help").out;
  for (const char* said : {"(default: --fx)", "0: one per physical core", "alone it asks for the task's",
                           "focal-unified image", "- reads it from standard input"}) {
    EXPECT_NE(run_help.find(said), std::string::npos) << said;
  }
  const std::string convert_help = cli("convert --help").out;
  for (const char* type : {"f32 (default", "bf16", "q8", "q4 (", "q4_0"}) {
    EXPECT_NE(convert_help.find(type), std::string::npos) << type;
  }
}

TEST(CliConventions, UsageMistakesAreOneLineAndExitTwo) {
  struct Case {
    std::string args, says;
  };
  for (const Case& c : std::vector<Case>{{"", "no command given"},
                                         {"frobnicate", "unknown command 'frobnicate'"},
                                         {"help frobnicate", "unknown command 'frobnicate'"},
                                         {"run -m", "needs a value"},
                                         {"run --model " + kModel + " stray", "unexpected argument 'stray'"},
                                         {"run --bogus 1", "unknown flag --bogus"},
                                         {"run -x", "unknown flag -x"},
                                         {"inspect", "give the model file once"},
                                         {"convert only-one", "missing argument <out.taihri>"},
                                         {"cpu --threads 2", "unknown flag --threads"}}) {
    const CliRun r = cli(c.args);
    EXPECT_EQ(r.code, 2) << c.args << ": " << r.err;
    EXPECT_NE(r.err.find(c.says), std::string::npos) << c.args << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << c.args;
  }
  // A value that is wrong, rather than a malformed command line, is exit 1.
  const CliRun bad = cli("run --model " + kModel + " --image " + kFrame0 + kCamera0 + "--threads -3 --task hug");
  EXPECT_EQ(bad.code, 1) << bad.err;
}

TEST(CliConventions, DashIsStandardInputAndOutput) {
  const fs::path dir = scratch_dir() / "dash";
  fs::create_directories(dir);
  const std::string question = kCamera0 + "--keypoints right_wrist,left_wrist --threads 1";
  const CliRun from_file = cli("run --model " + kModel + " --image " + kFrame0 + question, dir);
  ASSERT_EQ(from_file.code, 0) << from_file.err;
  const CliRun piped = cli("run --model " + kModel + " --image - --json -" + question + " < " + kFrame0, dir);
  ASSERT_EQ(piped.code, 0) << piped.err;
  Json a = Json::parse(from_file.out), b = Json::parse(piped.out);
  for (Json* j : {&a, &b}) {
    j->erase("timings_ms");
    j->erase("image");
  }
  EXPECT_EQ(a, b);
  EXPECT_FALSE(fs::exists(dir / "-")) << "--json - wrote a file named '-'";
}

TEST(RunChecks, MistakenPathsNameTheFlagThatFits) {
  // The image is read before the model loads: a missing model is not what this run reports.
  const CliRun folder = cli("run --model /nonexistent.taihri --image " + kImages + kCamera0 + "--task hug");
  EXPECT_EQ(folder.code, 1);
  EXPECT_NE(folder.err.find("--image-dir"), std::string::npos) << folder.err;
  const CliRun checkpoint =
      cli("run --model " + std::string(TAIHRI_DEMO_DIR) + "/hf --image " + kFrame0 + kCamera0 + "--task hug");
  EXPECT_EQ(checkpoint.code, 1);
  EXPECT_NE(checkpoint.err.find("taihri convert"), std::string::npos) << checkpoint.err;
  // --json naming the input image is refused and the image is left as it was.
  const fs::path copy = scratch_dir() / "frame0_copy.png";
  fs::copy_file(kFrame0, copy, fs::copy_options::overwrite_existing);
  const std::string before = slurp(copy);
  const CliRun clobber = cli("run --model " + kModel + " --image " + copy.string() + kCamera0 + "--task hug --json " +
                             copy.string());
  EXPECT_EQ(clobber.code, 1);
  EXPECT_NE(clobber.err.find("input image"), std::string::npos) << clobber.err;
  EXPECT_EQ(slurp(copy), before);
}

TEST(RunChecks, APrincipalPointOutsideTheImageIsAnErrorAndFarFromTheCentreAProblem) {
  const std::string base = "run --model " + kModel + " --threads 1 --image " + kFrame0 + " --fx 976.783 --task hug ";
  const CliRun outside = cli(base + "--cx 99999 --cy 321.067");
  EXPECT_EQ(outside.code, 1);
  EXPECT_NE(outside.err.find("outside the"), std::string::npos) << outside.err;
  // 0.5 px: normalised coordinates given as pixels.
  const CliRun corner = cli(base + "--cx 0.5 --cy 0.5");
  ASSERT_EQ(corner.code, 0) << corner.err;
  const Json j = Json::parse(corner.out);
  ASSERT_FALSE(j["problems"].empty());
  EXPECT_EQ(j["problems"][0]["code"], "principal_point_off_centre") << j["problems"];
  const CliRun centred = cli(base + "--cx 441.041 --cy 321.067");
  ASSERT_EQ(centred.code, 0) << centred.err;
  const Json centred_json = Json::parse(centred.out);
  for (const Json& p : centred_json["problems"]) EXPECT_NE(p["code"], "principal_point_off_centre");
}

TEST(RunChecks, ATaskBesideKeypointsWithoutItsTargetIsRefused) {
  const CliRun r = cli("run --model " + kModel + " --image " + kFrame0 + kCamera0 + "--task hand_shake --keypoints left_knee");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("right_wrist"), std::string::npos) << r.err;
  // Beside a prompt the answer decides; a target it lacks is a problem with its code.
  const CliRun parsed = cli(
      "parse --image-size 640x480 --fx 600 --cx 320 --cy 240 --task hand_shake --text "
      "'<|kpt2d_start|><|left_knee|><500>, <500><|kpt2d_end|><|kpt3d_start|><|left_knee|><500>, <500>, <500>"
      "<|kpt3d_end|>'");
  ASSERT_EQ(parsed.code, 0) << parsed.err;
  const Json j = Json::parse(parsed.out);
  EXPECT_EQ(j["task"]["missing"], Json::array({"right_wrist"}));
  ASSERT_EQ(j["problems"].size(), 1u) << j["problems"];
  EXPECT_EQ(j["problems"][0]["code"], "task_target_missing");
  EXPECT_EQ(j["problems"][0]["joint"], "right_wrist");
}

// The number of digits after the point in each number of `value`, recursively.
void collect_decimals(const Json& value, std::vector<int>& out) {
  if (value.is_number_float()) {
    const std::string text = Json(value).dump();
    const size_t dot = text.find('.');
    out.push_back(dot == std::string::npos || text.find('e') != std::string::npos ? 0 : int(text.size() - dot - 1));
  } else if (value.is_structured()) {
    for (const Json& v : value) collect_decimals(v, out);
  }
}

TEST(ResultJson, NumbersAreRoundedUnlessFullPrecisionAndTheModelIsNamed) {
  const std::string base = "run --model " + kModel + " --threads 1 --image " + kFrame0 + kCamera0 +
                           "--keypoints right_wrist,left_wrist,head ";
  const CliRun rounded = cli(base);
  const CliRun full = cli(base + "--full-precision");
  ASSERT_EQ(rounded.code, 0) << rounded.err;
  ASSERT_EQ(full.code, 0) << full.err;
  const Json r = Json::parse(rounded.out), f = Json::parse(full.out);
  std::vector<int> metres, pixels, full_digits;
  collect_decimals(r["keypoints_3d"], metres);
  collect_decimals(r["keypoints_2d"], pixels);
  collect_decimals(f["keypoints_3d"], full_digits);
  ASSERT_FALSE(metres.empty());
  for (int d : metres) EXPECT_LE(d, 4);
  for (int d : pixels) EXPECT_LE(d, 2);
  EXPECT_GT(*std::max_element(full_digits.begin(), full_digits.end()), 4);
  for (const auto& [joint, p] : f["keypoints_3d"].items()) {
    if (p.is_null()) continue;
    for (size_t a = 0; a < 3; ++a) EXPECT_NEAR(r["keypoints_3d"][joint][a].get<double>(), p[a].get<double>(), 0.5e-4);
  }
  // The stream mode writes the same digits, and all of them when asked.
  const fs::path line = scratch_dir() / "request.jsonl";
  std::ofstream(line) << Json{{"image", kFrame0},
                              {"intrinsics", {{"fx", 976.783}, {"cx", 441.041}, {"cy", 321.067}}},
                              {"keypoints", {"right_wrist", "left_wrist", "head"}}}
                             .dump()
                      << "\n";
  const CliRun streamed = cli("run --model " + kModel + " --threads 1 --stream < " + line.string());
  const CliRun streamed_full = cli("run --model " + kModel + " --threads 1 --stream --full-precision < " + line.string());
  ASSERT_EQ(streamed.code, 0) << streamed.err;
  ASSERT_EQ(streamed_full.code, 0) << streamed_full.err;
  EXPECT_EQ(Json::parse(streamed.out)["keypoints_3d"], r["keypoints_3d"]);
  EXPECT_EQ(Json::parse(streamed_full.out)["keypoints_3d"], f["keypoints_3d"]);
  const Json& model = r["runtime"]["model"];
  EXPECT_EQ(model["file"], "taihri-demo-q8.taihri");
  EXPECT_TRUE(std::regex_match(model["content_hash"].get<std::string>(), std::regex("[0-9a-f]{16}"))) << model;
  // Another model file (the same weights at q4) has another hash; the same file the same one.
  const CliRun other = cli("run --model " + std::string(TAIHRI_DEMO_MODELS) + "/taihri-demo-q4.taihri --threads 1 --image " +
                           kFrame0 + kCamera0 + "--keypoints right_wrist");
  ASSERT_EQ(other.code, 0) << other.err;
  EXPECT_NE(Json::parse(other.out)["runtime"]["model"]["content_hash"], model["content_hash"]);
  EXPECT_EQ(f["runtime"]["model"], model);
}

TEST(ParseCli, WithTheModelFileItReproducesRunsPixelsAndMetres) {
  // parse decodes the bins the answer wrote, so run decodes them the same way (the demo model's
  // default is the distributions' median, which text alone cannot give).
  const CliRun ran = cli("run --model " + kModel + " --threads 1 --bin-decoding argmax --image " + kFrame0 + kCamera0 +
                         "--keypoints right_wrist,left_elbow,head");
  ASSERT_EQ(ran.code, 0) << ran.err;
  const Json r = Json::parse(ran.out);
  const fs::path text = scratch_dir() / "answer.txt";
  std::ofstream(text) << r["raw_text"].get<std::string>();
  const std::string parse = "parse --text-file " + text.string() + " --image-size 924x693" + kCamera0 +
                            "--keypoints right_wrist,left_elbow,head ";
  const CliRun with_model = cli(parse + "--model " + kModel);
  ASSERT_EQ(with_model.code, 0) << with_model.err;
  const Json p = Json::parse(with_model.out);
  EXPECT_EQ(p["keypoints_2d"], r["keypoints_2d"]);
  EXPECT_EQ(p["keypoints_3d"], r["keypoints_3d"]);
  EXPECT_EQ(p["input"], r["input"]);
  // The same through --unified-focal; TAIHRI's 1000 (no flag) puts the demo model's pixels elsewhere.
  const CliRun by_focal = cli(parse + "--unified-focal 200");
  ASSERT_EQ(by_focal.code, 0) << by_focal.err;
  EXPECT_EQ(Json::parse(by_focal.out)["keypoints_2d"], r["keypoints_2d"]);
  const CliRun stock = cli(parse);
  ASSERT_EQ(stock.code, 0) << stock.err;
  EXPECT_NE(Json::parse(stock.out)["keypoints_2d"], r["keypoints_2d"]);
  EXPECT_EQ(cli(parse + "--model " + kModel + " --unified-focal 200").code, 1);
}

TEST(BenchCli, DefaultsToOneRealRequestAndPrintsATable) {
  const fs::path json = scratch_dir() / "bench.json";
  const CliRun table = cli("bench --model " + kModel + " --threads 1 --json " + json.string());
  ASSERT_EQ(table.code, 0) << table.err;
  for (const char* row : {"| stage", "| load", "| vision ", "| prefill pp", "| decode tg", "| ttft", "| total"}) {
    EXPECT_NE(table.out.find(row), std::string::npos) << row << "\n" << table.out;
  }
  const Json j = Json::parse(slurp(json));
  // The frame of the 448x448 request, and the text of a real question around it (the demo
  // vocabulary spells words nearly letter by letter: a hundred-odd tokens), not 512 random ones.
  const fs::path explicit_json = scratch_dir() / "bench448.json";
  ASSERT_EQ(cli("bench --model " + kModel + " --threads 1 --image-size 448x448 --prompt-tokens 1 --gen-tokens 1 --json " +
                explicit_json.string())
                .code,
            0);
  EXPECT_EQ(j["model_input"], Json::parse(slurp(explicit_json))["model_input"]);
  const int64_t text_tokens = j["prompt_tokens"].get<int64_t>() - j["image_tokens"].get<int64_t>();
  EXPECT_GT(text_tokens, 10);
  EXPECT_NE(text_tokens, 512);
  EXPECT_GE(j["gen_tokens"].get<int64_t>(), 20);
  const CliRun as_json = cli("bench --model " + kModel + " --threads 1 --no-image --prompt-tokens 4 --gen-tokens 2 --json -");
  ASSERT_EQ(as_json.code, 0) << as_json.err;
  const Json k = Json::parse(as_json.out);
  EXPECT_EQ(k["image_tokens"], 0);
  EXPECT_EQ(k["prompt_tokens"], 4);
}

TEST(InspectCli, SummarisesTheFileAndWritesJson) {
  const CliRun text = cli("inspect --model " + kModel + " --config-only");
  ASSERT_EQ(text.code, 0) << text.err;
  EXPECT_NE(lines_of(text.out).at(0).find("million parameters in 115 tensors"), std::string::npos) << text.out;
  const CliRun json = cli("inspect " + kModel + " --json");
  ASSERT_EQ(json.code, 0) << json.err;
  const Json j = Json::parse(json.out);
  EXPECT_GT(j["parameters"].get<int64_t>(), 0);
  EXPECT_FALSE(j["tensors"].empty());
  EXPECT_TRUE(j["bytes_by_type"].contains("q8_0")) << j["bytes_by_type"];
  EXPECT_EQ(cli("inspect " + kModel + " --model " + kModel).code, 2);
}

TEST(ExtrinsicsFiles, RosAndOpenCvFormsGiveTheSameTransformAndBadFilesSayWhatWasExpected) {
  const fs::path dir = scratch_dir();
  // A 90-degree turn about z and a translation, written four ways.
  const std::vector<std::string> forms = {
      R"({"camera_to_base": [[0,-1,0,0.5],[1,0,0,0.1],[0,0,1,0.2],[0,0,0,1]]})",
      R"([[0,-1,0,0.5],[1,0,0,0.1],[0,0,1,0.2]])",
      R"({"translation": [0.5, 0.1, 0.2], "rotation": [0, 0, 0.70710678118, 0.70710678118]})",
      R"({"transform": {"translation": {"x": 0.5, "y": 0.1, "z": 0.2},
                        "rotation": {"x": 0, "y": 0, "z": 0.70710678118, "w": 0.70710678118}}})"};
  const std::string answer =
      "'<|kpt2d_start|><|right_wrist|><500>, <500><|kpt2d_end|><|kpt3d_start|><|right_wrist|><600>, <500>, <500>"
      "<|kpt3d_end|>'";
  Json first;
  for (size_t i = 0; i < forms.size(); ++i) {
    const fs::path file = dir / ("extrinsics" + std::to_string(i) + ".json");
    std::ofstream(file) << forms[i];
    const CliRun r = cli("parse --image-size 640x480 --fx 600 --cx 320 --cy 240 --extrinsics " + file.string() +
                         " --text " + answer);
    ASSERT_EQ(r.code, 0) << forms[i] << ": " << r.err;
    const Json robot = Json::parse(r.out)["keypoints_robot"]["right_wrist"];
    if (i == 0) first = robot;
    for (size_t a = 0; a < 3; ++a) EXPECT_NEAR(robot[a].get<double>(), first[a].get<double>(), 1e-4) << forms[i];
  }
  struct Bad {
    std::string text, says;
  };
  for (const Bad& b : std::vector<Bad>{{"{\"camera_to_base\": [[1,0,0,0],\n  [0,1,0,0] x", ":2:"},
                                       {"{\"camera_to_base\": [[1,0,0,0],\n  [0,1,0,0] x", "expected {\"camera_to_base\""},
                                       {R"({"pose": 1})", "not an extrinsics file; expected"},
                                       {R"({"translation": [0,0,0], "rotation": [0,0,0,2]})", "unit quaternion"}}) {
    const fs::path file = dir / "bad_extrinsics.json";
    std::ofstream(file) << b.text;
    const CliRun r = cli("parse --image-size 640x480 --fx 600 --cx 320 --cy 240 --extrinsics " + file.string() +
                         " --text " + answer);
    EXPECT_EQ(r.code, 1) << b.text;
    EXPECT_NE(r.err.find(b.says), std::string::npos) << b.text << ": " << r.err;
    EXPECT_EQ(r.err.find("json.exception"), std::string::npos) << r.err;
  }
}

}  // namespace
