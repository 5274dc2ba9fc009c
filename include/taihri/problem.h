// One thing a controller should know about an answer (docs/json-schema.md, "problems"): a stable
// code to act on, a sentence for a person, and the joint it concerns.
#pragma once

#include <string>

namespace taihri {

struct Problem {
  std::string code;     // e.g. "missing_joint", "out_of_frame", "intrinsics_scaled"
  std::string message;  // says what happened, with the values involved
  std::string joint;    // the joint it concerns; empty: the whole answer or the camera
};

}  // namespace taihri
