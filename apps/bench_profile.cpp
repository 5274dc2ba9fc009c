#include "apps/bench_profile.h"

#include <algorithm>
#include <cstdio>

#include "kernels/profile.h"

namespace taihri::app {

double profiled_ops() {
  double ops = 0;
  for (const profile::Stage& s : profile::stages()) ops += s.ops;
  return ops;
}

nlohmann::ordered_json stage_profile(double wall_ms, double peak_gops) {
  std::vector<profile::Stage> stages = profile::stages();
  std::stable_sort(stages.begin(), stages.end(),
                   [](const profile::Stage& a, const profile::Stage& b) { return a.seconds > b.seconds; });
  double staged_ms = 0;
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  for (const profile::Stage& s : stages) {
    const double ms = s.seconds * 1e3;
    const double gops = s.seconds > 0 ? s.ops * 1e-9 / s.seconds : 0;
    staged_ms += ms;
    nlohmann::ordered_json row;
    row["stage"] = s.name;
    row["calls"] = s.calls;
    row["ms"] = ms;
    row["share"] = ms / wall_ms;
    row["gop"] = s.ops * 1e-9;
    row["gops"] = gops;
    row["peak_share"] = peak_gops > 0 ? gops / peak_gops : 0;
    // The average number of threads working during the stage's wall time, of `threads`.
    row["busy_threads"] = s.seconds > 0 ? s.busy_seconds / s.seconds : 0;
    row["threads"] = s.threads;
    rows.push_back(row);
  }
  nlohmann::ordered_json out;
  out["wall_ms"] = wall_ms;
  out["gop"] = profiled_ops() * 1e-9;
  out["peak_gops"] = peak_gops;
  out["outside_stages_ms"] = wall_ms - staged_ms;
  out["stages"] = rows;
  const std::vector<profile::Part> parts = profile::parts();
  double thread_seconds = 0;
  for (const profile::Part& p : parts) thread_seconds += p.thread_seconds;
  nlohmann::ordered_json part_rows = nlohmann::ordered_json::array();
  for (const profile::Part& p : parts) {
    nlohmann::ordered_json row;
    row["part"] = p.name;
    row["thread_ms"] = p.thread_seconds * 1e3;
    row["share"] = p.thread_seconds / thread_seconds;
    part_rows.push_back(row);
  }
  if (!parts.empty()) out["attention_parts"] = part_rows;
  return out;
}

void print_stage_profile(const std::string& title, const nlohmann::ordered_json& profile) {
  const double wall_ms = profile["wall_ms"].get<double>();
  std::printf("\n%s, profiled run: %.1f ms, %.1f GOP, peak %.0f GOP/s\n\n", title.c_str(), wall_ms,
              profile["gop"].get<double>(), profile["peak_gops"].get<double>());
  std::printf("| %-36s | %6s | %9s | %6s | %8s | %8s | %6s | %9s |\n", "stage", "calls", "ms", "share", "GOP",
              "GOP/s", "peak", "threads");
  std::printf("| %-36s | %6s | %9s | %6s | %8s | %8s | %6s | %9s |\n", "------------------------------------",
              "-----:", "--------:", "-----:", "-------:", "-------:", "-----:", "--------:");
  for (const auto& row : profile["stages"]) {
    std::printf("| %-36s | %6lld | %9.1f | %5.1f%% | %8.1f | %8.0f | %5.0f%% | %4.2f of %d |\n",
                row["stage"].get<std::string>().c_str(), (long long)row["calls"].get<int64_t>(),
                row["ms"].get<double>(), 100 * row["share"].get<double>(), row["gop"].get<double>(),
                row["gops"].get<double>(), 100 * row["peak_share"].get<double>(), row["busy_threads"].get<double>(),
                row["threads"].get<int>());
  }
  const double outside = profile["outside_stages_ms"].get<double>();
  std::printf("| %-36s | %6s | %9.1f | %5.1f%% | %8s | %8s | %6s | %9s |\n", "(outside the stages)", "", outside,
              100 * outside / wall_ms, "", "", "", "");
  if (profile.contains("attention_parts")) {
    std::printf("\nattention, its parts' share of the threads' time in it:\n");
    for (const auto& row : profile["attention_parts"]) {
      std::printf("  %-44s %9.1f thread-ms  %5.1f%%\n", row["part"].get<std::string>().c_str(),
                  row["thread_ms"].get<double>(), 100 * row["share"].get<double>());
    }
  }
}

}  // namespace taihri::app
