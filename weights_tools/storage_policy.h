// How each tensor of a model file is stored for a requested weight scheme (--weights).
//
// f32 / bf16: every matrix (Linear layers, token embedding, lm_head, patch embedding, position
//   table) in that type, plain row-major: the f32 reference path reads them (bf16 upcast once).
// q8: Linear layers in q8_0, packed in rows16, so the kernels read them straight from the mapped
//   file.
// q4: the text decoder's Linear layers in q4_0 (rows16), except those of its first layer, and
//   every Linear layer of the vision tower (blocks, merger, deepstack mergers), which are q8_0.
//   On the tiny fixture that takes the logits' cosine from 0.982 (all q4_0) to 0.9945 (0.993 mean
//   over 12 perturbed quantizations, worst 0.991; docs/performance.md): the first decoder
//   layer alone was half of the q4 error. The ViT is compute-bound, so its q8_0 weights cost
//   file size but no time (the q8_0 and q4_0 GEMM tiles run within a few percent of each
//   other); the first layer adds 1/28 of the 2B decoder's q4 bytes again to each decode step.
// q4_0: every Linear layer in q4_0 (the smallest file).
// For all quantized schemes the token embedding and lm_head are q8_0 rows16 (on the tiny fixture
//   a q4_0 head drops the q4_0 logits' cosine from 0.982 to 0.963, a bf16 one gains nothing over
//   q8_0). A tied embedding is one packed matrix: the lm_head product reads it whole and the
//   embedding lookup dequantizes one row per token, so no second copy is stored. The patch
//   embedding (a 1536-wide conv fed raw pixels, 0.1% of the weights) and the position table
//   (interpolated, never multiplied) are f32, read in place from the mapped file: as bf16 they
//   were upcast at load, 15.7 MB of fresh pages for the 2B model, most of a 60-87 ms load
//   (docs/performance.md); f32 costs 7.9 MB more file (0.6% of 2B q4).
// Norm weights and all biases are f32 in every case (tiny, and added in f32).
#pragma once

#include <cstdint>
#include <string>

#include "runtime/model/model_file.h"
#include "runtime/model/tensor_table.h"

namespace taihri {

enum class WeightScheme { kF32, kBF16, kQ8, kQ4, kQ4_0 };

struct TensorStorage {
  DType dtype = DType::F32;
  uint32_t layout = 0;
  uint32_t layout_param = 0;

  bool packed() const { return layout != 0; }
};

// q8, q4 and q4_0: the schemes whose matrices the integer kernels read.
bool quantized_scheme(WeightScheme scheme);

TensorStorage storage_for(const TensorSpec& spec, WeightScheme scheme);

// Parses --weights: f32, bf16, q8 (= q8_0), q4, q4_0. Throws taihri::Error otherwise.
WeightScheme parse_weight_scheme(const std::string& name);
const char* weight_scheme_name(WeightScheme scheme);

}  // namespace taihri
