// How much to trust each joint of an answer: the model's distribution over the 1,000 bins of every
// coordinate it wrote (kept by the constrained decoder, docs/grammar.md "Bin distributions"), the
// spread and mass they imply in pixels and metres, and the flags a controller checks before it
// acts on a joint (docs/json-schema.md, "confidence").
#pragma once

#include <array>
#include <optional>
#include <span>
#include <vector>

namespace taihri {

struct InputGeometry;      // include/taihri/geometry.h
struct InteractionVolume;  // include/taihri/geometry.h
struct KeypointResult;     // include/taihri/keypoints.h
struct ParsedAnswer;       // include/taihri/keypoints.h

// One written coordinate's distribution over bins 0..999 at the step that chose it.
struct BinDistribution {
  int chosen = 0;                  // the bin the answer wrote
  // Whole-bin vocabularies: the softmax over the allowed bin tokens, exact. Digit-spelled bins:
  // the leading digit's distribution times the conditionals along the chosen path (no extra
  // passes), an approximation (docs/grammar.md).
  bool exact = true;
  std::vector<float> probability;  // kBinCount entries, summing to one
};

// The distributions of one joint's entries, where the answer has them.
struct JointDistributions {
  std::optional<std::array<BinDistribution, 2>> bins_2d;  // u, v
  std::optional<std::array<BinDistribution, 3>> bins_3d;  // x, y, z
};

inline constexpr int kMassRadius = 5;  // mass_5: bins within +-5 of the chosen one

// One joint's confidence. The flags follow from the written bins alone (any answer, `taihri
// parse` too); the spreads and mass need the distributions (constrained decoding).
struct JointConfidence {
  bool at_border = false;  // a written bin (2D or 3D) is 0 or 999: it may lie beyond the image or volume
  // The 2D point lies inside the original image off the border bins, and the 3D point projects
  // inside it through the intrinsics: bins cannot place a point outside the model input, so a
  // cut-off joint is written at a border bin or shows only in 3D.
  bool in_frame = false;
  bool has_distributions = false;  // false: std_px, std_m and mass_5 are unknown (0)
  std::array<double, 2> std_px{};  // standard deviation of u, v in original-image pixels
  std::array<double, 3> std_m{};   // of x, y, z in metres
  double mass_5 = 0;  // the smallest, over the written coordinates, probability within +-5 bins
};

// Mean, standard deviation (in bins) and the probability within `radius` bins of `chosen`.
double bin_mean(const BinDistribution& d);
double bin_std(const BinDistribution& d);
double mass_within(const BinDistribution& d, int radius);

// The distributions of an answer's written bins, in the order it wrote them (box, every 2D entry,
// then every 3D entry), matched to the result's joints (decode_answer of `answer`); nullopt when
// they are not the answer's bins, one for one.
std::optional<std::vector<JointDistributions>> distributions_of_joints(const ParsedAnswer& answer,
                                                                       const KeypointResult& result,
                                                                       std::span<const BinDistribution> written);

// Fills the spreads and mass of result.confidence from `distributions` (one per joint, in the
// result's order). Throws taihri::Error when the counts differ.
void apply_distributions(KeypointResult& result, std::span<const JointDistributions> distributions,
                         const InputGeometry& geometry, const InteractionVolume& volume);

// `taihri run --min-confidence P`: every visible joint with distributions and mass_5 below P is
// reported missing (its 2D and 3D entries not visible, its confidence kept) with a
// "<joint>: low_confidence: ..." problem. Throws taihri::Error unless 0 <= P <= 1.
void apply_min_confidence(KeypointResult& result, double min_mass);

}  // namespace taihri
