// `taihri parse`, `taihri eval` and `taihri align` end to end, and their one-line errors with
// exit code 1 on bad input.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>

#include <nlohmann/json.hpp>

#include "taihri/version.h"

namespace {

struct CliRun {
  int code;
  std::string out;
  std::string err;
};

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// ctest runs the tests of this file in parallel processes, so scratch files carry the pid.
std::string scratch(const std::string& name) {
  return ::testing::TempDir() + std::to_string(getpid()) + "_" + name;
}

CliRun run_cli(const std::string& arguments) {
  const std::string out = scratch("taihri_cli_out.txt");
  const std::string err = scratch("taihri_cli_err.txt");
  const std::string command =
      std::string(TAIHRI_CLI) + " " + arguments + " >" + out + " 2>" + err;
  const int status = std::system(command.c_str());
  return CliRun{WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
}

std::string write_file(const std::string& name, const std::string& text) {
  const std::string path = scratch(name);
  std::ofstream(path) << text;
  return path;
}

const std::string kAnswer =
    "'<|box_start|><100><200><800><900><|box_end|> <|kpt2d_start|> <|right_wrist|> <500>, <250> "
    "<|kpt2d_end|> <|kpt3d_start|> <|right_wrist|> <500>, <500>, <500> <|kpt3d_end|><|im_end|>'";

TEST(VersionCli, ReportsTheProjectVersion) {
  const CliRun r = run_cli("--version");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, std::string("taihri ") + TAIHRI_VERSION_STRING + "\n");
}

TEST(ParseCli, WritesTheResultJson) {
  const std::string extrinsics = write_file(
      "cli_cam.json", "{\"camera_to_base\": [[1,0,0,0.5],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}");
  // Every digit, to check the decoding formulas exactly.
  const CliRun r = run_cli("parse --full-precision --text " + kAnswer +
                        " --image-size 1280x720 --fx 600 --cx 640 --cy 360 --crop 1400"
                        " --extrinsics " + extrinsics + " --task hand_shake --image f.png");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["image"], "f.png");
  EXPECT_DOUBLE_EQ(j["keypoints_2d"]["right_wrist"][0].get<double>(),
                   (500.0 / 999 * 1400 + 366) * 0.6);
  EXPECT_DOUBLE_EQ(j["keypoints_3d"]["right_wrist"][2].get<double>(), 500.0 / 999 * 4);
  EXPECT_DOUBLE_EQ(j["keypoints_robot"]["right_wrist"][0].get<double>(),
                   500.0 / 999 * 5 - 2.5 + 0.5);
  EXPECT_EQ(j["task"]["targets"].size(), 1u);
  EXPECT_EQ(j["bbox"].size(), 4u);
  EXPECT_TRUE(j["problems"].empty());
  EXPECT_EQ(j["runtime"], nlohmann::json({{"version", TAIHRI_VERSION_STRING}}));

  // --compact writes one line; --fy differing adds scale_y; --json writes a file.
  const std::string out = ::testing::TempDir() + "cli_result.json";
  const CliRun compact = run_cli("parse --text " + kAnswer +
                              " --image-size 640x480 --fx 500 --fy 1000 --cx 320 --cy 240"
                              " --compact --json " + out);
  ASSERT_EQ(compact.code, 0) << compact.err;
  const std::string written = slurp(out);
  EXPECT_EQ(written.find('\n'), written.size() - 1);
  EXPECT_DOUBLE_EQ(nlohmann::json::parse(written)["input"]["scale_y"].get<double>(), 1.0);
}

// --camera-info with each format gives the JSON the flags give; a calibration of another size is
// scaled to the image (problems say so).
TEST(ParseCli, CameraInfoFilesGiveTheJsonOfTheFlags) {
  const std::string flags = run_cli("parse --text " + kAnswer +
                                    " --image-size 640x480 --fx 600 --fy 602 --cx 320.5 --cy 241 --compact").out;
  ASSERT_FALSE(flags.empty());
  const std::vector<std::pair<std::string, std::string>> files = {
      {"cli_camera.json", R"({"fx": 600, "fy": 602, "cx": 320.5, "cy": 241, "width": 640, "height": 480})"},
      {"cli_camera_opencv.yml",
       "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n   rows: 3\n"
       "   cols: 3\n   dt: d\n   data: [ 600., 0., 320.5, 0., 602., 241., 0., 0., 1. ]\n"},
      {"cli_camera_opencv.xml",
       "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_width>\n<image_height>480</image_height>\n"
       "<camera_matrix type_id=\"opencv-matrix\"><rows>3</rows><cols>3</cols><dt>d</dt>\n"
       "<data>600. 0. 320.5 0. 602. 241. 0. 0. 1.</data></camera_matrix>\n</opencv_storage>\n"},
      {"cli_camera_ros.yaml",
       "height: 480\nwidth: 640\ndistortion_model: plumb_bob\nD: [0, 0, 0, 0, 0]\n"
       "K: [600, 0, 320.5, 0, 602, 241, 0, 0, 1]\n---\n"},
  };
  for (const auto& [name, text] : files) {
    const CliRun r = run_cli("parse --text " + kAnswer + " --image-size 640x480 --compact --camera-info " +
                             write_file(name, text));
    ASSERT_EQ(r.code, 0) << name << ": " << r.err;
    EXPECT_EQ(r.out, flags) << name;
  }
  const std::string big = write_file("cli_camera_big.json", R"({"fx": 1200, "fy": 1204, "cx": 641, "cy": 482, "width": 1280, "height": 960})");
  const CliRun scaled = run_cli("parse --text " + kAnswer + " --image-size 640x480 --compact --camera-info " + big);
  ASSERT_EQ(scaled.code, 0) << scaled.err;
  const nlohmann::json a = nlohmann::json::parse(scaled.out), b = nlohmann::json::parse(flags);
  EXPECT_EQ(a["keypoints_3d"], b["keypoints_3d"]);
  EXPECT_EQ(a["keypoints_2d"], b["keypoints_2d"]);
  ASSERT_EQ(a["problems"].size(), 1u);
  EXPECT_EQ(a["problems"][0]["code"], "intrinsics_scaled");
  EXPECT_NE(a["problems"][0]["message"].get<std::string>().find("scaled by 0.5 x 0.5"), std::string::npos) << scaled.out;
}

TEST(ParseCli, FailsWithOneLineOnBadInput) {
  const std::string base = "parse --text " + kAnswer + " ";
  const std::string good = "--image-size 640x480 --fx 500 --cx 320 --cy 240";
  const std::string malformed = write_file("cli_bad.json", "{\"camera_to_base\": [[1,0,0]");
  const std::string scaled =
      write_file("cli_scaled.json", "[[2,0,0,0],[0,2,0,0],[0,0,2,0],[0,0,0,1]]");
  const std::vector<std::string> bad = {
      base + "--image-size 640x480 --fx 0 --cx 320 --cy 240",
      base + "--image-size 640x480 --fx -5 --cx 320 --cy 240",
      base + "--image-size 640x480 --fx nan --cx 320 --cy 240",
      base + "--image-size 640x480 --fx 500 --fy inf --cx 320 --cy 240",
      base + "--image-size 640x480 --fx 500 --cx nan --cy 240",
      base + "--image-size 640 --fx 500 --cx 320 --cy 240",
      base + "--image-size 0x480 --fx 500 --cx 320 --cy 240",
      base + "--image-size axb --fx 500 --cx 320 --cy 240",
      base + "--image-size 640x480 --cx 320 --cy 240",
      base + good + " --keypoints right_wrist,nose",
      base + good + " --task dance",
      base + good + " --crop 0",
      base + good + " --extrinsics /nonexistent/cam.json",
      base + good + " --extrinsics " + malformed,
      base + good + " --extrinsics " + scaled,
      base + good + " --text-file /nonexistent/answer.txt",
      "parse " + good,
      base + good + " --camera-info " + write_file("cli_camera_ok.json", R"({"fx": 500, "cx": 320, "cy": 240})"),
      base + "--image-size 640x480 --camera-info /nonexistent/camera.yaml",
      base + "--image-size 640x480 --camera-info " + write_file("cli_camera_bad.yaml", "width: 640\nK: [1, 0]\n"),
      base + "--image-size 640x360 --camera-info " +
          write_file("cli_camera_43.json", R"({"fx": 500, "cx": 320, "cy": 240, "width": 640, "height": 480})"),
      base + "--image-size 640x480 --fx 500 --cy 240",
  };
  for (const std::string& args : bad) {
    const CliRun r = run_cli(args);
    EXPECT_EQ(r.code, 1) << args;
    EXPECT_EQ(r.err.find("error:"), r.err.find("taihri parse: ") + 14) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << args << "\n" << r.err;
  }
  // A flag the command does not have is a usage mistake: exit 2, and a pointer to --help.
  const CliRun unknown = run_cli(base + good + " --bogus 1");
  EXPECT_EQ(unknown.code, 2);
  EXPECT_NE(unknown.err.find("unknown flag --bogus (taihri parse --help lists the flags)"), std::string::npos)
      << unknown.err;
}

TEST(EvalCli, ReportsMetricsAndRefusesBadFiles) {
  const std::string gt = write_file(
      "cli_gt.jsonl", "{\"image\": \"f.png\", \"joints_3d\": {\"right_wrist\": [0, 0, 2], "
                      "\"left_wrist\": [0.1, 0, 2]}}\n");
  const std::string pred = write_file(
      "cli_pred.jsonl", "{\"image\": \"f.png\", \"keypoints_3d\": {\"right_wrist\": [0.03, 0.04, 2],"
                        " \"left_wrist\": null}}\n");
  const CliRun r = run_cli("eval --pred " + pred + " --gt " + gt + " --pck-mm 40");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_NEAR(j["overall"]["mpjpe_mm"].get<double>(), 50.0, 1e-9);
  EXPECT_EQ(j["overall"]["missing"], 1);
  EXPECT_DOUBLE_EQ(j["overall"]["pck"].get<double>(), 0.0);
  EXPECT_NEAR(j["body_parts"]["R-Upper"]["mpjpe_mm"].get<double>(), 50.0, 1e-9);
  EXPECT_TRUE(j["body_parts"]["Lower"]["mpjpe_mm"].is_null());
  EXPECT_EQ(run_cli("eval --pred " + pred + " --gt " + gt + " --joints right_wrist,pelvis").code, 0);

  const std::string broken = write_file("cli_broken.jsonl", "{\"image\": \"f.png\",\n");
  EXPECT_EQ(run_cli("eval --pred " + broken + " --gt " + gt).code, 1);
  EXPECT_EQ(run_cli("eval --pred " + pred + " --gt /nonexistent/gt.jsonl").code, 1);
  EXPECT_EQ(run_cli("eval --pred " + pred + " --gt " + gt + " --reward-lambda 2").code, 1);
  EXPECT_EQ(run_cli("eval --pred " + pred + " --gt " + gt + " --joints nose").code, 1);
  EXPECT_EQ(run_cli("eval --pred " + pred).code, 2);  // --gt missing: a usage mistake
}

TEST(EvalCli, PairsByResolvedPathThenFileNameAndRefusesNoPairAtAll) {
  const std::string gt = write_file(
      "cli_pair_gt.jsonl", "{\"image\": \"images/f.png\", \"joints_3d\": {\"right_wrist\": [0, 0, 2]}}\n"
                           "{\"image\": \"images/g.png\", \"joints_3d\": {\"right_wrist\": [0, 0, 2]}}\n");
  // As `taihri run` writes them from the same folder with "./", from another folder, and an error
  // line of a batch.
  const std::string pred = write_file(
      "cli_pair_pred.jsonl", "{\"image\": \"./images/f.png\", \"keypoints_3d\": {\"right_wrist\": [0.03, 0.04, 2]}}\n"
                             "{\"image\": \"../robot/images/g.png\", \"error\": \"cannot read image\"}\n");
  const CliRun r = run_cli("eval --pred " + pred + " --gt " + gt);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["samples"], 1);
  EXPECT_EQ(j["failed_images"], 1);
  EXPECT_EQ(j["matched_by_file_name"], 1);
  EXPECT_EQ(j["images_without_prediction"], 0);
  EXPECT_NEAR(j["overall"]["mpjpe_mm"].get<double>(), 50.0, 1e-9);
  EXPECT_NE(r.err.find("1 image(s) paired by file name alone"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;

  // Two ground truths named f.png: the prediction of that name is not guessed at, and with no
  // pair left the report would be empty, which is an error.
  const std::string twins = write_file(
      "cli_pair_twins.jsonl", "{\"image\": \"a/f.png\", \"joints_3d\": {\"right_wrist\": [0, 0, 2]}}\n"
                              "{\"image\": \"b/f.png\", \"joints_3d\": {\"right_wrist\": [0, 0, 2]}}\n");
  const CliRun ambiguous = run_cli("eval --pred " + pred + " --gt " + twins);
  EXPECT_EQ(ambiguous.code, 1);
  EXPECT_NE(ambiguous.err.find("no prediction pairs with a ground-truth image"), std::string::npos) << ambiguous.err;
  const std::string other = write_file(
      "cli_pair_other.jsonl", "{\"image\": \"h.png\", \"keypoints_3d\": {\"right_wrist\": [0, 0, 2]}}\n");
  const CliRun none = run_cli("eval --pred " + other + " --gt " + gt);
  EXPECT_EQ(none.code, 1);
  EXPECT_NE(none.err.find("'images/f.png'"), std::string::npos) << none.err;
  EXPECT_TRUE(none.out.empty());

  // With one pair left, the ambiguous name is said on stderr.
  const std::string mixed = write_file(
      "cli_pair_mixed.jsonl", "{\"image\": \"a/f.png\", \"joints_3d\": {\"right_wrist\": [0, 0, 2]}}\n"
                              "{\"image\": \"b/f.png\", \"joints_3d\": {\"right_wrist\": [0, 0, 2]}}\n"
                              "{\"image\": \"h.png\", \"joints_3d\": {\"right_wrist\": [0, 0, 2]}}\n");
  const std::string both = write_file(
      "cli_pair_both.jsonl", "{\"image\": \"c/f.png\", \"keypoints_3d\": {\"right_wrist\": [0, 0, 2]}}\n"
                             "{\"image\": \"h.png\", \"keypoints_3d\": {\"right_wrist\": [0, 0, 2]}}\n");
  const CliRun partly = run_cli("eval --pred " + both + " --gt " + mixed);
  ASSERT_EQ(partly.code, 0) << partly.err;
  EXPECT_EQ(nlohmann::json::parse(partly.out)["samples"], 1);
  EXPECT_NE(partly.err.find("1 file name(s) left unpaired"), std::string::npos) << partly.err;
  EXPECT_NE(partly.err.find("f.png"), std::string::npos) << partly.err;
}

TEST(AlignCli, MovesTheMeshOntoTheAnchors) {
  const std::string mesh = write_file("cli_body.obj", "v 0 0 0\nv 0.3 0 0\nv 0 0.3 0\nf 1 2 3\n");
  const std::string joints = write_file(
      "cli_joints.json", "{\"right_shoulder\": [0, 0, 0], \"right_elbow\": [0.3, 0, 0], "
                         "\"right_wrist\": [0, 0.3, 0]}");
  const std::string anchors = write_file(
      "cli_anchors.json", "{\"keypoints_3d\": {\"right_shoulder\": [1, 1, 2], "
                          "\"right_elbow\": [1.3, 1, 2], \"right_wrist\": [1, 1.3, 2], "
                          "\"head\": null}}");
  const std::string out = ::testing::TempDir() + "cli_aligned.obj";
  const CliRun r = run_cli("align --mesh " + mesh + " --mesh-joints " + joints + " --anchors " +
                        anchors + " --out " + out);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["method"], "least_squares");
  EXPECT_LT(j["residual_mm"]["right_wrist"].get<double>(), 1e-6);
  EXPECT_NE(slurp(out).find("v 1.3 1 2\n"), std::string::npos);

  const CliRun one = run_cli("align --mesh " + mesh + " --mesh-joints " + joints + " --anchors " +
                          anchors + " --joints right_wrist --out " + out);
  ASSERT_EQ(one.code, 0) << one.err;
  EXPECT_EQ(nlohmann::json::parse(one.out)["method"], "translation");

  EXPECT_EQ(run_cli("align --mesh " + mesh + " --mesh-joints " + joints + " --anchors " +
                    anchors + " --joints head --out " + out).code, 1);
  EXPECT_EQ(run_cli("align --mesh " + mesh + " --mesh-joints " + joints + " --anchors " +
                    anchors + " --joints right_wrist --scale --out " + out).code, 1);
  EXPECT_EQ(run_cli("align --mesh /nonexistent.obj --mesh-joints " + joints + " --anchors " +
                    anchors + " --out " + out).code, 1);
  EXPECT_EQ(run_cli("align --mesh " + mesh + " --mesh-joints " + joints + " --anchors " +
                    anchors + " --out /nonexistent/dir/out.obj").code, 1);
  EXPECT_EQ(run_cli("align --mesh " + mesh + " --mesh-joints " + joints + " --anchors " +
                    joints).code, 2);  // --out missing
  EXPECT_EQ(j["warnings"], nlohmann::json::array());
  EXPECT_LT(j["conditioning"]["condition_number"].get<double>(), 10);

  // Two anchors cannot carry a scale.
  const CliRun scale2 = run_cli("align --mesh " + mesh + " --mesh-joints " + joints + " --anchors " + anchors +
                                " --joints right_shoulder,right_elbow --scale --out " + out);
  EXPECT_EQ(scale2.code, 1);
  EXPECT_NE(scale2.err.find("at least 3 anchors"), std::string::npos) << scale2.err;
  // Nearly on one line: the fit goes ahead with a warning in the report and on stderr.
  const std::string line = write_file(
      "cli_line.json", "{\"right_shoulder\": [0, 0, 0], \"right_elbow\": [0.3, 0.02, 0], \"right_wrist\": [0.6, 0, 0]}");
  const CliRun near = run_cli("align --mesh " + mesh + " --mesh-joints " + line + " --anchors " + line + " --out " + out);
  ASSERT_EQ(near.code, 0) << near.err;
  const nlohmann::json w = nlohmann::json::parse(near.out);
  ASSERT_EQ(w["warnings"].size(), 1u);
  EXPECT_GT(w["conditioning"]["condition_number"].get<double>(), 10);
  EXPECT_NE(near.err.find("taihri align: warning: "), std::string::npos) << near.err;
}

// docs/mesh-align.md's worked example, on the files it ships.
TEST(AlignCli, TheDocumentedExampleRuns) {
  const std::string dir = std::string(TAIHRI_TEST_DATA_DIR) + "/../../docs/examples/align/";
  const std::string files = "align --mesh " + dir + "body.obj --mesh-joints " + dir + "body_joints.json --anchors " +
                            dir + "frame0_anchors.json --out " + scratch("example.obj");
  const CliRun all = run_cli(files);
  ASSERT_EQ(all.code, 0) << all.err;
  const nlohmann::json j = nlohmann::json::parse(all.out);
  EXPECT_EQ(j["method"], "least_squares");
  EXPECT_EQ(j["residual_mm"].size(), 10u);
  for (const auto& [joint, mm] : j["residual_mm"].items()) EXPECT_LT(mm.get<double>(), 60) << joint;
  EXPECT_TRUE(j["warnings"].empty());
  EXPECT_TRUE(all.err.empty()) << all.err;
  const CliRun spine = run_cli(files + " --joints head,neck,spine3");
  ASSERT_EQ(spine.code, 0) << spine.err;
  EXPECT_EQ(nlohmann::json::parse(spine.out)["warnings"].size(), 1u);
  EXPECT_EQ(run_cli(files + " --joints left_shoulder,right_shoulder --scale").code, 1);
}

}  // namespace
