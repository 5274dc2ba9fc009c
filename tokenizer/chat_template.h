// The Qwen3-VL chat template, built natively (no Jinja). Layout (no tools):
//   [<|im_start|>system\n S <|im_end|>\n]
//   per user turn:      <|im_start|>user\n (items in order) <|im_end|>\n
//     image item:       [Picture n: ]<|vision_start|><|image_pad|><|vision_end|>
//     text item:        its text, no separator
//   per assistant turn: <|im_start|>assistant\n text <|im_end|>\n
//   generation prompt:  <|im_start|>assistant\n
// The ids have each image's <|image_pad|> repeated to the number of merged visual tokens.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tokenizer/tokenizer.h"

namespace taihri::tok {

enum class ChatRole { System, User, Assistant };

struct ChatItem {
  bool is_image = false;
  std::string text;          // text items
  int32_t image_tokens = 0;  // image items: merged visual tokens, (h / 32) * (w / 32)

  static ChatItem Text(std::string text) { return {false, std::move(text), 0}; }
  static ChatItem Image(int32_t tokens) { return {true, {}, tokens}; }
};

struct ChatMessage {
  ChatRole role = ChatRole::User;
  std::vector<ChatItem> items;
};

struct ChatOptions {
  bool add_generation_prompt = true;
  bool add_vision_id = false;  // prefix image n (counted over the conversation) with "Picture n: "
};

struct ChatPrompt {
  // The template's text, one <|image_pad|> per image (what apply_chat_template renders).
  std::string text;
  // Token ids with every image's pads expanded.
  std::vector<int32_t> ids;
  // Where each image's pads are in `ids`, in order.
  struct ImageSpan {
    size_t begin;
    int32_t count;
  };
  std::vector<ImageSpan> images;
};

// Merged visual tokens of an image resized to height x width pixels (multiples of 32: 16-pixel
// patches, 2 x 2 merge). Throws taihri::Error otherwise.
int32_t image_pad_count(int64_t height, int64_t width);

// The template text. Throws taihri::Error for a system message that is not first, images
// outside user turns, or a non-positive image token count.
std::string render_chat(const std::vector<ChatMessage>& messages, const ChatOptions& options = {});

// Text and ids. Throws taihri::Error as render_chat does, when the tokenizer lacks the Qwen3-VL
// special tokens, or when a text item holds vision tokens itself (the pad count would be off).
ChatPrompt build_chat_prompt(const Tokenizer& tokenizer, const std::vector<ChatMessage>& messages,
                             const ChatOptions& options = {});

}  // namespace taihri::tok
