#include "apps/serve/metrics.h"

#include <cstdio>

namespace taihri::app {

namespace {

constexpr std::array<const char*, ServerMetrics::kStageCount> kStageNames = {
    "queue", "preprocess", "vision", "prefill", "decode", "model", "request"};

std::string number(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.9g", v);
  return text;
}

void header(std::string& out, const char* name, const char* type, const char* help) {
  out += std::string("# HELP ") + name + " " + help + "\n# TYPE " + name + " " + type + "\n";
}

}  // namespace

void ServerMetrics::count_response(int status) {
  std::lock_guard lock(mutex_);
  ++responses_by_status_[status];
}

void ServerMetrics::count_connection_cut() {
  std::lock_guard lock(mutex_);
  ++connections_cut_;
}

void ServerMetrics::observe(Stage stage, double seconds) {
  std::lock_guard lock(mutex_);
  Histogram& h = histograms_[stage];
  for (size_t i = 0; i < kBuckets.size(); ++i) {
    if (seconds <= kBuckets[i]) {
      ++h.counts[i];
      break;
    }
  }
  ++h.count;
  h.sum += seconds;
}

void ServerMetrics::observe_run(const Timings& t) {
  observe(kPreprocess, t.preprocess_ms / 1000);
  observe(kVision, t.vision_ms / 1000);
  observe(kPrefill, t.prefill_ms / 1000);
  observe(kDecode, t.decode_ms / 1000);
  observe(kModel, t.total_ms / 1000);
  std::lock_guard lock(mutex_);
  ++model_runs_;
  prompt_tokens_ += uint64_t(t.prompt_tokens);
  generated_tokens_ += uint64_t(t.generated_tokens);
}

std::string ServerMetrics::prometheus_text(int waiting, int running, int parallel, double uptime_seconds) const {
  std::lock_guard lock(mutex_);
  std::string out;
  header(out, "taihri_requests_total", "counter", "Requests answered, by HTTP status.");
  for (const auto& [status, count] : responses_by_status_) {
    out += "taihri_requests_total{status=\"" + std::to_string(status) + "\"} " + std::to_string(count) + "\n";
  }
  header(out, "taihri_request_seconds", "histogram",
         "Latency by stage: queue wait, the model's stages, and the whole request.");
  for (int s = 0; s < kStageCount; ++s) {
    const Histogram& h = histograms_[size_t(s)];
    const std::string label = std::string("stage=\"") + kStageNames[size_t(s)] + "\"";
    uint64_t cumulative = 0;
    for (size_t i = 0; i < kBuckets.size(); ++i) {
      cumulative += h.counts[i];
      out += "taihri_request_seconds_bucket{" + label + ",le=\"" + number(kBuckets[i]) + "\"} " +
             std::to_string(cumulative) + "\n";
    }
    out += "taihri_request_seconds_bucket{" + label + ",le=\"+Inf\"} " + std::to_string(h.count) + "\n";
    out += "taihri_request_seconds_sum{" + label + "} " + number(h.sum) + "\n";
    out += "taihri_request_seconds_count{" + label + "} " + std::to_string(h.count) + "\n";
  }
  header(out, "taihri_model_runs_total", "counter", "Requests that ran the model.");
  out += "taihri_model_runs_total " + std::to_string(model_runs_) + "\n";
  header(out, "taihri_prompt_tokens_total", "counter", "Prompt tokens (image tokens included) prefilled.");
  out += "taihri_prompt_tokens_total " + std::to_string(prompt_tokens_) + "\n";
  header(out, "taihri_generated_tokens_total", "counter", "Tokens generated.");
  out += "taihri_generated_tokens_total " + std::to_string(generated_tokens_) + "\n";
  header(out, "taihri_connections_cut_total", "counter", "Connections closed because the request did not arrive in time.");
  out += "taihri_connections_cut_total " + std::to_string(connections_cut_) + "\n";
  header(out, "taihri_queue_depth", "gauge", "Requests admitted and waiting for a session.");
  out += "taihri_queue_depth " + std::to_string(waiting) + "\n";
  header(out, "taihri_running", "gauge", "Requests running the model.");
  out += "taihri_running " + std::to_string(running) + "\n";
  header(out, "taihri_parallel", "gauge", "Sessions (--parallel).");
  out += "taihri_parallel " + std::to_string(parallel) + "\n";
  header(out, "taihri_uptime_seconds", "gauge", "Seconds since the server was ready.");
  out += "taihri_uptime_seconds " + number(uptime_seconds) + "\n";
  return out;
}

}  // namespace taihri::app
