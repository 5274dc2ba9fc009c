// The Qwen2 pre-tokenizer split, a hand-written scanner equivalent to HF's Oniguruma match of
//   (?i:'s|'t|'re|'ve|'m|'ll|'d)|[^\r\n\p{L}\p{N}]?\p{L}+|\p{N}| ?[^\s\p{L}\p{N}]+[\r\n]*|
//   \s*[\r\n]+|\s+(?!\S)|\s+
// with the classes of unicode.h. The pieces cover the text without gaps.
#pragma once

#include <cstddef>
#include <string_view>

namespace taihri::tok {

// End (byte offset) of the piece that starts at `pos` < text.size() of valid UTF-8 `text`.
size_t qwen2_piece_end(std::string_view text, size_t pos);

}  // namespace taihri::tok
