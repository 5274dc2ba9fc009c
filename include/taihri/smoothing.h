// Temporal smoothing of keypoints over the frames of one stream (a video, a camera, a stream
// session): the One Euro filter (Casiez, Roussel, Vogel, CHI 2012) on each coordinate of each
// joint, timed by the frames' own timestamps.
#pragma once

#include <map>
#include <string>
#include <string_view>

#include "taihri/keypoints.h"

namespace taihri {

// min_cutoff (Hz): the cutoff at rest; lower removes more jitter from a still joint.
// beta: how fast the cutoff rises with speed (per pixel/s in 2D, per mm/s in 3D); higher lags
// less behind fast motion but lets more jitter through. d_cutoff (Hz): the cutoff of the speed
// estimate itself.
struct OneEuroParams {
  double min_cutoff = 1.0;
  double beta = 0.02;
  double d_cutoff = 1.0;
};

// "one-euro" or "one-euro:min_cutoff,beta,d_cutoff" (the --smooth value); throws taihri::Error
// naming the value otherwise.
OneEuroParams parse_smoothing(std::string_view spec);

class OneEuroFilter {
 public:
  explicit OneEuroFilter(OneEuroParams params = {}) : params_(params) {}
  // The filtered value of sample x at time t (seconds, increasing); the first sample passes
  // through. A sample at the time of the previous one returns the previous output.
  double filter(double x, double t);
  void reset() { started_ = false; }

 private:
  OneEuroParams params_;
  bool started_ = false;
  double t_ = 0, x_ = 0, dx_ = 0;
};

// One stream's smoother: each joint's u, v (pixels) and x, y, z (filtered in millimetres, so
// one parameter set suits both: a millimetre at a metre is about a pixel at f = 1000). A joint
// missing (absent or not visible) for more than `reset_after` frames restarts its filter when it
// comes back.
class KeypointSmoother {
 public:
  explicit KeypointSmoother(OneEuroParams params = {}, int reset_after = 5)
      : params_(params), reset_after_(reset_after) {}

  // Replaces the visible joints of `result` by their smoothed values; `timestamp_ms` is the
  // frame's time and must not decrease (throws taihri::Error otherwise).
  void apply(KeypointResult& result, double timestamp_ms);

 private:
  struct Joint {
    OneEuroFilter u, v, x, y, z;
    long long last_frame = -1;
  };
  Joint& joint(const std::string& name);

  OneEuroParams params_;
  int reset_after_;
  long long frame_ = 0;
  double last_ms_ = 0;
  std::map<std::string, Joint> joints_;
};

}  // namespace taihri
