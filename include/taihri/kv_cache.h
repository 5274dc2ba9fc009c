// How the text decoder's KV cache stores keys and values: a choice of SessionOptions that the
// decoder itself reads, so it lives apart from the Session header above the decoder.
#pragma once

namespace taihri {

// kModelDefault: f16 for files whose Linear layers are quantized (q8/q4), f32 for f32/bf16
// files, so the reference path stays the reference (docs/performance.md, "KV cache", has the
// measurements behind the choice).
enum class KvCache { kModelDefault, kF32, kF16 };

}  // namespace taihri
