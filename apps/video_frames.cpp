#include "apps/video_frames.h"

#include <atomic>
#include <chrono>
#include <csignal>
#include <regex>

#include "taihri/error.h"

namespace taihri::app {

namespace {

double steady_ms() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::atomic<bool> interrupted{false};
void on_signal(int) { interrupted.store(true); }

}  // namespace

VideoFrames::VideoFrames(const std::string& source, Options options) : options_(options) {
  if (options_.every < 1) throw Error("--every must be at least 1");
  if (options_.max_frames < 0) throw Error("--max-frames must not be negative");
  std::smatch device;
  static const std::regex kDevice(R"((?:/dev/video)?(\d+))");
  if (std::regex_match(source, device, kDevice)) {
    camera_ = true;
    capture_.open(std::stoi(device[1].str()), cv::CAP_V4L2);
  } else {
    capture_.open(source, cv::CAP_FFMPEG);
  }
  if (!capture_.isOpened()) {
    throw Error("cannot open video '" + source + "'" +
                (camera_ ? " (no such V4L2 camera, or it is busy)" : " (missing, or not a video OpenCV's FFmpeg reads)"));
  }
  fps_ = capture_.get(cv::CAP_PROP_FPS);
  if (!camera_) {
    const double count = capture_.get(cv::CAP_PROP_FRAME_COUNT);
    if (count > 0) declared_frames_ = static_cast<long long>(count);
  }
}

long long VideoFrames::expected_frames() const {
  if (declared_frames_ < 0) return options_.max_frames ? options_.max_frames : -1;
  const long long processed = (declared_frames_ + options_.every - 1) / options_.every;
  return options_.max_frames ? std::min(processed, options_.max_frames) : processed;
}

bool VideoFrames::next(Frame& frame) {
  if (options_.max_frames && processed_ >= options_.max_frames) return false;
  while (true) {
    if (!capture_.read(frame.bgr) || frame.bgr.empty()) return false;
    const long long index = read_++;
    // Files carry their frames' times; cameras often report 0, so their frames are timed by the
    // clock from the first one.
    double ms = capture_.get(cv::CAP_PROP_POS_MSEC);
    if (clock_start_ms_ < 0) clock_start_ms_ = steady_ms();
    if (camera_ && !(ms > 0)) ms = steady_ms() - clock_start_ms_;
    if (index % options_.every) continue;
    frame.index = index;
    frame.timestamp_ms = ms;
    ++processed_;
    return true;
  }
}

InterruptFlag::InterruptFlag() {
  interrupted.store(false);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
}

InterruptFlag::~InterruptFlag() {
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
}

bool InterruptFlag::raised() const { return interrupted.load(); }

}  // namespace taihri::app
