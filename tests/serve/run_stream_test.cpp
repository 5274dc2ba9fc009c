// `taihri run --stream`: one answer line per request line, in order, bad lines answered with an
// error line and the rest still served.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "tests/serve/server_process.h"

namespace taihri::serve_test {
namespace {

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

TEST(RunStream, AnswersEveryLineInOrderAndSurvivesBadOnes) {
  const auto dir = std::filesystem::temp_directory_path() / ("run-stream-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  Json by_path = good_request();
  by_path["image"] = demo_frame(0);
  by_path["id"] = "first";
  Json by_bytes = {{"intrinsics", demo_intrinsics()}, {"keypoints", {"left_wrist", "right_wrist"}}, {"id", 2}};
  by_bytes["image_base64"] = base64(read_file(demo_frame(1)));
  Json unknown_joint = by_path;
  unknown_joint.erase("prompt");
  unknown_joint["keypoints"] = {"nose"};
  unknown_joint["id"] = "bad-joint";
  Json missing_file = by_path;
  missing_file["image"] = (dir / "nowhere.png").string();
  missing_file["id"] = "missing";
  Json both_images = by_bytes;
  both_images["image"] = demo_frame(0);
  both_images["id"] = "both";
  const std::vector<std::string> input = {
      by_path.dump(), "{not json", unknown_joint.dump(), "", missing_file.dump(), "[1]", both_images.dump(),
      // A number beyond double's range is nlohmann's out_of_range, which once ended the process
      // (fuzz/corpus/request_json_fuzzer/number-overflow-crash.json).
      R"({"intrinsics": {"fx": 1e999, "cx": 320, "cy": 240}, "prompt": "hi"})", by_bytes.dump()};
  {
    std::ofstream in(dir / "in.jsonl");
    for (const auto& line : input) in << line << "\n";
  }
  const std::string cmd = std::string(TAIHRI_CLI) + " run --stream --threads 1 --model " + kDemoModel + " < " +
                          (dir / "in.jsonl").string() + " > " + (dir / "out.jsonl").string() + " 2> " +
                          (dir / "err.txt").string();
  const int status = std::system(cmd.c_str());
  EXPECT_NE(status, 0);  // some lines failed, as in batch mode
  const auto out = lines_of(read_file((dir / "out.jsonl").string()));
  ASSERT_EQ(out.size(), 8u) << read_file((dir / "err.txt").string());  // the blank line is no request

  Json first = Json::parse(out[0]);
  EXPECT_EQ(first["id"], "first");
  EXPECT_EQ(first["image"], demo_frame(0));
  Json expected_first = comparable(run_cli_json(demo_frame(0), good_request()));
  EXPECT_EQ(comparable(first), expected_first);

  auto expect_error = [&](size_t line, const Json& id, const std::string& code, const std::string& mentions) {
    SCOPED_TRACE(out[line]);
    Json j = Json::parse(out[line]);
    EXPECT_EQ(j.value("id", Json()), id);
    EXPECT_EQ(j["error"]["code"], code);
    EXPECT_NE(j["error"]["message"].get<std::string>().find(mentions), std::string::npos);
  };
  expect_error(1, nullptr, "invalid_json", "not valid JSON");
  expect_error(2, "bad-joint", "invalid_request", "nose");
  expect_error(3, "missing", "invalid_image", "nowhere.png");
  expect_error(4, nullptr, "invalid_request", "object");
  expect_error(5, "both", "invalid_request", "exactly one of image");
  expect_error(6, nullptr, "invalid_json", "number overflow");

  Json last = Json::parse(out[7]);
  EXPECT_EQ(last["id"], 2);
  EXPECT_EQ(comparable(last), comparable(run_cli_json(demo_frame(1), by_bytes)));
  std::filesystem::remove_all(dir);
}

std::vector<Json> stream(const std::vector<Json>& requests, const std::string& flags = "") {
  const auto dir = std::filesystem::temp_directory_path() / ("run-stream-frames-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  {
    std::ofstream in(dir / "in.jsonl");
    for (const auto& r : requests) in << r.dump() << "\n";
  }
  const std::string cmd = std::string(TAIHRI_CLI) + " run --stream --threads 1 --model " + kDemoModel + " " + flags +
                          " < " + (dir / "in.jsonl").string() + " > " + (dir / "out.jsonl").string() + " 2>/dev/null";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
  std::vector<Json> out;
  for (const auto& line : lines_of(read_file((dir / "out.jsonl").string()))) out.push_back(Json::parse(line));
  std::filesystem::remove_all(dir);
  return out;
}

// A request may give its camera as camera_info (a JSON camera or a calibration file's text) and
// ask several questions of one frame: the answers equal separate requests with intrinsics.
TEST(RunStream, CameraInfoAndQuestionsOnOneFrame) {
  Json separate = good_request();
  separate["image"] = demo_frame(0);
  separate["id"] = "a";
  Json hug = separate;
  hug.erase("prompt");
  hug["task"] = "hug";
  Json by_camera = separate;
  by_camera.erase("intrinsics");
  by_camera.erase("prompt");
  const Json k = demo_intrinsics();
  by_camera["camera_info"] = "height: 693\nwidth: 924\nK: [" + k["fx"].dump() + ", 0, " + k["cx"].dump() + ", 0, " +
                             k["fx"].dump() + ", " + k["cy"].dump() + ", 0, 0, 1]\n";
  by_camera["questions"] = {{{"prompt", "Shake my right hand."}}, {{"task", "hug"}}};
  const std::vector<Json> out = stream({separate, hug, by_camera});
  ASSERT_EQ(out.size(), 4u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(out[2 + i]["id"], "a");
    EXPECT_EQ(out[2 + i]["question"], int(i));
    EXPECT_EQ(out[2 + i]["frame_reused"], i > 0);
    Json answer = comparable(out[2 + i]);
    answer.erase("question");
    answer.erase("frame_reused");
    EXPECT_EQ(answer, comparable(out[i])) << i;
  }
  Json both = by_camera;
  both["intrinsics"] = k;
  Json questions_and_prompt = by_camera;
  questions_and_prompt["prompt"] = "hi";
  Json bad_camera = separate;
  bad_camera.erase("intrinsics");
  bad_camera["camera_info"] = "width: 640\nK: [1, 0]\n";
  const auto dir = std::filesystem::temp_directory_path() / ("run-stream-bad-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  {
    std::ofstream in(dir / "in.jsonl");
    for (const Json& r : {both, questions_and_prompt, bad_camera}) in << r.dump() << "\n";
  }
  const std::string cmd = std::string(TAIHRI_CLI) + " run --stream --model " + kDemoModel + " < " +
                          (dir / "in.jsonl").string() + " > " + (dir / "out.jsonl").string() + " 2>/dev/null";
  EXPECT_NE(std::system(cmd.c_str()), 0);
  const auto lines = lines_of(read_file((dir / "out.jsonl").string()));
  ASSERT_EQ(lines.size(), 3u);
  for (const auto& line : lines) EXPECT_TRUE(Json::parse(line).contains("error")) << line;
  EXPECT_NE(lines[2].find("'K' must hold 9 numbers"), std::string::npos) << lines[2];
  std::filesystem::remove_all(dir);
}

// --smooth filters each stream's frames by their timestamps and keeps the raw values.
TEST(RunStream, SmoothsEachStreamByItsTimestamps) {
  std::vector<Json> requests;
  for (int i = 0; i < 6; ++i) {
    Json r = {{"image", demo_frame(i % 2)}, {"intrinsics", demo_intrinsics()}, {"keypoints", {"right_wrist"}},
              {"stream", i < 3 ? "left" : "right"}, {"timestamp_ms", 100.0 * (i % 3)}};
    requests.push_back(r);
  }
  const std::vector<Json> out = stream(requests, "--smooth one-euro");
  ASSERT_EQ(out.size(), 6u);
  // Each stream's first frame passes its filter unchanged; later ones are filtered.
  EXPECT_EQ(out[0]["keypoints_2d"], out[0]["raw"]["keypoints_2d"]);
  EXPECT_EQ(out[3]["keypoints_2d"], out[3]["raw"]["keypoints_2d"]);
  EXPECT_NE(out[1]["keypoints_2d"], out[1]["raw"]["keypoints_2d"]);
  Json untimed = requests[0];
  untimed.erase("timestamp_ms");
  const auto dir = std::filesystem::temp_directory_path() / ("run-stream-untimed-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "in.jsonl") << untimed.dump() << "\n";
  const std::string cmd = std::string(TAIHRI_CLI) + " run --stream --smooth one-euro --model " + kDemoModel + " < " +
                          (dir / "in.jsonl").string() + " 2>/dev/null";
  FILE* pipe = ::popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  ::pclose(pipe);
  EXPECT_NE(output.find("timestamp_ms is missing"), std::string::npos) << output;
  std::filesystem::remove_all(dir);
}

TEST(RunStream, RefusesPerRequestFlags) {
  const std::string cmd = std::string(TAIHRI_CLI) + " run --stream --model " + kDemoModel + " --fx 600 < /dev/null 2>&1";
  FILE* pipe = ::popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  char buffer[256];
  while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  EXPECT_NE(::pclose(pipe), 0);
  EXPECT_NE(output.find("--fx does not apply with --stream"), std::string::npos) << output;
}

}  // namespace
}  // namespace taihri::serve_test
