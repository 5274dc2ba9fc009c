// Mirrors transformers' modeling_qwen3_vl.py: Qwen3VLModel.get_rope_index,
// Qwen3VLTextRotaryEmbedding with apply_interleaved_mrope, Qwen3VLVisionModel.rot_pos_emb.
#include "runtime/qwen3vl/rope.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "taihri/error.h"

namespace taihri {

int64_t merge_order_index(const PatchGrid& g, int64_t merge, int64_t frame, int64_t row,
                          int64_t col) {
  const int64_t block = (row / merge) * (g.w / merge) + col / merge;
  return ((frame * (g.h / merge) * (g.w / merge) + block) * merge + row % merge) * merge +
         col % merge;
}

void validate_grid(const PatchGrid& g, int64_t merge) {
  if (g.t < 1 || g.h < 1 || g.w < 1 || g.h % merge || g.w % merge) {
    throw Error("image grid (t=" + std::to_string(g.t) + ", h=" + std::to_string(g.h) +
                ", w=" + std::to_string(g.w) + ") is not a positive multiple of the merge size " +
                std::to_string(merge));
  }
}

std::vector<float> vision_rotary_angles(const PatchGrid& grid, int64_t head_dim, int64_t merge,
                                        float theta) {
  validate_grid(grid, merge);
  // Qwen3VLVisionRotaryEmbedding over dim = head_dim / 2: inv_freq has head_dim / 4 entries.
  const int64_t rotary_dim = head_dim / 2;
  const int64_t n_freq = rotary_dim / 2;
  std::vector<float> inv_freq(static_cast<size_t>(n_freq));
  for (int64_t k = 0; k < n_freq; ++k) {
    inv_freq[size_t(k)] = 1.0f / std::pow(theta, float(2 * k) / float(rotary_dim));
  }
  std::vector<float> angles(size_t(grid.patches() * rotary_dim));  // [patches, head_dim / 2]
  for (int64_t f = 0; f < grid.t; ++f) {
    for (int64_t r = 0; r < grid.h; ++r) {
      for (int64_t c = 0; c < grid.w; ++c) {
        float* dst = angles.data() + merge_order_index(grid, merge, f, r, c) * rotary_dim;
        for (int64_t k = 0; k < n_freq; ++k) {
          dst[k] = float(r) * inv_freq[size_t(k)];
          dst[n_freq + k] = float(c) * inv_freq[size_t(k)];
        }
      }
    }
  }
  return angles;
}

RopeIndex get_rope_index(std::span<const int64_t> ids, std::span<const PatchGrid> image_grids,
                         int64_t merge, int64_t image_token_id) {
  const int64_t length = int64_t(ids.size());
  RopeIndex rope;
  rope.length = length;
  rope.positions.assign(size_t(3 * length), 0);  // [3, length]
  auto set = [&](int64_t i, int64_t t, int64_t h, int64_t w) {
    rope.positions[size_t(i)] = t;
    rope.positions[size_t(length + i)] = h;
    rope.positions[size_t(2 * length + i)] = w;
  };
  int64_t st = 0;        // next unplaced token
  int64_t next_pos = 0;  // max position so far + 1
  for (size_t image = 0; image < image_grids.size(); ++image) {
    const PatchGrid& g = image_grids[image];
    auto pad = std::find(ids.begin() + st, ids.end(), image_token_id);
    if (pad == ids.end()) {
      throw Error("prompt has fewer <|image_pad|> runs than the " +
                  std::to_string(image_grids.size()) + " images given");
    }
    const int64_t ed = int64_t(pad - ids.begin());
    for (int64_t k = 0; k < ed - st; ++k) set(st + k, next_pos + k, next_pos + k, next_pos + k);
    const int64_t base = next_pos + (ed - st);
    const int64_t gh = g.h / merge, gw = g.w / merge;
    const int64_t count = g.t * gh * gw;
    if (ed + count > length || std::any_of(ids.begin() + ed, ids.begin() + ed + count,
                                           [&](int64_t id) { return id != image_token_id; })) {
      throw Error("image " + std::to_string(image) + " needs " + std::to_string(count) +
                  " consecutive <|image_pad|> tokens in the prompt");
    }
    int64_t i = ed;
    for (int64_t t = 0; t < g.t; ++t) {
      for (int64_t a = 0; a < gh; ++a) {
        for (int64_t b = 0; b < gw; ++b) set(i++, base + t, base + a, base + b);
      }
    }
    next_pos = base + std::max({g.t, gh, gw});
    st = ed + count;
  }
  if (std::find(ids.begin() + st, ids.end(), image_token_id) != ids.end()) {
    throw Error("prompt has more <|image_pad|> tokens than the images given");
  }
  for (int64_t k = 0; st + k < length; ++k) set(st + k, next_pos + k, next_pos + k, next_pos + k);
  const int64_t max_pos =
      length ? *std::max_element(rope.positions.begin(), rope.positions.end()) : -1;
  rope.rope_delta = max_pos + 1 - length;
  return rope;
}

void mrope_cos_sin(std::span<const int64_t> positions, int64_t length, int64_t head_dim,
                   double rope_theta, std::span<const int64_t> mrope_section, float* cos,
                   float* sin) {
  const int64_t half = head_dim / 2;
  int64_t section_sum = 0;
  for (int64_t s : mrope_section) section_sum += s;
  if (mrope_section.size() != 3 || section_sum != half) {
    throw Error("mrope_section must have 3 entries summing to head_dim / 2 = " +
                std::to_string(half));
  }
  if (int64_t(positions.size()) != 3 * length) {
    throw Error("MRoPE positions must be [3, " + std::to_string(length) + "]");
  }
  // Qwen3VLTextRotaryEmbedding: inv_freq_j = 1 / theta^(2j / head_dim) in f32.
  std::vector<float> inv_freq(static_cast<size_t>(half));
  for (int64_t j = 0; j < half; ++j) {
    const float exponent = float(2 * j) / float(head_dim);
    inv_freq[size_t(j)] = 1.0f / float(std::pow(rope_theta, double(exponent)));
  }
  for (int64_t i = 0; i < length; ++i) {
    for (int64_t j = 0; j < half; ++j) {
      // apply_interleaved_mrope: T everywhere, H / W overwrite slices (1 / 2, 3 * section, 3).
      int64_t axis = 0;
      if (j % 3 == 1 && j < 3 * mrope_section[1]) axis = 1;
      if (j % 3 == 2 && j < 3 * mrope_section[2]) axis = 2;
      const float angle = float(positions[size_t(axis * length + i)]) * inv_freq[size_t(j)];
      const float c = std::cos(angle), s = std::sin(angle);
      cos[i * head_dim + j] = cos[i * head_dim + half + j] = c;
      sin[i * head_dim + j] = sin[i * head_dim + half + j] = s;
    }
  }
}

RopeIndex rope_tail(const RopeIndex& rope, int64_t from) {
  if (from < 0 || from > rope.length) throw Error("rope_tail: index " + std::to_string(from) + " is outside the positions");
  RopeIndex tail;
  tail.length = rope.length - from;
  tail.rope_delta = rope.rope_delta;
  for (int axis = 0; axis < 3; ++axis) {
    const auto row = rope.positions.begin() + axis * rope.length;
    tail.positions.insert(tail.positions.end(), row + from, row + rope.length);
  }
  return tail;
}

}  // namespace taihri
