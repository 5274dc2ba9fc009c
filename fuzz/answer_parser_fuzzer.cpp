// Model text (or `taihri parse --text`) through TAIHRI's answer parser and the geometry that turns
// bins into pixels and metres. The last bytes (FuzzedDataProvider takes numbers from the end)
// choose the image, the intrinsics, the crop and the requested joints, so the decoding sees odd
// geometries too; the rest is the answer.
#include <fuzzer/FuzzedDataProvider.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "taihri/error.h"
#include "taihri/geometry.h"
#include "taihri/keypoints.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  FuzzedDataProvider input(data, size);
  const int width = input.ConsumeIntegralInRange(1, 4096);
  const int height = input.ConsumeIntegralInRange(1, 4096);
  taihri::Intrinsics intrinsics;
  intrinsics.fx = input.ConsumeIntegralInRange(1, 5000);
  intrinsics.fy = input.ConsumeBool() ? intrinsics.fx : input.ConsumeIntegralInRange(1, 5000);
  intrinsics.cx = input.ConsumeIntegralInRange(-width, 2 * width);
  intrinsics.cy = input.ConsumeIntegralInRange(-height, 2 * height);
  taihri::GeometryOptions options;
  options.crop = input.ConsumeBool() ? input.ConsumeIntegralInRange(0, 2048) : 0;
  std::vector<int> requested;
  const uint32_t joint_bits = input.ConsumeIntegral<uint32_t>();
  for (int joint = 0; joint < int(taihri::kJointCount); ++joint) {
    if (joint_bits >> joint & 1) requested.push_back(joint);
  }
  const std::string text = input.ConsumeRemainingBytesAsString();

  const taihri::ParsedAnswer parsed = taihri::parse_answer(text);
  for (const taihri::ParsedJoint& joint : parsed.joints) {
    if (joint.joint < 0 || joint.joint >= int(taihri::kJointCount)) std::abort();
  }
  try {
    const taihri::InputGeometry geometry = taihri::plan_input_geometry(width, height, intrinsics, options);
    taihri::decode_text(text, geometry, taihri::InteractionVolume{}, requested);
  } catch (const taihri::Error&) {
  }
  return 0;
}
