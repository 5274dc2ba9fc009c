#include "taihri/smoothing.h"

#include <cmath>
#include <cstdlib>
#include <numbers>

#include "taihri/error.h"

namespace taihri {

namespace {

// The smoothing factor of an exponential filter with cutoff fc (Hz) at sample interval te (s).
double alpha(double te, double fc) {
  const double tau = 1.0 / (2 * std::numbers::pi * fc);
  return 1.0 / (1.0 + tau / te);
}

}  // namespace

OneEuroParams parse_smoothing(std::string_view spec) {
  const std::string text(spec);
  const std::string kName = "one-euro";
  if (text.rfind(kName, 0) != 0 || (text.size() > kName.size() && text[kName.size()] != ':')) {
    throw Error("--smooth '" + text + "': expected one-euro or one-euro:min_cutoff,beta,d_cutoff");
  }
  OneEuroParams p;
  if (text.size() == kName.size()) return p;
  double* fields[] = {&p.min_cutoff, &p.beta, &p.d_cutoff};
  size_t start = kName.size() + 1;
  for (int i = 0; i < 3; ++i) {
    const size_t end = i < 2 ? text.find(',', start) : text.size();
    if (end == std::string::npos) {
      throw Error("--smooth '" + text + "': expected three numbers min_cutoff,beta,d_cutoff");
    }
    const std::string field = text.substr(start, end - start);
    char* stop = nullptr;
    const double v = std::strtod(field.c_str(), &stop);
    if (field.empty() || *stop != '\0' || !std::isfinite(v) || v < 0 || (i != 1 && v == 0)) {
      throw Error("--smooth '" + text + "': '" + field + "' must be a number (" +
                  (i == 1 ? "beta >= 0" : "cutoffs > 0 Hz") + ")");
    }
    *fields[i] = v;
    start = end + 1;
  }
  return p;
}

double OneEuroFilter::filter(double x, double t) {
  if (!started_) {
    started_ = true;
    t_ = t;
    x_ = x;
    dx_ = 0;
    return x;
  }
  const double te = t - t_;
  if (!(te > 0)) return x_;
  t_ = t;
  const double dx = (x - x_) / te;
  dx_ += alpha(te, params_.d_cutoff) * (dx - dx_);
  const double cutoff = params_.min_cutoff + params_.beta * std::abs(dx_);
  x_ += alpha(te, cutoff) * (x - x_);
  return x_;
}

KeypointSmoother::Joint& KeypointSmoother::joint(const std::string& name) {
  auto it = joints_.find(name);
  if (it == joints_.end()) {
    it = joints_.emplace(name, Joint{OneEuroFilter(params_), OneEuroFilter(params_), OneEuroFilter(params_),
                                     OneEuroFilter(params_), OneEuroFilter(params_)}).first;
  }
  return it->second;
}

void KeypointSmoother::apply(KeypointResult& result, double timestamp_ms) {
  if (!std::isfinite(timestamp_ms) || (frame_ > 0 && timestamp_ms < last_ms_)) {
    throw Error("frame timestamps must be finite and must not decrease (" + std::to_string(timestamp_ms) +
                " ms after " + std::to_string(last_ms_) + " ms)");
  }
  last_ms_ = timestamp_ms;
  const double t = timestamp_ms / 1000.0;
  const long long frame = frame_++;
  // A joint back after more than reset_after missing frames starts afresh: its old state says
  // nothing about where it is now.
  auto seen = [&](const std::string& name) -> Joint& {
    Joint& j = joint(name);
    if (j.last_frame != frame) {
      if (j.last_frame >= 0 && frame - j.last_frame - 1 > reset_after_) {
        for (OneEuroFilter* f : {&j.u, &j.v, &j.x, &j.y, &j.z}) f->reset();
      }
      j.last_frame = frame;
    }
    return j;
  };
  for (Keypoint2D& k : result.keypoints_2d) {
    if (!k.visible) continue;
    Joint& j = seen(k.name);
    k.u = j.u.filter(k.u, t);
    k.v = j.v.filter(k.v, t);
  }
  for (Keypoint3D& k : result.keypoints_3d) {
    if (!k.visible) continue;
    Joint& j = seen(k.name);
    k.x = j.x.filter(k.x * 1000, t) / 1000;
    k.y = j.y.filter(k.y * 1000, t) / 1000;
    k.z = j.z.filter(k.z * 1000, t) / 1000;
  }
}

}  // namespace taihri
