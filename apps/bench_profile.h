// The stage tables of `taihri bench --profile`: kernels/profile.h's totals of one vision encode
// or one prefill, with each stage's share of the wall time, its operations and their rate
// against the peak measured in the same run.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace taihri::app {

// The profile's stages (longest first) and parts as JSON. `wall_ms`: the profiled run's time;
// `peak_gops`: the peak of the same threads.
nlohmann::ordered_json stage_profile(double wall_ms, double peak_gops);
// That JSON as a table on stdout.
void print_stage_profile(const std::string& title, const nlohmann::ordered_json& profile);

// Operations counted by the stages since the profile was reset.
double profiled_ops();

}  // namespace taihri::app
