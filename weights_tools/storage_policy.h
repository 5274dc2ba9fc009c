// How each tensor of a model file is stored for a requested weight type (--weights).
//
// f32 / bf16: every matrix (Linear layers, token embedding, lm_head, patch embedding, position
//   table) in that type, plain row-major: the f32 reference path reads them (bf16 upcast once).
// q8_0 / q4_0: Linear layers quantized to that type and packed in rows16, so the kernels read
//   them straight from the mapped file. The token embedding and lm_head are q8_0 rows16 for both
//   (on the tiny fixture a q4_0 head drops the q4 logits' cosine from 0.982 to 0.963, a bf16 one
//   gains nothing over q8_0). A tied embedding is one packed matrix: the lm_head product reads it
//   whole and the embedding lookup dequantizes one row per token, so no second copy is stored.
//   The patch embedding (a 1536-wide conv fed raw pixels, 0.1% of the weights) and the position
//   table (interpolated, never multiplied) are f32, read in place from the mapped file: as bf16
//   they were upcast at load, 15.7 MB of fresh pages for the 2B model, most of a 60-87 ms load
//   (docs/performance.md); f32 costs 7.9 MB more file (0.6% of 2B q4).
// Norm weights and all biases are f32 in every case (tiny, and added in f32).
#pragma once

#include <cstdint>
#include <string>

#include "runtime/model_file.h"
#include "runtime/model_layout.h"

namespace taihri {

struct TensorStorage {
  DType dtype = DType::F32;
  uint32_t layout = 0;
  uint32_t layout_param = 0;

  bool packed() const { return layout != 0; }
};

// Throws taihri::Error for a weight type the tools cannot write (f16, integers).
TensorStorage storage_for(TensorRole role, DType weights);

// Parses --weights: f32, bf16, q8 / q8_0, q4 / q4_0. Throws taihri::Error otherwise.
DType parse_weight_type(const std::string& name);

}  // namespace taihri
