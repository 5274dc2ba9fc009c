// Weights: f32 tensors are read in place, bf16 ones upcast exactly once; lookups check shapes.
#include "runtime/model/weights.h"

#include <gtest/gtest.h>

#include <cstring>

#include "kernels/ops.h"
#include "random_model.h"
#include "taihri/error.h"

namespace taihri {
namespace {

TEST(Weights, F32InPlaceAndBf16UpcastExactly) {
  const ModelConfig config = test::tiny_config();
  const ModelFile f32_file = test::random_model(config, 7, DType::F32);
  const ModelFile bf16_file = test::random_model(config, 7, DType::BF16);
  const Weights f32(f32_file), bf16(bf16_file);
  const TensorSpec spec = text_tensors(config.text).layers[1].up_proj.weight;
  const std::string& name = spec.name;
  const TensorInfo& info = f32_file.tensor(name);
  EXPECT_EQ(f32.get(name).data, reinterpret_cast<const float*>(f32_file.data(info)));
  const TensorInfo& raw = bf16_file.tensor(name);
  const F32Tensor& up = bf16.get(spec);
  ASSERT_EQ(up.numel(), raw.numel());
  for (int64_t i = 0; i < up.numel(); ++i) {
    uint16_t bits;
    std::memcpy(&bits, bf16_file.data(raw) + 2 * i, 2);
    ASSERT_EQ(up.data[i], kernels::bf16_to_f32(bits));
    // Same draws: the bf16 file holds the f32 file's values rounded to nearest even.
    ASSERT_EQ(kernels::f32_to_bf16(f32.get(name).data[i]), bits);
  }
  EXPECT_EQ(up.rows(), config.text.intermediate_size);
  EXPECT_EQ(f32.get("model.visual.patch_embed.proj.weight").cols(), 3 * 2 * 16 * 16);
  TensorSpec wrong_shape = spec;
  wrong_shape.shape = {1, 2};
  EXPECT_THROW(f32.get(wrong_shape), Error);
  EXPECT_THROW(f32.get("model.language_model.layers.9.mlp.up_proj.weight"), Error);
  EXPECT_EQ(f32.find("lm_head.weight"), nullptr);
}

}  // namespace
}  // namespace taihri
