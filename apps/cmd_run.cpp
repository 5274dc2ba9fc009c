// taihri run: camera image + intrinsics + instruction -> metric 3D keypoints (JSON), optionally
// an overlay picture, robot-frame targets, and many images in one model load.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "apps/camera_source.h"
#include "apps/command.h"
#include "apps/flags.h"
#include "apps/image_file.h"
#include "apps/overlay.h"
#include "apps/progress.h"
#include "apps/request_json.h"
#include "apps/run_frames.h"
#include "apps/run_stream.h"
#include "apps/video_frames.h"
#include "runtime/image/image.h"
#include "taihri/confidence.h"
#include "taihri/error.h"
#include "taihri/result_json.h"
#include "taihri/robot_frame.h"
#include "taihri/session.h"
#include "taihri/smoothing.h"

namespace {

namespace fs = std::filesystem;
using taihri::Error;

const taihri::app::CommandSpec kRunSpec{
    "--model M (--image I | --image-dir DIR | --image-list FILE | --video PATH|/dev/videoN)\n"
    "    (--fx F [--fy F] --cx C --cy C | --camera-info FILE) (--prompt \"...\" | --keypoints a,b,c | --task T)...\n"
    "    [--json OUT] [--overlay OUT.png | --overlay-dir DIR] [--extrinsics FILE] [flags]\n"
    "--model M --stream [--threads N] [--kv-cache f32|f16] [--smooth ...] [--full-precision] [--verbose]",
    taihri::app::with_flags(
        taihri::app::with_flags(
            {
                {"model", "FILE", "the .taihri model file (taihri convert makes one from a Hugging Face folder)", false, 'm'},
                {"image", "FILE", "one image (PNG, JPEG, BMP or WebP); - reads it from standard input"},
                {"image-dir", "DIR", "every image in DIR, in name order: one JSON line each"},
                {"image-list", "FILE",
                 "images listed one per line: a path, or a JSON object {image, fx, fy, cx, cy | camera_info,\n"
                 "prompt | keypoints | task, id}; paths relative to the list file"},
                {"video", "PATH", "a video file or a V4L2 camera (/dev/videoN): one JSON line per processed frame"},
            },
            taihri::app::camera_flag_specs()),
        taihri::app::with_flags(
            {
                {"prompt", "TEXT", "a question in words, e.g. \"shake my right hand\"", true, 'p'},
                {"keypoints", "LIST", "joints by name, comma-separated (e.g. left_wrist,right_wrist)", true},
                {"task", "T",
                 "hand_shake, shoulder_massage, hug or lift_from_wheelchair: alone it asks for the task's\n"
                 "joints; beside one --prompt or --keypoints it adds the task's targets to that answer",
                 true},
                {"json", "OUT", "write the JSON there (- or absent: standard output)"},
                {"overlay", "OUT.png", "draw the answer on the image and write it there (one --image)"},
                {"overlay-dir", "DIR", "write each image's overlay into DIR (batch modes)"},
                {"overlay-video", "OUT", "with --video: write the frames with their overlays (.mp4 or .avi)"},
                {"extrinsics", "FILE",
                 "camera-to-robot-base transform (docs/robot-frame.md): adds keypoints_robot and targets in the\n"
                 "base frame"},
                {"crop", "PX",
                 "centre-crop the focal-unified image to at most PX x PX pixels before the model (default 0: none)"},
                {"box", "on|off|optional", "whether the answer starts with a person box (default optional)"},
                {"max-tokens", "N", "at most N answer tokens (default 0: the model file's generation limit)"},
                {"repetition-penalty", "P", "penalty on token ids already in the prompt or answer (default: the model file's,\n1.05 for TAIHRI; 1 disables it)"},
                {"any-order", "", "let the model choose the order of the requested joints"},
                {"min-pixels", "N", "lower bound on the model input's pixel count (default: the model's)"},
                {"max-pixels", "N", "upper bound on the model input's pixel count (default: the model's)"},
                {"bin-decoding", "argmax|median",
                 "how a coordinate is read from its bin distribution (default argmax: the token written)"},
                {"unconstrained", "", "decode without the answer grammar (the model may write anything)"},
                {"no-jump-forward", "", "run the model on tokens the grammar forces too (slower; for tests)"},
                {"every", "N", "with --video: process one frame in N (default 1)"},
                {"max-frames", "N", "with --video: stop after N processed frames (default 0: the whole stream)"},
                {"smooth", "one-euro[:MIN_CUTOFF,BETA,D_CUTOFF]",
                 "filter each joint over the frames (One Euro; defaults 1 Hz, 0.02, 1 Hz); the unfiltered\n"
                 "values stay under \"raw\""},
                {"smooth-reset", "N", "restart a joint's filter when it was missing for more than N frames (default 5)"},
                {"min-confidence", "P",
                 "0..1: report a joint missing when its probability within +-5 bins is below P\n"
                 "(a low_confidence problem; default: keep every joint)"},
                {"full-precision", "", "write every digit of the numbers (default: 0.1 mm and 0.01 px)"},
                {"stream", "",
                 "read one request JSON per line on standard input (the body of taihri serve's POST\n"
                 "/v1/keypoints, with image a path or image_base64) and answer each with one line"},
            },
            taihri::app::session_flag_specs())),
    {},
    0,
    "The JSON goes to standard output without --json; batch modes and --video write one JSON line per\n"
    "image or frame. A frame's own camera (NAME.json beside NAME.png, camera_info.yaml in the folder, a list\n"
    "line's fields) comes before the command line's; its own question is asked when the command line asks\n"
    "none. Each --prompt, --keypoints and --task is one question, answered in the order given from one\n"
    "encoding of the frame (a JSON line each, with \"question\"). Ctrl-C stops --video after the current\n"
    "frame. Schemas: docs/json-schema.md; frames and cameras: docs/frames.md; --stream: docs/serving.md.\n"};

// --threads, --kv-cache and --verbose, shared by the one-shot and the stream modes.
taihri::SessionOptions session_options_from(const taihri::app::Flags& flags) {
  long long threads = flags.get_int("threads", 0);
  if (threads < 0 || threads > 1024) throw Error("--threads must be between 0 (physical cores) and 1024");
  taihri::SessionOptions options;
  options.threads = int(threads);
  options.verbose = flags.has("verbose");
  if (auto kv = flags.get("kv-cache")) {
    if (*kv == "f32") options.kv_cache = taihri::KvCache::kF32;
    else if (*kv == "f16") options.kv_cache = taihri::KvCache::kF16;
    else throw Error("--kv-cache must be f32 or f16");
  }
  return options;
}

// Requests come from stdin, so every per-request flag would be silently ignored: refuse them.
int run_stream_mode(const taihri::app::Flags& flags) {
  for (const char* name : {"image", "image-dir", "image-list", "fx", "fy", "cx", "cy", "prompt", "keypoints", "json",
                           "overlay", "overlay-dir", "extrinsics", "task", "crop", "box", "max-tokens",
                           "repetition-penalty", "min-pixels", "max-pixels", "bin-decoding", "any-order",
                           "unconstrained", "no-jump-forward", "camera-info", "video", "every", "max-frames",
                           "overlay-video", "min-confidence"}) {
    if (flags.has(name)) throw Error(std::string("--") + name + " does not apply with --stream: each line carries its request");
  }
  std::unique_ptr<taihri::Session> session = taihri::Session::open(flags.require("model"), session_options_from(flags));
  taihri::app::StreamOptions stream;
  if (const auto spec = flags.get("smooth")) stream.smoothing = taihri::parse_smoothing(*spec);
  stream.smooth_reset = int(flags.get_int("smooth-reset", 5));
  stream.full_precision = flags.has("full-precision");
  if (flags.has("smooth-reset") && !stream.smoothing) throw Error("--smooth-reset goes with --smooth");
  if (stream.smooth_reset < 0) throw Error("--smooth-reset must not be negative");
  int failures = taihri::app::run_stream(*session, std::cin, stdout, stream);
  if (failures) std::fprintf(stderr, "taihri run --stream: %d request(s) failed\n", failures);
  return failures ? 1 : 0;
}

// The options every question shares, from the command line.
taihri::RequestOptions options_from_flags(const taihri::app::Flags& flags) {
  taihri::RequestOptions o;
  std::string box = flags.get_or("box", "optional");
  if (box == "on") o.box = taihri::BoxMode::kOn;
  else if (box == "off") o.box = taihri::BoxMode::kOff;
  else if (box == "optional") o.box = taihri::BoxMode::kOptional;
  else throw Error("--box must be on, off or optional");
  o.crop = int(flags.get_int("crop", 0));
  o.max_new_tokens = flags.get_int("max-tokens", 0);
  o.repetition_penalty = flags.get_double("repetition-penalty", -1);
  o.min_pixels = flags.get_int("min-pixels", 0);
  o.max_pixels = flags.get_int("max-pixels", 0);
  o.any_order = flags.has("any-order");
  o.constrained = !flags.has("unconstrained");
  o.jump_forward = !flags.has("no-jump-forward");
  if (auto b = flags.get("bin-decoding")) {
    if (*b == "argmax") o.bin_decoding = taihri::BinDecoding::kArgmax;
    else if (*b == "median") o.bin_decoding = taihri::BinDecoding::kMedian;
    else throw Error("--bin-decoding must be argmax or median");
  }
  if (o.crop < 0 || o.max_new_tokens < 0 || o.min_pixels < 0 || o.max_pixels < 0) {
    throw Error("--crop, --max-tokens, --min-pixels and --max-pixels must not be negative");
  }
  return o;
}

void write_overlay(const std::string& path, cv::Mat& bgr) {
  bool ok = false;
  try {
    ok = cv::imwrite(path, bgr);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok) throw Error("cannot write overlay '" + path + "' (unwritable path or unknown extension)");
}

// Answers every question of one frame: a single question runs as one request, several share one
// encoding of the frame. The answers come in question order.
std::vector<taihri::Result> answer_frame(taihri::Session& session, taihri::Request request,
                                         const std::vector<taihri::app::RunQuestion>& questions,
                                         const taihri::RequestOptions& options) {
  auto question_of = [&](const taihri::app::RunQuestion& q) {
    taihri::Question question = q.question;
    question.options = options;
    return question;
  };
  std::vector<taihri::Result> results;
  if (questions.size() == 1) {
    const taihri::Question q = question_of(questions[0]);
    request.instruction = q.instruction;
    request.joints = q.joints;
    request.options = options;
    results.push_back(session.run(request));
    return results;
  }
  request.options = options;
  const std::shared_ptr<taihri::EncodedFrame> frame = session.encode_frame(request);
  for (const auto& q : questions) results.push_back(session.ask(*frame, question_of(q)));
  return results;
}

// The JSON of one answer with `first` (id, frame, timestamp) before its own keys and `last`
// (the unsmoothed values) after them.
std::string answer_text(const taihri::Result& result, const taihri::ResultJsonOptions& json,
                        const taihri::app::Json& first, const taihri::app::Json& last = taihri::app::Json::object()) {
  return taihri::app::with_fields(taihri::result_to_json(result, json), first, last, json.indent);
}

struct RunContext {
  taihri::Session* session = nullptr;
  std::optional<double> min_confidence;  // --min-confidence: joints below it are reported missing
  std::vector<taihri::app::RunQuestion> questions;  // the command line's
  std::optional<taihri::app::CameraSource> camera;   // the command line's
  taihri::RequestOptions options;
  std::optional<taihri::RigidTransform> extrinsics;
  std::FILE* out = stdout;
  int indent = 2;
  bool full_precision = false;  // --full-precision
};

// The answers of one decoded image as JSON lines (or one indented object for a single image and
// question); returns them with the results for the overlay.
std::vector<taihri::Result> run_image(const RunContext& c, const taihri::app::FrameJob& job,
                                      const taihri::RgbImage& image) {
  std::vector<taihri::Problem> camera_notes;
  const taihri::app::CameraSource& camera = job.camera ? *job.camera : *c.camera;
  taihri::Request request;
  request.image = {image.pixels.data(), image.width, image.height, image.stride, taihri::ImageLayout::kRgb8};
  try {
    request.intrinsics = camera.for_image(image.width, image.height, camera_notes);
  } catch (const Error& e) {
    throw Error("image '" + job.image + "': " + e.what());
  }
  // The command line's questions, else the frame's own; the frame's own camera, else the
  // command line's.
  const auto& questions = c.questions.empty() ? job.questions : c.questions;
  std::vector<taihri::Result> results = answer_frame(*c.session, request, questions, c.options);
  if (c.min_confidence) {
    for (auto& r : results) taihri::apply_min_confidence(r.keypoints, *c.min_confidence);
  }
  taihri::app::Json first = taihri::app::Json::object();
  if (!job.id.is_null()) first["id"] = job.id;
  for (size_t i = 0; i < results.size(); ++i) {
    auto& problems = results[i].keypoints.problems;
    problems.insert(problems.begin(), camera_notes.begin(), camera_notes.end());
    taihri::ResultJsonOptions json;
    json.image = job.image;
    json.task = questions[i].task;
    json.extrinsics = c.extrinsics;
    json.full_precision = c.full_precision;
    json.indent = results.size() > 1 ? -1 : c.indent;
    if (results.size() > 1) json.question = int(i);
    std::fprintf(c.out, "%s\n", answer_text(results[i], json, first).c_str());
  }
  std::fflush(c.out);
  return results;
}

// --video: each processed frame's answers as JSON lines with its index and time; smoothed per
// question when --smooth is given; stops at the end of the stream or on Ctrl-C after the frame
// it is on. Returns the number of frames that failed.
int run_video(const taihri::app::Flags& flags, const RunContext& c) {
  taihri::app::VideoFrames::Options video_options;
  video_options.every = flags.get_int("every", 1);
  video_options.max_frames = flags.get_int("max-frames", 0);
  std::optional<taihri::OneEuroParams> smoothing;
  if (const auto spec = flags.get("smooth")) smoothing = taihri::parse_smoothing(*spec);
  const long long reset = flags.get_int("smooth-reset", 5);
  if (flags.has("smooth-reset") && !smoothing) throw Error("--smooth-reset goes with --smooth");
  if (reset < 0 || reset > 1000000) throw Error("--smooth-reset must be 0..1000000 frames");
  const std::string overlay_path = flags.get_or("overlay-video", "");
  int fourcc = 0;
  if (!overlay_path.empty()) {
    const std::string ext = fs::path(overlay_path).extension().string();
    if (ext == ".mp4") fourcc = cv::VideoWriter::fourcc('m', 'p', '4', 'v');
    else if (ext == ".avi") fourcc = cv::VideoWriter::fourcc('M', 'J', 'P', 'G');
    else throw Error("--overlay-video '" + overlay_path + "' must end in .mp4 or .avi");
  }
  taihri::app::VideoFrames frames(flags.require("video"), video_options);
  std::vector<taihri::KeypointSmoother> smoothers(c.questions.size(),
                                                  taihri::KeypointSmoother(smoothing.value_or(taihri::OneEuroParams{}), int(reset)));
  cv::VideoWriter writer;
  taihri::app::InterruptFlag interrupt;
  taihri::app::ProgressBar bar("frames");
  const auto start = std::chrono::steady_clock::now();
  size_t done = 0;
  int failures = 0;
  taihri::app::VideoFrames::Frame frame;
  while (!interrupt.raised() && frames.next(frame)) {
    taihri::app::Json first = {{"frame", frame.index}, {"timestamp_ms", frame.timestamp_ms}};
    try {
      const taihri::RgbImage image = taihri::from_cv_mat(frame.bgr);
      std::vector<taihri::Problem> camera_notes;
      taihri::Request request;
      request.image = {image.pixels.data(), image.width, image.height, image.stride, taihri::ImageLayout::kRgb8};
      request.intrinsics = c.camera->for_image(image.width, image.height, camera_notes);
      std::vector<taihri::Result> results = answer_frame(*c.session, request, c.questions, c.options);
      for (size_t i = 0; i < results.size(); ++i) {
        taihri::KeypointResult& k = results[i].keypoints;
        if (c.min_confidence) taihri::apply_min_confidence(k, *c.min_confidence);
        k.problems.insert(k.problems.begin(), camera_notes.begin(), camera_notes.end());
        taihri::ResultJsonOptions json;
        json.task = c.questions[i].task;
        json.extrinsics = c.extrinsics;
        json.full_precision = c.full_precision;
        json.indent = -1;
        if (results.size() > 1) json.question = int(i);
        taihri::app::Json last = taihri::app::Json::object();
        if (smoothing) {
          const taihri::app::Json raw = taihri::app::Json::parse(taihri::result_to_json(results[i], json));
          last["raw"] = {{"keypoints_2d", raw["keypoints_2d"]}, {"keypoints_3d", raw["keypoints_3d"]}};
          smoothers[i].apply(k, frame.timestamp_ms);
        }
        std::fprintf(c.out, "%s\n", answer_text(results[i], json, first, last).c_str());
      }
      if (!overlay_path.empty()) taihri::app::draw_overlay(frame.bgr, results, c.extrinsics);
    } catch (const Error& e) {
      first["error"] = e.what();
      std::fprintf(c.out, "%s\n", first.dump().c_str());
      ++failures;
    }
    std::fflush(c.out);
    if (!overlay_path.empty()) {
      if (!writer.isOpened()) {
        const double fps = frames.fps() > 0 ? frames.fps() / double(video_options.every) : 10.0;
        if (!writer.open(overlay_path, fourcc, fps, frame.bgr.size())) {
          throw Error("cannot write --overlay-video '" + overlay_path + "'");
        }
      }
      writer.write(frame.bgr);
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ++done;
    const long long expected = frames.expected_frames();
    bar.update_rate(done, expected > 0 ? size_t(expected) : 0, double(done) / seconds, "frames");
  }
  bar.finish();
  writer.release();
  if (interrupt.raised()) std::fprintf(stderr, "taihri run: stopped after %zu frame(s)\n", done);
  return failures;
}

}  // namespace

TAIHRI_COMMAND(run, kUser, "image + intrinsics + instruction -> metric 3D keypoints (JSON, overlay)", kRunSpec) {
  if (flags.has("stream")) return run_stream_mode(flags);
  int sources = flags.has("image") + flags.has("image-dir") + flags.has("image-list") + flags.has("video");
  if (sources != 1) throw Error("give exactly one of --image, --image-dir, --image-list, --video");
  const bool video = flags.has("video");
  const bool batch = !flags.has("image") && !video;
  if (!flags.has("image") && flags.has("overlay")) {
    throw Error("--overlay takes one image; use --overlay-dir in batch modes, --overlay-video with --video");
  }
  if (!video) {
    for (const char* name : {"every", "max-frames", "overlay-video", "smooth", "smooth-reset"}) {
      if (flags.has(name)) throw Error(std::string("--") + name + " goes with --video");
    }
  }

  RunContext c;
  c.questions = taihri::app::questions_from_flags(flags);
  c.camera = taihri::app::CameraSource::from_flags(flags);
  c.options = options_from_flags(flags);
  if (auto e = flags.get("extrinsics")) c.extrinsics = taihri::load_extrinsics(*e);
  c.indent = batch ? -1 : 2;
  c.full_precision = flags.has("full-precision");
  if (flags.has("min-confidence")) {
    c.min_confidence = flags.get_double("min-confidence", 0);
    if (!(*c.min_confidence >= 0 && *c.min_confidence <= 1)) throw Error("--min-confidence must be between 0 and 1");
  }
  const std::string no_camera = "give --fx, --cx, --cy (--fy) or --camera-info FILE";
  const std::string no_question = "give --prompt, --keypoints or --task";

  // Every frame has its camera and its questions before the model loads.
  std::vector<taihri::app::FrameJob> jobs;
  if (video) {
    if (!c.camera) throw Error("--video needs a camera: " + no_camera);
    if (c.questions.empty()) throw Error(no_question);
  } else {
    jobs = taihri::app::frames_from_flags(flags);
    for (const auto& job : jobs) {
      if (!job.camera && !c.camera) {
        throw Error("no camera for image '" + job.image + "': " + no_camera +
                    (batch ? ", or a NAME.json beside the image (--image-dir), or its own fields (--image-list)" : ""));
      }
      if (job.questions.empty() && c.questions.empty()) throw Error("no question for image '" + job.image + "': " + no_question);
    }
  }
  // Where the overlays go is checked before the model loads, so a bad path costs no run.
  std::vector<std::string> overlays;
  if (video && flags.has("overlay-dir")) throw Error("--overlay-dir takes images; use --overlay-video with --video");
  if (!video) {
    std::vector<std::string> images;
    for (const auto& job : jobs) images.push_back(job.image);
    overlays = taihri::app::overlay_paths(flags.get_or("overlay", ""), flags.get_or("overlay-dir", ""), images,
                                          flags.get_or("image-dir", ""));
  }

  // A single image (standard input's too) is read, and the output opened, before the model loads,
  // so that a wrong path costs no model load.
  std::optional<taihri::RgbImage> single_image;
  if (!video && !batch) single_image = taihri::app::load_image_file(jobs[0].image);
  const std::string json_path = flags.get_or("json", "-");
  if (json_path != "-") {
    for (const auto& job : jobs) {
      std::error_code ec;
      if (fs::equivalent(json_path, job.image, ec)) throw Error("--json '" + json_path + "' is an input image; it would be overwritten");
    }
    c.out = std::fopen(json_path.c_str(), "w");
    if (!c.out) throw Error("cannot write --json '" + json_path + "'");
  }
  std::unique_ptr<taihri::Session> session = taihri::Session::open(flags.require("model"), session_options_from(flags));
  c.session = session.get();
  int failures = 0;
  if (video) {
    failures = run_video(flags, c);
  } else if (!batch) {
    const std::vector<taihri::Result> results = run_image(c, jobs[0], *single_image);
    if (!overlays.empty()) {
      cv::Mat bgr = taihri::to_bgr_mat(*single_image);
      taihri::app::draw_overlay(bgr, results, c.extrinsics);
      write_overlay(overlays[0], bgr);
    }
  } else {
    taihri::app::ProgressBar bar("images");
    for (size_t i = 0; i < jobs.size(); ++i) {
      try {
        const taihri::RgbImage image = taihri::app::load_image_file(jobs[i].image);
        const std::vector<taihri::Result> results = run_image(c, jobs[i], image);
        if (!overlays.empty()) {
          cv::Mat bgr = taihri::to_bgr_mat(image);
          taihri::app::draw_overlay(bgr, results, c.extrinsics);
          write_overlay(overlays[i], bgr);
        }
      } catch (const Error& e) {
        // One bad frame must not stop a batch: it gets an error line and the exit code says so.
        nlohmann::ordered_json line = nlohmann::ordered_json::object();
        if (!jobs[i].id.is_null()) line["id"] = jobs[i].id;
        line["image"] = jobs[i].image;
        line["error"] = e.what();
        std::fprintf(c.out, "%s\n", line.dump().c_str());
        ++failures;
      }
      bar.update(i + 1, jobs.size());
    }
    bar.finish();
  }
  if (c.out != stdout && std::fclose(c.out) != 0) throw Error("writing --json '" + json_path + "' failed");
  if (failures) {
    std::fprintf(stderr, "taihri run: %d %s failed\n", failures, video ? "frame(s)" : "image(s)");
    return 1;
  }
  return 0;
}
