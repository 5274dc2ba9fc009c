// Rotary position embeddings of Qwen3-VL: the decoder's 3-D MRoPE (get_rope_index and the
// interleaved cos/sin tables) and the vision encoder's 2-D rotary angles, all over the patch grid
// of each image.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

namespace taihri {

// One image's grid in 16-px patches (image_grid_thw row: t, h, w).
struct PatchGrid {
  int64_t t = 1;
  int64_t h = 0;
  int64_t w = 0;

  int64_t patches() const { return t * h * w; }
};

// Index of the patch at raster (row, col) of frame `frame` in merge-block order (t, block row,
// block col, row in block, col in block): the order of the processor's pixel_values rows.
int64_t merge_order_index(const PatchGrid& grid, int64_t merge, int64_t frame, int64_t row, int64_t col);

// Throws taihri::Error unless the grid is positive and its h and w are multiples of `merge`.
void validate_grid(const PatchGrid& grid, int64_t merge);

// Qwen3VLVisionModel.rot_pos_emb: per patch (merge-block order) the rotary angles
// [row · inv_freq | col · inv_freq], inv_freq_k = theta^(-2k / (head_dim / 2)).
// Returns [t * h * w, head_dim / 2].
std::vector<float> vision_rotary_angles(const PatchGrid& grid, int64_t head_dim, int64_t merge,
                                        float theta);

// 3-D MRoPE positions of a sequence and the delta that continues them during decoding.
struct RopeIndex {
  int64_t length = 0;
  std::vector<int64_t> positions;  // [3, length], rows t, h, w
  int64_t rope_delta = 0;          // decode position = absolute token index + rope_delta
};

// Qwen3VLModel.get_rope_index for one sequence: text tokens count up on all three axes; the
// tokens of image i (its run of image_token_id, grid `image_grids[i]` merged by `merge`) get
// (s, s + row, s + col); text after an image resumes at the maximum + 1. Throws taihri::Error
// when the image-pad runs do not match the grids.
RopeIndex get_rope_index(std::span<const int64_t> ids, std::span<const PatchGrid> image_grids,
                         int64_t merge, int64_t image_token_id);

// The positions of the tokens from index `from` on (a prompt's tail after a cached prefix).
RopeIndex rope_tail(const RopeIndex& rope, int64_t from);

// Qwen3VLTextRotaryEmbedding with apply_interleaved_mrope: cos/sin[length, head_dim] of
// emb = cat(freqs, freqs), where frequency j takes its position from axis H when j % 3 == 1 and
// j < 3 * mrope_section[1], from W when j % 3 == 2 and j < 3 * mrope_section[2], else from T.
// `positions` is [3, length].
void mrope_cos_sin(std::span<const int64_t> positions, int64_t length, int64_t head_dim,
                   double rope_theta, std::span<const int64_t> mrope_section, float* cos,
                   float* sin);

}  // namespace taihri
