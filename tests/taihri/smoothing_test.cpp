// The One Euro smoother on a synthetic jittered trajectory (the error against the clean one and
// the lag at the default parameters), its --smooth values, and restarts of joints that vanish.
#include "taihri/smoothing.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "taihri/error.h"

namespace taihri {
namespace {

constexpr double kFps = 30;
constexpr int kFrames = 300, kSettle = 30;

// A wrist reaching back and forth (80 px, 8 cm at 0.25 Hz) and a still shoulder, both with
// 8 px / 8 mm of jitter, which is about what one bin of TAIHRI's answers spans.
struct Trajectory {
  std::vector<KeypointResult> clean, noisy;
};

Trajectory make_trajectory() {
  std::mt19937 rng(3);
  std::normal_distribution<double> px(0, 8), mm(0, 0.008);
  Trajectory tr;
  for (int i = 0; i < kFrames; ++i) {
    const double phase = 2 * std::numbers::pi * 0.25 * i / kFps;
    KeypointResult clean;
    clean.keypoints_2d = {{"right_wrist", 400 + 80 * std::sin(phase), 300 + 60 * std::cos(phase), true},
                          {"right_shoulder", 350, 200, true}};
    clean.keypoints_3d = {{"right_wrist", 0.1 + 0.08 * std::sin(phase), 0.05, 1.5 + 0.06 * std::cos(phase), true},
                          {"right_shoulder", 0.0, -0.2, 1.6, true}};
    KeypointResult noisy = clean;
    for (Keypoint2D& k : noisy.keypoints_2d) k.u += px(rng), k.v += px(rng);
    for (Keypoint3D& k : noisy.keypoints_3d) k.x += mm(rng), k.y += mm(rng), k.z += mm(rng);
    tr.clean.push_back(clean);
    tr.noisy.push_back(noisy);
  }
  return tr;
}

// Root-mean-square distance of `a` at frame i from `clean` at frame i - shift, per space.
struct Errors {
  double px = 0, m = 0;
};
Errors rms(const std::vector<KeypointResult>& a, const std::vector<KeypointResult>& clean, int shift) {
  Errors e;
  int n = 0;
  for (int i = kSettle; i < kFrames; ++i, ++n) {
    for (size_t j = 0; j < 2; ++j) {
      const Keypoint2D &p = a[size_t(i)].keypoints_2d[j], &q = clean[size_t(i - shift)].keypoints_2d[j];
      e.px += (p.u - q.u) * (p.u - q.u) + (p.v - q.v) * (p.v - q.v);
      const Keypoint3D &r = a[size_t(i)].keypoints_3d[j], &s = clean[size_t(i - shift)].keypoints_3d[j];
      e.m += (r.x - s.x) * (r.x - s.x) + (r.y - s.y) * (r.y - s.y) + (r.z - s.z) * (r.z - s.z);
    }
  }
  return {std::sqrt(e.px / n), std::sqrt(e.m / n)};
}

TEST(OneEuro, DefaultParametersCutJitterByAThirdAndLagUnderAFrame) {
  const Trajectory tr = make_trajectory();
  std::vector<KeypointResult> smoothed = tr.noisy;
  KeypointSmoother smoother;
  for (int i = 0; i < kFrames; ++i) smoother.apply(smoothed[size_t(i)], 1000.0 * i / kFps);
  const Errors raw = rms(tr.noisy, tr.clean, 0), out = rms(smoothed, tr.clean, 0);
  EXPECT_LE(out.px, 0.7 * raw.px) << "raw " << raw.px << " px, smoothed " << out.px << " px";
  EXPECT_LE(out.m, 0.7 * raw.m) << "raw " << raw.m << " m, smoothed " << out.m << " m";
  // The lag: the shift of the clean trajectory the smoothed one lies closest to.
  int best_px = 0, best_m = 0;
  for (int shift = 1; shift <= 6; ++shift) {
    const Errors e = rms(smoothed, tr.clean, shift);
    if (e.px < rms(smoothed, tr.clean, best_px).px) best_px = shift;
    if (e.m < rms(smoothed, tr.clean, best_m).m) best_m = shift;
  }
  EXPECT_LE(best_px, 1);
  EXPECT_LE(best_m, 1);
  RecordProperty("rms_px_raw_smoothed", std::to_string(raw.px) + " " + std::to_string(out.px));
  RecordProperty("rms_mm_raw_smoothed", std::to_string(1000 * raw.m) + " " + std::to_string(1000 * out.m));
  RecordProperty("lag_frames_2d_3d", std::to_string(best_px) + " " + std::to_string(best_m));
}

TEST(OneEuro, ParsesItsFlagValue) {
  const OneEuroParams d = parse_smoothing("one-euro");
  EXPECT_EQ(d.min_cutoff, 1.0);
  EXPECT_EQ(d.beta, 0.02);
  EXPECT_EQ(d.d_cutoff, 1.0);
  const OneEuroParams p = parse_smoothing("one-euro:0.5,0,2");
  EXPECT_EQ(p.min_cutoff, 0.5);
  EXPECT_EQ(p.beta, 0.0);
  EXPECT_EQ(p.d_cutoff, 2.0);
  for (const char* bad : {"", "kalman", "one-euro:", "one-euro:1,2", "one-euro:1,2,3,4", "one-euro:0,0.1,1",
                          "one-euro:1,-1,1", "one-euro:1,x,1", "one-euro:1,0.1,nan", "one-eurox"}) {
    EXPECT_THROW(parse_smoothing(bad), Error) << bad;
  }
}

KeypointResult wrist_at(double u, bool visible = true) {
  KeypointResult r;
  r.keypoints_2d = {{"right_wrist", u, 100, visible}};
  r.keypoints_3d = {{"right_wrist", u / 1000, 0, 1, visible}};
  return r;
}

TEST(OneEuro, AJointGoneLongerThanTheResetRestarts) {
  KeypointSmoother smoother(OneEuroParams{}, 2);
  double t = 0;
  auto step = [&](KeypointResult r) {
    smoother.apply(r, t);
    t += 1000 / kFps;
    return r;
  };
  for (int i = 0; i < 10; ++i) step(wrist_at(100));
  // Missing for two frames (the limit): the filter carries on, so a jump is smoothed.
  step(wrist_at(0, false));
  step(wrist_at(0, false));
  const KeypointResult kept = step(wrist_at(200));
  EXPECT_LT(kept.keypoints_2d[0].u, 200);
  EXPECT_LT(kept.keypoints_3d[0].x, 0.2);
  // Missing for three: it restarts, and a restarted filter passes its first sample through.
  for (int i = 0; i < 3; ++i) step(wrist_at(0, false));
  const KeypointResult restarted = step(wrist_at(300));
  EXPECT_EQ(restarted.keypoints_2d[0].u, 300);
  EXPECT_EQ(restarted.keypoints_3d[0].x, 0.3);
  // Invisible joints are left as they are.
  EXPECT_EQ(step(wrist_at(5, false)).keypoints_2d[0].u, 5);
}

TEST(OneEuro, RefusesTimeGoingBackwards) {
  KeypointSmoother smoother;
  KeypointResult r = wrist_at(100);
  smoother.apply(r, 100);
  smoother.apply(r, 100);
  EXPECT_THROW(smoother.apply(r, 50), Error);
  EXPECT_THROW(smoother.apply(r, NAN), Error);
}

}  // namespace
}  // namespace taihri
