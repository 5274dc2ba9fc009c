#include "taihri/evaluation.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "runtime/taihri/json_io.h"
#include "taihri/error.h"
#include "taihri/keypoints.h"

namespace taihri {

const std::vector<JointSet>& body_part_sets() {
  static const std::vector<JointSet> sets = {
      {"Upper", {16, 17, 18, 19}},
      {"Lower", {1, 2, 4, 5}},
      {"L-Upper", {16, 18, 20}},
      {"R-Upper", {17, 19, 21}},
  };
  return sets;
}

void validate_reward_options(const RewardOptions& o) {
  for (auto [name, value] : {std::pair{"delta", o.delta}, std::pair{"tau", o.tau},
                             std::pair{"kappa", o.kappa}}) {
    if (!std::isfinite(value) || value <= 0) {
      throw Error(std::string("reward ") + name + " must be finite and positive");
    }
  }
  if (!(o.lambda >= 0 && o.lambda <= 1)) throw Error("reward lambda must be in [0, 1]");
}

double huber(double d, double delta) {
  return d <= delta ? d * d / 2 : delta * (d - delta / 2);
}

double rft_reward(std::span<const double> errors, const RewardOptions& o) {
  if (errors.empty()) return 0;
  double loss = 0;
  double hits = 0;
  for (double d : errors) {
    loss += huber(d, o.delta);
    hits += d < o.kappa ? 1 : 0;
  }
  const double n = static_cast<double>(errors.size());
  return o.lambda * std::exp(-(loss / n) / o.tau) + (1 - o.lambda) * hits / n;
}

namespace {

// Calls `fn(line_number, object)` for each non-blank line of a JSON-lines file.
template <typename Fn>
void for_each_json_line(const std::string& path, Fn fn) {
  auto visit = [&fn](const std::string& where, const nlohmann::json& doc) {
    if (!doc.is_object()) throw Error(where + ": not a JSON object");
    if (!doc.contains("image") || !doc["image"].is_string()) {
      throw Error(where + ": no \"image\" string");
    }
    fn(where, doc);
  };
  const std::string text = json_io::read_text_file(path);
  // One indented object, as `taihri run --json` writes for a single image, is one record.
  const nlohmann::json whole = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (whole.is_object()) return visit(path, whole);
  std::istringstream lines(text);
  std::string line;
  int number = 0;
  while (std::getline(lines, line)) {
    ++number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string where = path + ":" + std::to_string(number);
    visit(where, json_io::parse(line, where));
  }
}

int joint_of(const std::string& name, const std::string& where) {
  try {
    return joint_index(name);
  } catch (const Error& e) {
    throw Error(where + ": " + e.what());
  }
}

template <size_t N>
std::map<int, std::array<double, N>> required_points(const nlohmann::json& object,
                                                     const std::string& where) {
  std::map<int, std::array<double, N>> points;
  for (const auto& [name, value] : object.items()) {
    points[joint_of(name, where)] = json_io::point<N>(value, where + ": " + name);
  }
  return points;
}

template <size_t N>
std::map<int, std::optional<std::array<double, N>>> optional_points(const nlohmann::json& object,
                                                                    const std::string& where) {
  std::map<int, std::optional<std::array<double, N>>> points;
  for (const auto& [name, value] : object.items()) {
    const int joint = joint_of(name, where);
    if (value.is_null()) points[joint] = std::nullopt;
    else points[joint] = json_io::point<N>(value, where + ": " + name);
  }
  return points;
}

template <size_t N>
double distance(const std::array<double, N>& a, const std::array<double, N>& b) {
  double sum = 0;
  for (size_t i = 0; i < N; ++i) sum += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(sum);
}

// One matched joint's prediction as the calibration sees it.
struct CalibrationSample {
  double error_mm = 0;
  std::optional<PredictedConfidence> confidence;
  Point3 axis_error{};  // |predicted - true| per axis, metres
};

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Calibration calibrate(std::span<const CalibrationSample> samples) {
  Calibration c;
  std::vector<double> spread, error;
  std::array<int64_t, 3> covered{};
  double in_sum = 0, out_sum = 0;
  for (const CalibrationSample& s : samples) {
    if (!s.confidence) continue;
    if (s.confidence->in_frame) {
      ++c.in_frame;
      in_sum += s.error_mm;
    } else {
      ++c.out_of_frame;
      out_sum += s.error_mm;
    }
    if (!s.confidence->std_m) continue;
    const Point3& std_m = *s.confidence->std_m;
    ++c.joints;
    spread.push_back(std::sqrt(std_m[0] * std_m[0] + std_m[1] * std_m[1] + std_m[2] * std_m[2]));
    error.push_back(s.error_mm);
    for (size_t a = 0; a < 3; ++a) covered[a] += s.axis_error[a] <= 2 * std_m[a];
  }
  c.spearman_3d = spearman(spread, error);
  for (size_t a = 0; a < 3; ++a) c.coverage_2std[a] = c.joints ? double(covered[a]) / c.joints : kNaN;
  c.mpjpe_in_frame_mm = c.in_frame ? in_sum / c.in_frame : kNaN;
  c.mpjpe_out_of_frame_mm = c.out_of_frame ? out_sum / c.out_of_frame : kNaN;
  return c;
}

std::vector<double> ranks(std::span<const double> v) {
  std::vector<size_t> order(v.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return v[a] < v[b]; });
  std::vector<double> rank(v.size());
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    while (j + 1 < order.size() && v[order[j + 1]] == v[order[i]]) ++j;
    for (size_t k = i; k <= j; ++k) rank[order[k]] = (double(i) + double(j)) / 2 + 1;
    i = j + 1;
  }
  return rank;
}

struct Accumulator {
  SetMetrics metrics;
  double error_sum_mm = 0;
  int64_t within = 0;
  std::vector<CalibrationSample> calibration;

  void add_missing() {
    ++metrics.evaluated;
    ++metrics.missing;
  }
  void add(double error_mm, double threshold_mm) {
    ++metrics.evaluated;
    ++metrics.matched;
    error_sum_mm += error_mm;
    within += error_mm < threshold_mm ? 1 : 0;
  }
  SetMetrics finish() {
    metrics.calibration = calibrate(calibration);
    metrics.mpjpe_mm = metrics.matched ? error_sum_mm / metrics.matched : kNaN;
    metrics.pck = metrics.evaluated ? double(within) / metrics.evaluated : kNaN;
    return metrics;
  }
};

}  // namespace

double spearman(std::span<const double> a, std::span<const double> b) {
  if (a.size() != b.size() || a.size() < 2) return kNaN;
  const std::vector<double> ra = ranks(a), rb = ranks(b);
  const double mean = (double(a.size()) + 1) / 2;
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    sab += (ra[i] - mean) * (rb[i] - mean);
    saa += (ra[i] - mean) * (ra[i] - mean);
    sbb += (rb[i] - mean) * (rb[i] - mean);
  }
  if (saa == 0 || sbb == 0) return kNaN;
  return sab / std::sqrt(saa * sbb);
}

std::vector<GroundTruthSample> read_ground_truth_jsonl(const std::string& path) {
  std::vector<GroundTruthSample> samples;
  for_each_json_line(path, [&](const std::string& where, const nlohmann::json& doc) {
    GroundTruthSample s;
    s.image = doc["image"].get<std::string>();
    if (!doc.contains("joints_3d") || !doc["joints_3d"].is_object()) {
      throw Error(where + ": no \"joints_3d\" object");
    }
    s.joints_3d = required_points<3>(doc["joints_3d"], where);
    if (doc.contains("joints_2d")) {
      if (!doc["joints_2d"].is_object()) throw Error(where + ": \"joints_2d\" is not an object");
      s.joints_2d = required_points<2>(doc["joints_2d"], where);
    }
    samples.push_back(std::move(s));
  });
  return samples;
}

std::vector<PredictionSample> read_predictions_jsonl(const std::string& path) {
  std::vector<PredictionSample> samples;
  for_each_json_line(path, [&](const std::string& where, const nlohmann::json& doc) {
    PredictionSample s;
    s.image = doc["image"].get<std::string>();
    if (doc.contains("error")) {
      if (!doc["error"].is_string()) throw Error(where + ": \"error\" is not a string");
      s.error = doc["error"].get<std::string>();
      samples.push_back(std::move(s));
      return;
    }
    if (!doc.contains("keypoints_3d") || !doc["keypoints_3d"].is_object()) {
      throw Error(where + ": no \"keypoints_3d\" object (is this a taihri result?)");
    }
    s.joints_3d = optional_points<3>(doc["keypoints_3d"], where);
    if (doc.contains("keypoints_2d") && doc["keypoints_2d"].is_object()) {
      s.joints_2d = optional_points<2>(doc["keypoints_2d"], where);
    }
    if (doc.contains("confidence") && doc["confidence"].is_object()) {
      for (const auto& [name, value] : doc["confidence"].items()) {
        if (!value.is_object()) continue;
        const std::string at = where + ": confidence of " + name;
        PredictedConfidence c;
        if (value.contains("std_m") && !value["std_m"].is_null()) c.std_m = json_io::point<3>(value["std_m"], at);
        if (!value.contains("in_frame") || !value["in_frame"].is_boolean()) throw Error(at + ": no in_frame flag");
        c.in_frame = value["in_frame"].get<bool>();
        s.confidence[joint_of(name, where)] = c;
      }
    }
    samples.push_back(std::move(s));
  });
  return samples;
}

namespace {

// The path an image string names, from the current folder; as written when the file system
// cannot say (a name too long, say), so pairing never fails on a path alone.
std::string resolved_path(const std::string& image) {
  std::error_code error;
  const std::filesystem::path absolute = std::filesystem::absolute(image, error);
  if (error) return std::filesystem::path(image).lexically_normal().string();
  const std::filesystem::path canonical = std::filesystem::weakly_canonical(absolute, error);
  return (error ? absolute.lexically_normal() : canonical).string();
}

// For each ground truth, its prediction or nullptr; counts the pairs made by file name, the
// names too ambiguous to pair and the predictions left over in `report`.
std::vector<const PredictionSample*> pair_by_image(std::span<const GroundTruthSample> ground_truth,
                                                   std::span<const PredictionSample> predictions,
                                                   EvalReport& report) {
  std::map<std::string, size_t> by_path;
  std::map<std::string, std::vector<size_t>> pred_by_name;
  for (size_t p = 0; p < predictions.size(); ++p) {
    const std::string& image = predictions[p].image;
    const auto [at, added] = by_path.emplace(resolved_path(image), p);
    if (!added) {
      const std::string& other = predictions[at->second].image;
      throw Error("image '" + image + "' is predicted twice" +
                  (other == image ? "" : " (as '" + other + "' too)"));
    }
    pred_by_name[std::filesystem::path(image).filename().string()].push_back(p);
  }
  std::map<std::string, size_t> gt_by_path;
  std::map<std::string, size_t> gt_name_count;
  std::vector<const PredictionSample*> paired(ground_truth.size(), nullptr);
  std::vector<bool> used(predictions.size(), false);
  for (size_t g = 0; g < ground_truth.size(); ++g) {
    const std::string& image = ground_truth[g].image;
    const std::string path = resolved_path(image);
    const auto [at, added] = gt_by_path.emplace(path, g);
    if (!added) {
      const std::string& other = ground_truth[at->second].image;
      throw Error("image '" + image + "' has two ground-truth lines" +
                  (other == image ? "" : " (as '" + other + "' too)"));
    }
    ++gt_name_count[std::filesystem::path(image).filename().string()];
    if (auto p = by_path.find(path); p != by_path.end()) {
      paired[g] = &predictions[p->second];
      used[p->second] = true;
    }
  }
  std::set<std::string> ambiguous;
  for (size_t g = 0; g < ground_truth.size(); ++g) {
    if (paired[g]) continue;
    const std::string name = std::filesystem::path(ground_truth[g].image).filename().string();
    const auto named = pred_by_name.find(name);
    if (name.empty() || named == pred_by_name.end()) continue;
    const std::vector<size_t>& candidates = named->second;
    if (std::all_of(candidates.begin(), candidates.end(), [&](size_t p) { return used[p]; })) continue;
    // A name held by several images on either side says folders tell them apart here.
    if (gt_name_count[name] == 1 && candidates.size() == 1) {
      paired[g] = &predictions[candidates.front()];
      used[candidates.front()] = true;
      ++report.matched_by_file_name;
    } else {
      ambiguous.insert(name);
    }
  }
  report.ambiguous_file_names.assign(ambiguous.begin(), ambiguous.end());
  report.predictions_without_ground_truth = std::count(used.begin(), used.end(), false);
  return paired;
}

}  // namespace

EvalReport evaluate(std::span<const GroundTruthSample> ground_truth,
                    std::span<const PredictionSample> predictions, const EvalOptions& options) {
  validate_reward_options(options.reward_3d);
  validate_reward_options(options.reward_2d);
  if (!std::isfinite(options.pck_mm) || options.pck_mm <= 0) {
    throw Error("the PCK threshold must be a positive number of millimetres");
  }
  EvalReport report;
  const std::vector<const PredictionSample*> paired = pair_by_image(ground_truth, predictions, report);
  const std::vector<JointSet>& sets = body_part_sets();
  Accumulator overall;
  std::vector<Accumulator> per_set(sets.size());
  double reward_3d_sum = 0, reward_2d_sum = 0, error_2d_sum = 0;
  int64_t pairs_2d = 0;
  for (size_t i = 0; i < ground_truth.size(); ++i) {
    const GroundTruthSample& gt = ground_truth[i];
    const PredictionSample* pred = paired[i];
    if (pred && pred->error) {
      ++report.failed_images;
      pred = nullptr;
    } else if (pred) {
      ++report.samples;
    } else {
      ++report.images_without_prediction;
    }
    std::vector<int> joints = options.joints;
    if (joints.empty() && pred) {
      for (const auto& [joint, value] : pred->joints_3d) joints.push_back(joint);
    }
    std::vector<double> errors_3d, errors_2d;
    for (int joint : joints) {
      auto g = gt.joints_3d.find(joint);
      if (g == gt.joints_3d.end()) {
        ++report.joints_without_ground_truth;
        continue;
      }
      std::optional<Point3> p;
      if (pred) {
        if (auto it = pred->joints_3d.find(joint); it != pred->joints_3d.end()) p = it->second;
      }
      std::optional<double> error_mm;
      CalibrationSample calibration;
      if (p) {
        errors_3d.push_back(distance(*p, g->second));
        error_mm = errors_3d.back() * 1000.0;
        calibration.error_mm = *error_mm;
        for (size_t a = 0; a < 3; ++a) calibration.axis_error[a] = std::abs((*p)[a] - g->second[a]);
        if (auto c = pred->confidence.find(joint); c != pred->confidence.end()) calibration.confidence = c->second;
      }
      const auto add = [&](Accumulator& acc) {
        if (error_mm) {
          acc.add(*error_mm, options.pck_mm);
          acc.calibration.push_back(calibration);
        } else {
          acc.add_missing();
        }
      };
      add(overall);
      for (size_t s = 0; s < sets.size(); ++s) {
        for (int member : sets[s].joints) {
          if (member == joint) add(per_set[s]);
        }
      }
      if (pred && !gt.joints_2d.empty()) {
        auto g2 = gt.joints_2d.find(joint);
        auto p2 = pred->joints_2d.find(joint);
        if (g2 != gt.joints_2d.end() && p2 != pred->joints_2d.end() && p2->second) {
          errors_2d.push_back(distance(*p2->second, g2->second));
          error_2d_sum += errors_2d.back();
          ++pairs_2d;
        }
      }
    }
    if (pred) reward_3d_sum += rft_reward(errors_3d, options.reward_3d);
    if (pred && !gt.joints_2d.empty()) {
      ++report.samples_2d;
      reward_2d_sum += rft_reward(errors_2d, options.reward_2d);
    }
  }
  overall.metrics.name = "all";
  report.overall = overall.finish();
  for (size_t s = 0; s < sets.size(); ++s) {
    per_set[s].metrics.name = std::string(sets[s].name);
    report.sets.push_back(per_set[s].finish());
  }
  report.mean_reward_3d = report.samples ? reward_3d_sum / report.samples : kNaN;
  report.mpjpe_2d_px = pairs_2d ? error_2d_sum / pairs_2d : kNaN;
  report.mean_reward_2d = report.samples_2d ? reward_2d_sum / report.samples_2d : kNaN;
  return report;
}

namespace {

nlohmann::ordered_json number_or_null(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}

nlohmann::ordered_json set_json(const SetMetrics& m) {
  nlohmann::ordered_json out = {{"mpjpe_mm", number_or_null(m.mpjpe_mm)}, {"pck", number_or_null(m.pck)},
                                {"evaluated", m.evaluated},                {"matched", m.matched},
                                {"missing", m.missing}};
  const Calibration& c = m.calibration;
  if (c.in_frame + c.out_of_frame > 0) {
    out["calibration"] = {
        {"joints", c.joints},
        {"spearman_3d", number_or_null(c.spearman_3d)},
        {"coverage_2std", {number_or_null(c.coverage_2std[0]), number_or_null(c.coverage_2std[1]),
                           number_or_null(c.coverage_2std[2])}},
        {"in_frame", {{"matched", c.in_frame}, {"mpjpe_mm", number_or_null(c.mpjpe_in_frame_mm)}}},
        {"out_of_frame", {{"matched", c.out_of_frame}, {"mpjpe_mm", number_or_null(c.mpjpe_out_of_frame_mm)}}}};
  }
  return out;
}

nlohmann::ordered_json reward_json(const RewardOptions& o) {
  return {{"delta", o.delta}, {"tau", o.tau}, {"lambda", o.lambda}, {"kappa", o.kappa}};
}

}  // namespace

std::string eval_report_json(const EvalReport& r, const EvalOptions& options) {
  nlohmann::ordered_json out;
  out["samples"] = r.samples;
  out["failed_images"] = r.failed_images;
  out["matched_by_file_name"] = r.matched_by_file_name;
  out["images_without_prediction"] = r.images_without_prediction;
  out["predictions_without_ground_truth"] = r.predictions_without_ground_truth;
  out["joints_without_ground_truth"] = r.joints_without_ground_truth;
  out["pck_mm"] = options.pck_mm;
  out["overall"] = set_json(r.overall);
  nlohmann::ordered_json sets = nlohmann::ordered_json::object();
  for (const SetMetrics& m : r.sets) sets[m.name] = set_json(m);
  out["body_parts"] = std::move(sets);
  out["reward_3d"] = {{"mean", number_or_null(r.mean_reward_3d)},
                      {"options_m", reward_json(options.reward_3d)}};
  out["samples_2d"] = r.samples_2d;
  out["mpjpe_2d_px"] = number_or_null(r.mpjpe_2d_px);
  out["reward_2d"] = {{"mean", number_or_null(r.mean_reward_2d)},
                      {"options_px", reward_json(options.reward_2d)}};
  return out.dump(2);
}

}  // namespace taihri
