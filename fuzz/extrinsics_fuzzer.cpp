// The camera-to-base extrinsics JSON of `taihri run --extrinsics`: either a clear error or a
// transform that passed the rigidity checks.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "taihri/error.h"
#include "taihri/robot_frame.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const taihri::RigidTransform transform =
        taihri::parse_extrinsics(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.json");
    taihri::validate_rigid(transform);
  } catch (const taihri::Error&) {
  }
  return 0;
}
