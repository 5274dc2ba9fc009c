// Counters and latency histograms of `taihri serve`, written in the Prometheus text exposition
// format for GET /metrics (docs/serving.md, "Metrics").
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>

#include "taihri/session.h"

namespace taihri::app {

class ServerMetrics {
 public:
  // Stages of a request with a latency histogram: waiting for a session, the model's own stages,
  // and the whole request from its arrival to its answer.
  enum Stage { kQueue, kPreprocess, kVision, kPrefill, kDecode, kModel, kRequest, kStageCount };

  void count_response(int status);
  void count_connection_cut();
  void observe(Stage stage, double seconds);
  // One model run: its stage timings and token counts.
  void observe_run(const Timings& timings);

  // The text of GET /metrics; the gauges are read by the caller at the moment of the scrape.
  std::string prometheus_text(int waiting, int running, int parallel, double uptime_seconds) const;

 private:
  // Upper bounds in seconds: a demo-model request takes milliseconds, a 4B model's seconds.
  static constexpr std::array<double, 14> kBuckets = {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1,
                                                      0.25,  0.5,    1,     2.5,  5,     10,  30};
  struct Histogram {
    std::array<uint64_t, kBuckets.size()> counts{};  // observations <= each bound (not cumulative)
    uint64_t count = 0;
    double sum = 0;
  };

  mutable std::mutex mutex_;
  std::map<int, uint64_t> responses_by_status_;
  std::array<Histogram, kStageCount> histograms_{};
  uint64_t model_runs_ = 0;
  uint64_t prompt_tokens_ = 0;
  uint64_t generated_tokens_ = 0;
  uint64_t connections_cut_ = 0;
};

}  // namespace taihri::app
