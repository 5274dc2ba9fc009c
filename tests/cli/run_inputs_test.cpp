// `taihri run` on the demo model with frames as a robot gets them: calibration files in every
// format, image lists and folders whose frames carry their own cameras, several questions on one
// frame, video files (built here with cv::VideoWriter) with smoothing and a clean stop on SIGINT.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

const std::string kModel = std::string(TAIHRI_DEMO_DIR) + "/taihri-demo-q8.taihri";
const std::string kImages = std::string(TAIHRI_DEMO_DIR) + "/images";

struct Frame {
  std::string path;
  double fx, fy, cx, cy;
};

Frame demo_frame(int i) {
  std::ifstream in(kImages + "/frame" + std::to_string(i) + ".json");
  const Json j = Json::parse(in);
  return {kImages + "/" + j["image"].get<std::string>(), j["fx"], j["fy"], j["cx"], j["cy"]};
}

std::string camera_flags(const Frame& f) {
  std::ostringstream s;
  s.precision(17);
  s << " --fx " << f.fx << " --fy " << f.fy << " --cx " << f.cx << " --cy " << f.cy;
  return s.str();
}

struct CliRun {
  int code;
  std::string out, err;
};

std::string slurp(const fs::path& path) {
  std::ifstream in(path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::path(testing::TempDir()) / ("run_inputs_" + std::to_string(getpid()));
  fs::create_directories(dir);
  return dir / name;
}

CliRun run(const std::string& args) {
  const fs::path out = scratch("out.txt"), err = scratch("err.txt");
  const std::string cmd = std::string(TAIHRI_CLI) + " run --model " + kModel + " --threads 1 " + args + " > " +
                          out.string() + " 2> " + err.string();
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
}

std::vector<Json> json_lines(const std::string& text) {
  std::vector<Json> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (!line.empty()) out.push_back(Json::parse(line));
  }
  return out;
}

// The answer without what differs between runs of the same request.
Json answer(Json j) {
  for (const char* key : {"timings_ms", "image", "question", "frame_reused", "frame", "timestamp_ms", "id"}) j.erase(key);
  return j;
}

TEST(RunInputs, CalibrationFilesGiveTheAnswerOfTheFlags) {
  const Frame f = demo_frame(0);
  const CliRun flags = run("--image " + f.path + camera_flags(f) + " --keypoints right_wrist,right_elbow");
  ASSERT_EQ(flags.code, 0) << flags.err;
  const Json expected = answer(Json::parse(flags.out));
  const cv::Mat k = (cv::Mat_<double>(3, 3) << f.fx, 0, f.cx, 0, f.fy, f.cy, 0, 0, 1);
  for (const std::string ext : {".yml", ".xml"}) {
    cv::FileStorage fs(scratch("opencv" + ext).string(), cv::FileStorage::WRITE);
    fs << "image_width" << 924 << "image_height" << 693 << "camera_matrix" << k
       << "distortion_coefficients" << cv::Mat::zeros(1, 5, CV_64F);
  }
  std::ostringstream ros;
  ros.precision(17);
  ros << "height: 693\nwidth: 924\ndistortion_model: plumb_bob\nD: [0, 0, 0, 0, 0]\nK: [" << f.fx << ", 0, " << f.cx
      << ", 0, " << f.fy << ", " << f.cy << ", 0, 0, 1]\n---\n";
  std::ofstream(scratch("ros.yaml")) << ros.str();
  std::ofstream(scratch("camera.json")) << Json{{"fx", f.fx}, {"fy", f.fy}, {"cx", f.cx}, {"cy", f.cy}}.dump(-1);
  for (const std::string file : {"opencv.yml", "opencv.xml", "ros.yaml", "camera.json"}) {
    const CliRun r = run("--image " + f.path + " --camera-info " + scratch(file).string() +
                         " --keypoints right_wrist,right_elbow");
    ASSERT_EQ(r.code, 0) << file << ": " << r.err;
    EXPECT_EQ(answer(Json::parse(r.out)), expected) << file;
  }
}

TEST(RunInputs, ListsAndFoldersGiveEachFrameItsOwnCamera) {
  std::vector<Json> separate;
  for (int i = 0; i < 2; ++i) {
    const Frame f = demo_frame(i);
    const CliRun r = run("--image " + f.path + camera_flags(f) + " --keypoints left_wrist");
    ASSERT_EQ(r.code, 0) << r.err;
    separate.push_back(answer(Json::parse(r.out)));
  }
  // A JSON-lines list beside copies of the frames, with paths relative to the list.
  const fs::path dir = scratch("list");
  fs::create_directories(dir);
  std::ofstream list(dir / "frames.jsonl");
  for (int i = 0; i < 2; ++i) {
    const Frame f = demo_frame(i);
    fs::copy_file(f.path, dir / fs::path(f.path).filename(), fs::copy_options::overwrite_existing);
    list << Json{{"image", fs::path(f.path).filename().string()}, {"fx", f.fx}, {"fy", f.fy}, {"cx", f.cx},
                 {"cy", f.cy}, {"id", "frame-" + std::to_string(i)}}
                .dump(-1)
         << "\n";
  }
  list.close();
  const CliRun listed = run("--image-list " + (dir / "frames.jsonl").string() + " --keypoints left_wrist");
  ASSERT_EQ(listed.code, 0) << listed.err;
  const std::vector<Json> lines = json_lines(listed.out);
  ASSERT_EQ(lines.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(lines[size_t(i)]["id"], "frame-" + std::to_string(i));
    EXPECT_EQ(answer(lines[size_t(i)]), separate[size_t(i)]) << i;
  }
  // The demo folder: each NAME.json gives its frame's camera.
  const CliRun folder = run("--image-dir " + kImages + " --keypoints left_wrist");
  ASSERT_EQ(folder.code, 0) << folder.err;
  const std::vector<Json> folder_lines = json_lines(folder.out);
  ASSERT_EQ(folder_lines.size(), 4u);
  for (int i = 0; i < 2; ++i) EXPECT_EQ(answer(folder_lines[size_t(i)]), separate[size_t(i)]) << i;
  // Plain path lines keep working with the command line's camera; without one it is an error
  // before the model loads, never a silent reuse.
  std::ofstream(dir / "plain.txt") << demo_frame(0).path << "\n";
  const CliRun plain = run("--image-list " + (dir / "plain.txt").string() + camera_flags(demo_frame(0)) +
                           " --keypoints left_wrist");
  ASSERT_EQ(plain.code, 0) << plain.err;
  EXPECT_EQ(answer(Json::parse(plain.out)), separate[0]);
  const CliRun no_camera = run("--image-list " + (dir / "plain.txt").string() + " --keypoints left_wrist");
  EXPECT_EQ(no_camera.code, 1);
  EXPECT_NE(no_camera.err.find("no camera for image"), std::string::npos) << no_camera.err;
  std::ofstream(dir / "bad.jsonl") << R"({"image": "frame0.png", "fx": 900, "cx": 400})" << "\n";
  const CliRun bad = run("--image-list " + (dir / "bad.jsonl").string() + " --keypoints left_wrist");
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.err.find("bad.jsonl:1"), std::string::npos) << bad.err;
}

// --min-confidence reports joints below it as missing with a low_confidence problem.
TEST(RunInputs, MinConfidenceReportsUnsureJointsMissing) {
  const Frame f = demo_frame(0);
  const std::string base = "--image " + f.path + camera_flags(f) + " --keypoints right_wrist,left_ankle";
  const Json plain = Json::parse(run(base).out), none = Json::parse(run(base + " --min-confidence 0").out);
  EXPECT_EQ(answer(none), answer(plain));
  const Json all = Json::parse(run(base + " --min-confidence 1").out);
  for (const char* joint : {"right_wrist", "left_ankle"}) {
    EXPECT_TRUE(all["keypoints_2d"][joint].is_null()) << all;
    EXPECT_TRUE(all["keypoints_3d"][joint].is_null()) << all;
  }
  EXPECT_NE(all["problems"].dump().find("low_confidence"), std::string::npos) << all["problems"];
  EXPECT_NE(run(base + " --min-confidence 1.5").code, 0);
}

// Overlays keep the source's extension in their names, never replace an input, and a path that
// cannot be written is refused before the model runs (no JSON is printed).
TEST(RunInputs, OverlaysNeverReplaceInputsAndAreCheckedFirst) {
  const Frame f = demo_frame(0);
  const fs::path frames = scratch("overlay_frames");
  fs::remove_all(frames);
  fs::create_directories(frames);
  fs::copy_file(f.path, frames / "a.png");
  ASSERT_TRUE(cv::imwrite((frames / "a.jpg").string(), cv::imread(f.path)));
  const std::string png = slurp(frames / "a.png"), jpg = slurp(frames / "a.jpg");
  const std::string ask = camera_flags(f) + " --keypoints right_wrist,left_wrist";

  const CliRun same = run("--image " + (frames / "a.png").string() + ask + " --overlay " + (frames / "a.png").string());
  EXPECT_EQ(same.code, 1);
  EXPECT_NE(same.err.find("would replace the input image"), std::string::npos) << same.err;
  EXPECT_TRUE(same.out.empty()) << same.out;
  const CliRun into_inputs = run("--image-dir " + frames.string() + ask + " --overlay-dir " + frames.string());
  EXPECT_EQ(into_inputs.code, 1);
  EXPECT_NE(into_inputs.err.find("is the --image-dir folder"), std::string::npos) << into_inputs.err;
  EXPECT_TRUE(into_inputs.out.empty()) << into_inputs.out;
  EXPECT_EQ(slurp(frames / "a.png"), png);
  EXPECT_EQ(slurp(frames / "a.jpg"), jpg);
  EXPECT_EQ(std::distance(fs::directory_iterator(frames), fs::directory_iterator()), 2);

  const fs::path out = scratch("overlay_out");
  fs::remove_all(out);
  const CliRun batch = run("--image-dir " + frames.string() + ask + " --overlay-dir " + out.string());
  ASSERT_EQ(batch.code, 0) << batch.err;
  EXPECT_EQ(json_lines(batch.out).size(), 2u);
  for (const char* name : {"a.png.overlay.png", "a.jpg.overlay.png"}) {
    const cv::Mat overlay = cv::imread((out / name).string());
    ASSERT_FALSE(overlay.empty()) << name;
    EXPECT_EQ(overlay.size(), cv::imread(f.path).size()) << name;
  }
  // A single image honours --overlay-dir.
  const fs::path single = scratch("overlay_single");
  fs::remove_all(single);
  const CliRun one = run("--image " + (frames / "a.png").string() + ask + " --overlay-dir " + single.string());
  ASSERT_EQ(one.code, 0) << one.err;
  EXPECT_TRUE(fs::exists(single / "a.png.overlay.png"));

  for (const std::string& bad : {scratch("missing/overlay.png").string(), scratch("overlay.txt").string()}) {
    const CliRun r = run("--image " + f.path + ask + " --overlay " + bad);
    EXPECT_EQ(r.code, 1) << bad;
    EXPECT_TRUE(r.out.empty()) << bad << ": " << r.out;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  }
  const CliRun video = run("--video " + scratch("none.avi").string() + ask + " --overlay-dir " + out.string());
  EXPECT_EQ(video.code, 1);
  EXPECT_NE(video.err.find("--overlay-video"), std::string::npos) << video.err;
}

// The demo's ground truth names its frames from the repository's root; evaluated from another
// folder, a batch run on them pairs by file name, and a frame that failed counts as failed, not
// as missing.
TEST(RunInputs, EvalPairsABatchRunFromAnotherFolder) {
  const Frame f = demo_frame(0);
  std::ofstream(scratch("eval_list.txt")) << f.path << "\n" << scratch("missing").string() << "/frame1.png\n";
  const std::string pred = scratch("eval_pred.jsonl").string();
  const CliRun batch = run("--image-list " + scratch("eval_list.txt").string() + camera_flags(f) +
                           " --keypoints right_wrist,left_wrist --json " + pred);
  EXPECT_EQ(batch.code, 1);  // the missing frame
  const fs::path out = scratch("eval_out.txt"), err = scratch("eval_err.txt");
  const std::string cmd = "cd " + scratch("").string() + " && " + TAIHRI_CLI + " eval --pred " + pred + " --gt " + kImages +
                          "/ground_truth.jsonl > " + out.string() + " 2> " + err.string();
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << slurp(err);
  const Json report = Json::parse(slurp(out));
  EXPECT_EQ(report["samples"], 1);
  EXPECT_EQ(report["failed_images"], 1);
  EXPECT_EQ(report["matched_by_file_name"], 2);
  EXPECT_EQ(report["images_without_prediction"], 2);
  EXPECT_EQ(report["overall"]["evaluated"], 2);
  EXPECT_NE(slurp(err).find("2 image(s) paired by file name alone"), std::string::npos) << slurp(err);
}

TEST(RunInputs, SeveralQuestionsAnswerAsSeparateRuns) {
  const Frame f = demo_frame(2);
  const std::vector<std::string> questions = {"--keypoints left_shoulder,left_elbow", "--task hug",
                                              "--prompt 'Shake my right hand.'"};
  std::string all;
  std::vector<Json> separate;
  for (const std::string& q : questions) {
    const CliRun r = run("--image " + f.path + camera_flags(f) + " " + q);
    ASSERT_EQ(r.code, 0) << r.err;
    separate.push_back(answer(Json::parse(r.out)));
    all += " " + q;
  }
  const CliRun together = run("--image " + f.path + camera_flags(f) + all);
  ASSERT_EQ(together.code, 0) << together.err;
  const std::vector<Json> lines = json_lines(together.out);
  ASSERT_EQ(lines.size(), questions.size());
  for (size_t i = 0; i < lines.size(); ++i) {
    EXPECT_EQ(lines[i]["question"], int(i));
    EXPECT_EQ(lines[i]["frame_reused"], i > 0);
    EXPECT_EQ(answer(lines[i]), separate[i]) << questions[i];
    if (i > 0) {
      EXPECT_EQ(lines[i]["timings_ms"]["vision"], 0);
    }
  }
}

// Eight 640x480 frames (the demo frames resized, twice over) at 10 fps, lossless.
std::string demo_video() {
  const fs::path path = scratch("demo.avi");
  cv::VideoWriter writer(path.string(), cv::VideoWriter::fourcc('F', 'F', 'V', '1'), 10, cv::Size(640, 480));
  EXPECT_TRUE(writer.isOpened());
  for (int i = 0; i < 8; ++i) {
    cv::Mat frame = cv::imread(demo_frame(i % 4).path), resized;
    cv::resize(frame, resized, cv::Size(640, 480));
    writer.write(resized);
  }
  return path.string();
}

TEST(RunInputs, VideoFramesAnswerAsTheirDecodedImages) {
  const std::string video = demo_video();
  const std::string camera = " --fx 600 --cx 320 --cy 240 --keypoints right_wrist";
  const CliRun r = run("--video " + video + camera + " --every 3 --overlay-video " + scratch("overlay.avi").string());
  ASSERT_EQ(r.code, 0) << r.err;
  const std::vector<Json> lines = json_lines(r.out);
  ASSERT_EQ(lines.size(), 3u);
  cv::VideoCapture capture(video);
  cv::Mat decoded;
  for (int index = 0, line = 0; capture.read(decoded); ++index) {
    if (index % 3) continue;
    const Json& l = lines[size_t(line++)];
    EXPECT_EQ(l["frame"], index);
    EXPECT_DOUBLE_EQ(l["timestamp_ms"].get<double>(), 100.0 * index);
    cv::imwrite(scratch("decoded.png").string(), decoded);
    const CliRun image = run("--image " + scratch("decoded.png").string() + camera);
    ASSERT_EQ(image.code, 0) << image.err;
    EXPECT_EQ(answer(l), answer(Json::parse(image.out))) << "frame " << index;
  }
  cv::VideoCapture overlay(scratch("overlay.avi").string());
  EXPECT_EQ(overlay.get(cv::CAP_PROP_FRAME_COUNT), 3);
  const CliRun limited = run("--video " + video + camera + " --max-frames 2");
  EXPECT_EQ(json_lines(limited.out).size(), 2u);
  EXPECT_NE(run("--video " + scratch("missing.avi").string() + camera).code, 0);
  EXPECT_NE(run("--video " + video + " --keypoints right_wrist").code, 0);  // no camera
  EXPECT_NE(run("--image " + demo_frame(0).path + camera + " --every 2").code, 0);
}

TEST(RunInputs, SmoothingKeepsTheRawValues) {
  const CliRun r = run("--video " + demo_video() + " --fx 600 --cx 320 --cy 240 --keypoints right_wrist --smooth one-euro");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::vector<Json> lines = json_lines(r.out);
  ASSERT_EQ(lines.size(), 8u);
  EXPECT_EQ(lines[0]["keypoints_2d"], lines[0]["raw"]["keypoints_2d"]);  // a filter's first sample passes
  int smoothed = 0;
  for (const Json& l : lines) smoothed += l["keypoints_2d"] != l["raw"]["keypoints_2d"];
  EXPECT_GT(smoothed, 0);
  EXPECT_NE(run("--video " + demo_video() + " --fx 600 --cx 320 --cy 240 --keypoints right_wrist --smooth kalman").code, 0);
}

TEST(RunInputs, InterruptStopsAfterACompleteLine) {
  // A long video: the demo frames 60 times over.
  const fs::path path = scratch("long.avi");
  {
    cv::VideoWriter writer(path.string(), cv::VideoWriter::fourcc('F', 'F', 'V', '1'), 10, cv::Size(320, 240));
    cv::Mat frame = cv::imread(demo_frame(0).path), resized;
    cv::resize(frame, resized, cv::Size(320, 240));
    for (int i = 0; i < 240; ++i) writer.write(resized);
  }
  const fs::path out = scratch("interrupted.jsonl");
  const std::string cmd = std::string(TAIHRI_CLI) + " run --model " + kModel + " --threads 1 --video " + path.string() +
                          " --fx 300 --cx 160 --cy 120 --keypoints right_wrist > " + out.string() + " 2>/dev/null";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execl("/bin/sh", "sh", "-c", ("exec " + cmd).c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  for (int i = 0; i < 200 && json_lines(slurp(out)).size() < 2; ++i) usleep(50000);
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  const std::string text = slurp(out);
  ASSERT_FALSE(text.empty());
  EXPECT_EQ(text.back(), '\n');
  const std::vector<Json> lines = json_lines(text);  // every line parses
  EXPECT_GE(lines.size(), 2u);
  EXPECT_LT(lines.size(), 240u);
}

}  // namespace
