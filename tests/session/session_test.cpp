// The whole request path on tiny random models: valid answers for every mode and vocabulary,
// jump-forward that changes nothing but the number of forward passes, and clear errors.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <unistd.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "runtime/image/image.h"
#include "taihri/error.h"
#include "taihri/session.h"
#include "tokenizer/tokenizer.h"
#include "weights_tools/make_random.h"
#include "tiny_sessions.h"

namespace taihri {
namespace {

// The messages of a malformed answer's problems, without the trust codes (at_border,
// out_of_frame) that a random model's arbitrary bins raise in a well-formed one.
std::vector<std::string> parser_problems(const KeypointResult& r) {
  std::vector<std::string> out;
  for (const Problem& p : r.problems) {
    if (p.code != "at_border" && p.code != "out_of_frame") out.push_back(p.message);
  }
  return out;
}

// A Rex-Omni-style vocabulary: the stock tokenizer with its last 1,000 ordinary ids (150643 ..
// 151642) respelled as the bins <0> .. <999>, added tokens so text encodes to them; merges that
// made or used the old spellings are dropped. Written next to the test model it goes into.
std::filesystem::path rex_dir() {
  return std::filesystem::path(::testing::TempDir()) / ("taihri_rex_" + std::to_string(::getpid()));
}

std::string rex_tokenizer_path() { return (rex_dir() / "tokenizer_rex.json").string(); }

std::string rex_style_model() {
  namespace fs = std::filesystem;
  const fs::path dir = rex_dir();
  fs::create_directories(dir);
  std::ifstream in(std::string(TAIHRI_SHARED_DIR) + "/tokenizer/tokenizer.json");
  nlohmann::json t = nlohmann::json::parse(in);
  nlohmann::json& vocab = t["model"]["vocab"];
  std::set<std::string> respelled;
  for (auto it = vocab.begin(); it != vocab.end();) {
    const int64_t id = it.value().get<int64_t>();
    if (id >= 150643 && id < 151643) {
      respelled.insert(it.key());
      it = vocab.erase(it);
    } else {
      ++it;
    }
  }
  nlohmann::json merges = nlohmann::json::array();
  for (const auto& m : t["model"]["merges"]) {
    const std::string a = m[0], b = m[1];
    if (!respelled.count(a) && !respelled.count(b) && !respelled.count(a + b)) merges.push_back(m);
  }
  t["model"]["merges"] = merges;
  for (int n = 0; n < 1000; ++n) {
    std::string bin = "<";  // appended piece by piece: GCC 12 misreports "<" + s + ">" (-Wrestrict)
    bin += std::to_string(n);
    bin += '>';
    vocab[bin] = 150643 + n;
    t["added_tokens"].push_back({{"id", 150643 + n}, {"content", bin}, {"single_word", false}, {"lstrip", false},
                                 {"rstrip", false}, {"normalized", false}, {"special", false}});
  }
  const std::string tokenizer = rex_tokenizer_path();
  std::ofstream(tokenizer) << t.dump();
  RandomModelOptions options;
  options.tokenizer = tokenizer;
  options.seed = 7;
  const std::string model = (dir / "tiny_random_rex_vocab.taihri").string();
  make_random_model(model, options);
  return model;
}

Session& rex_vocab_session() {
  static std::unique_ptr<Session> s = Session::open(rex_style_model());
  return *s;
}

void expect_complete(const Result& r, const std::vector<std::string>& joints) {
  ASSERT_EQ(r.keypoints.keypoints_2d.size(), joints.size()) << r.keypoints.raw_text;
  for (size_t i = 0; i < joints.size(); ++i) {
    EXPECT_EQ(r.keypoints.keypoints_2d[i].name, joints[i]);
    EXPECT_TRUE(r.keypoints.keypoints_2d[i].visible) << r.keypoints.raw_text;
    EXPECT_TRUE(r.keypoints.keypoints_3d[i].visible) << r.keypoints.raw_text;
    const auto& p = r.keypoints.keypoints_3d[i];
    EXPECT_GE(p.x, -2.5);
    EXPECT_LE(p.x, 2.5);
    EXPECT_GE(p.z, 0.0);
    EXPECT_LE(p.z, 4.0);
  }
  EXPECT_TRUE(parser_problems(r.keypoints).empty()) << r.keypoints.raw_text;
  EXPECT_NE(r.keypoints.raw_text.find("<|im_end|>"), std::string::npos);
}

TEST(Session, RequestedJointsInBothVocabularies) {
  std::vector<std::string> joints = {"left_shoulder", "left_elbow", "left_wrist"};
  for (Session* s : {&stock_session(), &taihri_vocab_session()}) {
    Request r = small_request();
    r.joints = joints;
    Result res = s->run(r);
    expect_complete(res, joints);
    EXPECT_EQ(res.requested_joints, (std::vector<int>{16, 18, 20}));
    EXPECT_GT(res.timings.image_tokens, 0);
    EXPECT_GT(res.timings.total_ms, 0);
    EXPECT_LT(res.timings.forward_passes, res.timings.generated_tokens);
  }
}

TEST(Session, RexStyleVocabularyWritesBinsAsSingleTokens) {
  Request r = small_request();
  r.joints = {"left_wrist", "head"};
  r.options.box = BoxMode::kOn;
  const Result res = rex_vocab_session().run(r);
  expect_complete(res, r.joints);
  ASSERT_TRUE(res.keypoints.box.has_value()) << res.keypoints.raw_text;
  // Every bin is one token, and the answer is the tokenizer's own (canonical) encoding.
  const tok::Tokenizer tokenizer = tok::Tokenizer::from_json_file(rex_tokenizer_path());
  EXPECT_EQ(tokenizer.encode("<136>"), (std::vector<int32_t>{150643 + 136}));
  EXPECT_EQ(int64_t(tokenizer.encode(res.keypoints.raw_text).size()), res.timings.generated_tokens)
      << res.keypoints.raw_text;
  r.joints.clear();
  r.instruction = "Wave at me with your left hand.";
  r.options.box = BoxMode::kOff;
  const Result free = rex_vocab_session().run(r);
  EXPECT_GE(free.keypoints.keypoints_2d.size(), 1u) << free.keypoints.raw_text;
  EXPECT_TRUE(parser_problems(free.keypoints).empty()) << free.keypoints.raw_text;
}

TEST(Session, KeypointPromptSelectsTheJoints) {
  Request r = small_request();
  r.instruction = "Can you provide the 2D and 3D coordinates of the following keypoints of the person: right_wrist, neck?";
  Result res = taihri_vocab_session().run(r);
  expect_complete(res, {"right_wrist", "neck"});
}

TEST(Session, JumpForwardChangesOnlyTheForwardPasses) {
  for (Session* s : {&stock_session(), &taihri_vocab_session()}) {
    Request r = small_request();
    r.joints = {"right_shoulder", "right_elbow", "right_wrist", "left_hip", "left_knee", "neck"};
    r.options.repetition_penalty = 1.05;
    r.options.max_new_tokens = 400;
    Result fast = s->run(r);
    r.options.jump_forward = false;
    Result slow = s->run(r);
    EXPECT_EQ(fast.keypoints.raw_text, slow.keypoints.raw_text);
    EXPECT_EQ(fast.timings.generated_tokens, slow.timings.generated_tokens);
    EXPECT_LT(fast.timings.forward_passes, slow.timings.forward_passes);
  }
}

TEST(Session, SparseLogitsChangeOnlyTheWork) {
  for (Session* s : {&stock_session(), &taihri_vocab_session()}) {
    Request r = small_request();
    r.joints = {"right_shoulder", "right_elbow", "right_wrist"};
    Result sparse = s->run(r);
    r.options.sparse_logits = false;
    Result dense = s->run(r);
    EXPECT_EQ(sparse.keypoints.raw_text, dense.keypoints.raw_text);
    EXPECT_EQ(sparse.timings.forward_passes, dense.timings.forward_passes);
    EXPECT_GT(sparse.timings.sparse_heads, 0);
    EXPECT_EQ(dense.timings.sparse_heads, 0);
  }
}

// The tiny model is f32, so its default cache is f32; an f16 one answers in the same format
// and says so at open.
TEST(Session, KvCacheTypeIsChosenAtOpen) {
  EXPECT_NE(stock_session().describe().find("kv cache: f32\n"), std::string::npos);
  SessionOptions options;
  options.kv_cache = KvCache::kF16;
  const std::unique_ptr<Session> f16 = Session::open(TAIHRI_TINY_MODEL, options);
  EXPECT_NE(f16->describe().find("kv cache: f16\n"), std::string::npos);
  Request r = small_request();
  r.joints = {"right_shoulder", "right_elbow", "right_wrist"};
  expect_complete(f16->run(r), {"right_shoulder", "right_elbow", "right_wrist"});
}

// Median bin decoding changes bin choices only, and only where bins are whole tokens: the stock
// vocabulary spells them with digits (argmax, the same text), the TAIHRI one has <0>..<999>.
// A random model's bin distributions are nearly flat, so their medians sit near the middle of
// the allowed range (for the box's far corner, which the grammar keeps at or beyond the near
// one, the middle of [near, 999]) while their argmaxes are scattered over it.
TEST(Session, MedianBinDecodingChoosesWholeBinTokensOnly) {
  Request r = small_request();
  r.joints = {"right_shoulder", "right_elbow", "right_wrist", "left_hip"};
  r.options.box = BoxMode::kOn;
  const Result stock_argmax = stock_session().run(r);
  r.options.bin_decoding = BinDecoding::kMedian;
  EXPECT_EQ(stock_session().run(r).keypoints.raw_text, stock_argmax.keypoints.raw_text);

  const Result median = taihri_vocab_session().run(r);
  r.options.bin_decoding = BinDecoding::kArgmax;
  const Result argmax = taihri_vocab_session().run(r);
  r.options.bin_decoding = BinDecoding::kModelDefault;  // the tiny model's task.bin_decoding: argmax
  EXPECT_EQ(taihri_vocab_session().run(r).keypoints.raw_text, argmax.keypoints.raw_text);
  expect_complete(median, r.joints);
  ASSERT_TRUE(median.keypoints.box.has_value()) << median.keypoints.raw_text;
  EXPECT_NE(median.keypoints.raw_text, argmax.keypoints.raw_text);
  auto bins = [](const std::string& text) {
    std::vector<int> out;
    for (size_t at = text.find('<'); at != std::string::npos; at = text.find('<', at + 1)) {
      if (at + 1 < text.size() && std::isdigit(static_cast<unsigned char>(text[at + 1]))) {
        out.push_back(std::stoi(text.substr(at + 1)));
      }
    }
    return out;
  };
  const std::vector<int> median_bins = bins(median.keypoints.raw_text);
  ASSERT_EQ(median_bins.size(), 4u + 4 * 5);
  for (size_t i = 0; i < median_bins.size(); ++i) {
    const int middle = i == 2 || i == 3 ? (median_bins[i - 2] + 999) / 2 : 500;
    EXPECT_NEAR(median_bins[i], middle, 150) << i << ": " << median.keypoints.raw_text;
  }
  std::vector<int> argmax_bins = bins(argmax.keypoints.raw_text);
  EXPECT_GT(*std::max_element(argmax_bins.begin(), argmax_bins.end()) -
                *std::min_element(argmax_bins.begin(), argmax_bins.end()),
            400)
      << argmax.keypoints.raw_text;
}

TEST(Session, FreeInstructionAndBoxModes) {
  Request r = small_request();
  r.instruction = "Shake my right hand.";
  r.options.box = BoxMode::kOn;
  Result res = taihri_vocab_session().run(r);
  ASSERT_TRUE(res.keypoints.box.has_value()) << res.keypoints.raw_text;
  EXPECT_LE(res.keypoints.box->x0, res.keypoints.box->x1);
  EXPECT_LE(res.keypoints.box->y0, res.keypoints.box->y1);
  EXPECT_GE(res.keypoints.keypoints_2d.size(), 1u);
  EXPECT_LE(res.keypoints.keypoints_2d.size(), 22u);
  EXPECT_TRUE(parser_problems(res.keypoints).empty()) << res.keypoints.raw_text;
  r.options.box = BoxMode::kOff;
  res = taihri_vocab_session().run(r);
  EXPECT_FALSE(res.keypoints.box.has_value());
  EXPECT_EQ(res.keypoints.raw_text.find("<|box_start|>"), std::string::npos);
}

TEST(Session, TheBudgetAlwaysClosesTheAnswer) {
  Request r = small_request();
  r.instruction = "Give the person a big hug.";
  r.options.max_new_tokens = 40;
  Result res = taihri_vocab_session().run(r);
  EXPECT_LE(res.timings.generated_tokens, 40);
  EXPECT_NE(res.keypoints.raw_text.find("<|kpt3d_end|><|im_end|>"), std::string::npos) << res.keypoints.raw_text;
}

TEST(Session, UnconstrainedDecodingRunsAndReportsWhatDoesNotParse) {
  Request r = small_request();
  r.joints = {"head"};
  r.options.constrained = false;
  r.options.max_new_tokens = 8;
  Result res = stock_session().run(r);
  EXPECT_LE(res.timings.generated_tokens, 8);
  ASSERT_EQ(res.keypoints.keypoints_2d.size(), 1u);
  EXPECT_FALSE(res.keypoints.problems.empty());
}

template <class Fn>
std::string error_of(Fn&& fn) {
  try {
    fn();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Session, BadRequestsAreClearErrors) {
  Session& s = stock_session();
  auto with = [&](auto edit) {
    Request r = small_request();
    r.joints = {"head"};
    edit(r);
    return error_of([&] { s.run(r); });
  };
  EXPECT_NE(with([](Request& r) { r.image.data = nullptr; }), "");
  EXPECT_NE(with([](Request& r) { r.image.width = 0; }), "");
  EXPECT_NE(with([](Request& r) { r.image.stride = 3; }), "");
  EXPECT_NE(with([](Request& r) { r.intrinsics.fx = 0; }), "");
  EXPECT_NE(with([](Request& r) { r.intrinsics.fy = -1; }), "");
  EXPECT_NE(with([](Request& r) { r.intrinsics.cx = NAN; }), "");
  EXPECT_NE(with([](Request& r) { r.joints = {"left_tail"}; }).find("left_tail"), std::string::npos);
  EXPECT_NE(with([](Request& r) { r.joints = {"head", "head"}; }), "");
  EXPECT_NE(with([](Request& r) {
              r.joints.clear();
              r.instruction = "   ";
            }),
            "");
  EXPECT_NE(with([](Request& r) { r.instruction = "both"; }), "");
  EXPECT_NE(with([](Request& r) { r.options.max_new_tokens = 1 << 20; }).find("context"), std::string::npos);
  EXPECT_NE(with([](Request& r) { r.options.max_new_tokens = 3; }), "");
  EXPECT_NE(with([](Request& r) { r.options.repetition_penalty = 0; }), "");
  EXPECT_NE(with([](Request& r) { r.options.crop = -5; }), "");
  EXPECT_NE(error_of([] { Session::open(kImage); }).find("not a .taihri"), std::string::npos);
  EXPECT_NE(error_of([] { Session::open("/nonexistent.taihri"); }), "");
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

int cli(const std::string& args, const std::filesystem::path& out) {
  std::string cmd = std::string(TAIHRI_CLI) + " run --model " + TAIHRI_TINY_TAIHRI_MODEL + " " + args + " > " +
                    out.string() + " 2>&1";
  return std::system(cmd.c_str());
}

TEST(TaihriRun, WritesWellFormedJsonAndOverlay) {
  auto dir = std::filesystem::temp_directory_path() / "taihri_run_test";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::string common = "--image " + kImage + " --fx 500 --cx 160 --cy 112 --max-pixels 100000 --max-tokens 200 ";
  ASSERT_EQ(cli(common + "--keypoints left_wrist,right_wrist --json " + (dir / "r.json").string() + " --overlay " +
                    (dir / "o.png").string(),
                dir / "log.txt"),
            0)
      << slurp(dir / "log.txt");
  nlohmann::json j = nlohmann::json::parse(slurp(dir / "r.json"));
  for (const char* key : {"raw_text", "bbox", "keypoints_2d", "keypoints_3d", "input", "timings_ms"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["keypoints_2d"].size(), 2u);
  EXPECT_EQ(j["keypoints_3d"]["left_wrist"].size(), 3u);
  EXPECT_EQ(j["input"]["width"], 320);
  cv::Mat overlay = cv::imread((dir / "o.png").string());
  EXPECT_EQ(overlay.cols, 320);

  std::ofstream(dir / "ext.json") << R"({"camera_to_base": [[1,0,0,0.1],[0,1,0,0],[0,0,1,0.5],[0,0,0,1]]})";
  ASSERT_EQ(cli(common + "--task hand_shake --extrinsics " + (dir / "ext.json").string(), dir / "task.json"), 0)
      << slurp(dir / "task.json");
  nlohmann::json t = nlohmann::json::parse(slurp(dir / "task.json"));
  ASSERT_TRUE(t.contains("keypoints_robot"));
  double z_cam = t["keypoints_3d"]["right_wrist"][2].get<double>();
  EXPECT_NEAR(t["keypoints_robot"]["right_wrist"][2].get<double>(), z_cam + 0.5, 1e-9);

  std::filesystem::create_directories(dir / "batch");
  std::filesystem::copy_file(kImage, dir / "batch" / "a.png");
  std::filesystem::copy_file(kImage, dir / "batch" / "b.png");
  std::ofstream(dir / "batch" / "broken.png") << "not a png";
  EXPECT_NE(cli("--image-dir " + (dir / "batch").string() +
                    " --fx 500 --cx 160 --cy 112 --max-pixels 100000 --keypoints head --json " +
                    (dir / "batch.jsonl").string(),
                dir / "batch.log"),
            0);
  std::ifstream lines(dir / "batch.jsonl");
  int ok = 0, failed = 0;
  for (std::string line; std::getline(lines, line);) {
    nlohmann::json l = nlohmann::json::parse(line);
    (l.contains("error") ? failed : ok)++;
  }
  EXPECT_EQ(ok, 2);
  EXPECT_EQ(failed, 1);
  std::filesystem::remove_all(dir);
}

TEST(TaihriRun, BadInputsExitNonZeroWithOneLine) {
  auto dir = std::filesystem::temp_directory_path() / "taihri_run_errors";
  std::filesystem::create_directories(dir);
  std::string img = "--image " + kImage + " ";
  const std::vector<std::string> bad = {
      "--image /nonexistent.png --fx 500 --cx 1 --cy 1 --keypoints head",
      img + "--fx 0 --cx 1 --cy 1 --keypoints head",
      img + "--fx nan --cx 1 --cy 1 --keypoints head",
      img + "--fx 500 --cx 1 --cy 1 --keypoints head,tail",
      img + "--fx 500 --cx 1 --cy 1 --prompt ''",
      img + "--fx 500 --cx 1 --cy 1",
      img + "--fx 500 --cx 1 --cy 1 --keypoints head --threads -1",
      img + "--fx 500 --cx 1 --cy 1 --keypoints head --bogus",
      img + "--fx 500 --cx 1 --cy 1 --keypoints head --max-tokens 1000000",
      img + "--fx 500 --cx 1 --cy 1 --keypoints head --task dance",
      img + "--fx 500 --cx 1 --cy 1 --keypoints head --bin-decoding mean",
      img + "--fx 500 --cx 1 --cy 1 --keypoints head --kv-cache int8",
  };
  for (const auto& args : bad) {
    EXPECT_NE(cli(args, dir / "err.txt"), 0) << args;
    std::string err = slurp(dir / "err.txt");
    EXPECT_NE(err.find("error"), std::string::npos) << args << ": " << err;
    EXPECT_EQ(err.find("internal error"), std::string::npos) << args << ": " << err;
  }
  std::string cmd = std::string(TAIHRI_CLI) + " run --model " + kImage + " " + img +
                    "--fx 500 --cx 1 --cy 1 --keypoints head > /dev/null 2>&1";
  EXPECT_NE(std::system(cmd.c_str()), 0);
  std::filesystem::remove_all(dir);
}

int bench(const std::string& args, const std::filesystem::path& out) {
  const std::string cmd = std::string(TAIHRI_CLI) + " bench " + args + " > " + out.string() + " 2>&1";
  return std::system(cmd.c_str());
}

// `taihri bench` on the tiny model: every figure the issue asks for, and the decode share from
// the run that alternates decode steps with reads.
TEST(TaihriBench, ReportsEveryFigureAndRefusesBadFlags) {
  auto dir = std::filesystem::temp_directory_path() / "taihri_bench_test";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string model = std::string("--model ") + TAIHRI_TINY_MODEL + " ";
  const std::string json = (dir / "b.json").string();
  ASSERT_EQ(bench(model + "--image-size 64x64 --prompt-tokens 8 --gen-tokens 3 --threads 2 --json " + json,
                  dir / "log.txt"),
            0)
      << slurp(dir / "log.txt");
  const nlohmann::json j = nlohmann::json::parse(slurp(json));
  for (const char* key : {"load_ms", "vision_ms", "prefill_tok_s", "decode_tok_s", "ttft_ms", "total_ms",
                          "peak_rss_mb", "read_bw_gbs", "read_bw_best_gbs", "decode_roofline_tok_s",
                          "decode_alternated_tok_s", "decode_roofline_share"}) {
    ASSERT_TRUE(j.contains(key)) << key;
    EXPECT_GT(j[key].get<double>(), 0) << key;
  }
  EXPECT_EQ(j["gen_tokens"], 3);
  EXPECT_NEAR(j["decode_roofline_tok_s"].get<double>(),
              j["read_bw_gbs"].get<double>() * 1e3 / j["decode_weight_mb"].get<double>(), 1e-6 * j["decode_roofline_tok_s"].get<double>());
  EXPECT_NEAR(j["decode_roofline_share"].get<double>(),
              j["decode_alternated_tok_s"].get<double>() / j["decode_roofline_tok_s"].get<double>(), 1e-9);
  // The work timed and its share of the peak of the same run (no peak loop on a path without one).
  EXPECT_GT(j["vision_gop"].get<double>(), 0);
  EXPECT_GT(j["prefill_gop"].get<double>(), 0);
  const double peak = j["peak_gops"].get<double>();
  EXPECT_GE(peak, 0);
  if (peak > 0) {
    EXPECT_NEAR(j["vision_peak_share"].get<double>(),
                j["vision_gop"].get<double>() / (j["vision_ms"].get<double>() / 1e3) / peak, 1e-9);
    EXPECT_NEAR(j["prefill_peak_share"].get<double>(),
                j["prefill_gop"].get<double>() * j["prefill_tok_s"].get<double>() / j["prompt_tokens"].get<double>() / peak,
                1e-6);
  }
  // --profile: each stage table adds up to the counted work.
  const std::string profiled_json = (dir / "profiled.json").string();
  ASSERT_EQ(bench(model + "--image-size 64x64 --prompt-tokens 8 --gen-tokens 1 --threads 2 --profile --json " +
                      profiled_json,
                  dir / "log.txt"),
            0)
      << slurp(dir / "log.txt");
  const nlohmann::json p = nlohmann::json::parse(slurp(profiled_json));
  for (const char* part : {"vision", "prefill"}) {
    const nlohmann::json& stages = p["profile"][part]["stages"];
    ASSERT_FALSE(stages.empty()) << part;
    double gop = 0;
    for (const auto& stage : stages) gop += stage["gop"].get<double>();
    EXPECT_NEAR(gop, p[std::string(part) + "_gop"].get<double>(), 1e-9 * gop) << part;
  }

  // A calibration file stands for --camera WxH --fx F: the same frame, so the same image tokens.
  const std::string camera_json = (dir / "camera.json").string();
  std::ofstream(camera_json) << R"({"fx": 300, "cx": 80, "cy": 60, "width": 160, "height": 120})";
  const std::string frame_json = (dir / "frame.json").string(), file_json = (dir / "file.json").string();
  const std::string short_run = "--prompt-tokens 2 --gen-tokens 1 --threads 2 --json ";
  ASSERT_EQ(bench(model + "--camera 160x120 --fx 300 " + short_run + frame_json, dir / "log.txt"), 0)
      << slurp(dir / "log.txt");
  ASSERT_EQ(bench(model + "--camera-info " + camera_json + " " + short_run + file_json, dir / "log.txt"), 0)
      << slurp(dir / "log.txt");
  EXPECT_EQ(nlohmann::json::parse(slurp(frame_json))["image_tokens"],
            nlohmann::json::parse(slurp(file_json))["image_tokens"]);
  // Questions on one frame: the next ones skip the frame, so they reach their first token sooner.
  const std::string questions_json = (dir / "questions.json").string();
  ASSERT_EQ(bench(std::string("--model ") + TAIHRI_TINY_TAIHRI_MODEL + " --image-size 64x64 --questions 3 " +
                      short_run + questions_json,
                  dir / "log.txt"),
            0)
      << slurp(dir / "log.txt");
  const nlohmann::json q = nlohmann::json::parse(slurp(questions_json))["questions"];
  for (const char* key : {"first_question_ttft_ms", "next_question_ttft_ms", "first_question_ms", "next_question_ms"}) {
    EXPECT_GT(q[key].get<double>(), 0) << key;
  }
  EXPECT_LT(q["next_question_ttft_ms"].get<double>(), q["first_question_ttft_ms"].get<double>());
  const std::string sizeless = (dir / "sizeless.json").string();
  std::ofstream(sizeless) << R"({"fx": 300, "cx": 80, "cy": 60})";

  for (const std::string& args : {model + "--gen-tokens 0", model + "--prompt-tokens -1", model + "--threads 999",
                                  model + "--image-size 64x", model + "--camera 640x480",
                                  model + "--camera-info " + sizeless, model + "--camera-info /nonexistent.yaml",
                                  model + "--camera-info " + camera_json + " --image-size 64x64",
                                  model + "--questions 1", model + "--questions 65",
                                  std::string("--model /nonexistent.taihri"), model + "--kv-cache int4"}) {
    EXPECT_NE(bench(args, dir / "err.txt"), 0) << args;
    const std::string err = slurp(dir / "err.txt");
    EXPECT_NE(err.find("error"), std::string::npos) << args << ": " << err;
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace taihri
