// GPT-2 style byte-level alphabet used by Qwen's BPE: every byte 0..255 maps to one printable
// code point, so byte strings become valid token text and back.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace taihri::tok {

// Code point that byte b is written as in vocab and merges.
char32_t byte_to_codepoint(uint8_t b);
// Inverse of byte_to_codepoint; nullopt for code points outside the 256-entry alphabet.
std::optional<uint8_t> codepoint_to_byte(char32_t cp);

// UTF-8 of the byte-level spelling of `bytes` (what tokenizer.json's vocab keys look like).
std::string bytes_to_token_text(std::string_view bytes);
// Raw bytes of a byte-level token text; nullopt if it holds code points outside the alphabet or
// is not valid UTF-8.
std::optional<std::string> token_text_to_bytes(std::string_view text);

}  // namespace taihri::tok
