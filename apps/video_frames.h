// Frames of a video file or a V4L2 camera (/dev/videoN, or its number) through OpenCV's videoio,
// with their index and time, for `taihri run --video`.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <string>

namespace taihri::app {

class VideoFrames {
 public:
  struct Options {
    long long every = 1;       // process one frame in `every`
    long long max_frames = 0;  // stop after this many processed frames; 0: the whole stream
  };
  struct Frame {
    long long index = 0;      // in the stream, counting skipped frames
    double timestamp_ms = 0;  // the container's time of the frame, or the capture's clock
    cv::Mat bgr;
  };

  // Throws taihri::Error naming the source when it cannot be opened.
  VideoFrames(const std::string& source, Options options);

  // The next frame to process; false at the end of the stream or after max_frames.
  bool next(Frame& frame);
  // Frames per second the source declares (0 when unknown, as for many cameras).
  double fps() const { return fps_; }
  // The number of frames the source declares, after --every and --max-frames; -1 for a camera.
  long long expected_frames() const;
  bool is_camera() const { return camera_; }

 private:
  cv::VideoCapture capture_;
  Options options_;
  bool camera_ = false;
  double fps_ = 0;
  long long declared_frames_ = -1;
  long long read_ = 0, processed_ = 0;
  double clock_start_ms_ = -1;
};

// Sets a flag on SIGINT (and SIGTERM) while alive, so a loop can finish the frame it is on and
// stop with its output complete; the previous handlers come back on destruction.
class InterruptFlag {
 public:
  InterruptFlag();
  ~InterruptFlag();
  InterruptFlag(const InterruptFlag&) = delete;
  InterruptFlag& operator=(const InterruptFlag&) = delete;
  bool raised() const;
};

}  // namespace taihri::app
