#include "taihri/confidence.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "taihri/error.h"
#include "taihri/geometry.h"
#include "taihri/keypoints.h"

namespace taihri {

namespace {

void check_distribution(const BinDistribution& d) {
  if (d.probability.size() != size_t(kBinCount)) throw Error("a bin distribution needs 1,000 entries");
}

}  // namespace

double bin_mean(const BinDistribution& d) {
  check_distribution(d);
  double mean = 0;
  for (int b = 0; b < kBinCount; ++b) mean += double(d.probability[size_t(b)]) * b;
  return mean;
}

double bin_std(const BinDistribution& d) {
  const double mean = bin_mean(d);
  double variance = 0;
  for (int b = 0; b < kBinCount; ++b) variance += double(d.probability[size_t(b)]) * (b - mean) * (b - mean);
  return std::sqrt(variance);
}

double mass_within(const BinDistribution& d, int radius) {
  check_distribution(d);
  double mass = 0;
  for (int b = std::max(0, d.chosen - radius); b <= std::min(kBinCount - 1, d.chosen + radius); ++b) {
    mass += d.probability[size_t(b)];
  }
  return std::min(mass, 1.0);
}

std::optional<std::vector<JointDistributions>> distributions_of_joints(const ParsedAnswer& answer,
                                                                       const KeypointResult& result,
                                                                       std::span<const BinDistribution> written) {
  size_t next = 0;
  bool matches = true;
  // The canonical answer writes the box, every 2D entry, then every 3D entry in the same order.
  const auto take = [&](int bin) -> const BinDistribution& {
    static const BinDistribution none;
    if (next >= written.size() || written[next].chosen != bin) {
      matches = false;
      return none;
    }
    return written[next++];
  };
  if (answer.box_bins) {
    for (int bin : *answer.box_bins) take(bin);
  }
  std::map<int, JointDistributions> by_joint;
  for (const ParsedJoint& j : answer.joints) {
    if (!j.bins_2d) continue;
    const auto& b = *j.bins_2d;
    by_joint[j.joint].bins_2d = std::array<BinDistribution, 2>{take(b[0]), take(b[1])};
  }
  for (const ParsedJoint& j : answer.joints) {
    if (!j.bins_3d) continue;
    const auto& b = *j.bins_3d;
    by_joint[j.joint].bins_3d = std::array<BinDistribution, 3>{take(b[0]), take(b[1]), take(b[2])};
  }
  if (!matches || next != written.size()) return std::nullopt;
  std::vector<JointDistributions> out;
  for (const Keypoint2D& k : result.keypoints_2d) {
    auto it = by_joint.find(joint_index(k.name));
    out.push_back(it == by_joint.end() ? JointDistributions{} : it->second);
  }
  return out;
}

void apply_distributions(KeypointResult& result, std::span<const JointDistributions> distributions,
                         const InputGeometry& geometry, const InteractionVolume& volume) {
  if (distributions.size() != result.confidence.size()) {
    throw Error("apply_distributions: " + std::to_string(distributions.size()) + " joints of distributions for " +
                std::to_string(result.confidence.size()) + " joints");
  }
  // One bin is 1/999 of the model input's side (pixels, then the axis's scale back to the
  // original image) or of the volume's extent.
  const std::array<double, 2> px_per_bin = {geometry.crop.width / double(kBinCount - 1) / geometry.scale_x,
                                            geometry.crop.height / double(kBinCount - 1) / geometry.scale_y};
  const std::array<double, 3> m_per_bin = {(volume.x_max - volume.x_min) / (kBinCount - 1),
                                           (volume.y_max - volume.y_min) / (kBinCount - 1),
                                           (volume.z_max - volume.z_min) / (kBinCount - 1)};
  for (size_t i = 0; i < distributions.size(); ++i) {
    const JointDistributions& d = distributions[i];
    JointConfidence& c = result.confidence[i];
    c.has_distributions = d.bins_2d || d.bins_3d;
    c.mass_5 = 1;
    if (d.bins_2d) {
      for (size_t a = 0; a < 2; ++a) {
        c.std_px[a] = bin_std((*d.bins_2d)[a]) * px_per_bin[a];
        c.mass_5 = std::min(c.mass_5, mass_within((*d.bins_2d)[a], kMassRadius));
      }
    }
    if (d.bins_3d) {
      for (size_t a = 0; a < 3; ++a) {
        c.std_m[a] = bin_std((*d.bins_3d)[a]) * m_per_bin[a];
        c.mass_5 = std::min(c.mass_5, mass_within((*d.bins_3d)[a], kMassRadius));
      }
    }
    if (!c.has_distributions) c.mass_5 = 0;
  }
}

void apply_min_confidence(KeypointResult& result, double min_mass) {
  if (!(min_mass >= 0 && min_mass <= 1)) throw Error("the minimum confidence must be within 0..1");
  for (size_t i = 0; i < result.confidence.size(); ++i) {
    const JointConfidence& c = result.confidence[i];
    Keypoint2D& k2 = result.keypoints_2d[i];
    Keypoint3D& k3 = result.keypoints_3d[i];
    if (!c.has_distributions || c.mass_5 >= min_mass || !(k2.visible || k3.visible)) continue;
    char detail[96];
    std::snprintf(detail, sizeof detail, ": mass_5 %.3f below %.3f; reported missing", c.mass_5, min_mass);
    result.problems.push_back({"low_confidence", k2.name + detail, k2.name});
    k2 = Keypoint2D{k2.name};
    k3 = Keypoint3D{k3.name};
  }
}

}  // namespace taihri
