#include "tokenizer/chat_template.h"

#include "taihri/error.h"

namespace taihri::tok {
namespace {

constexpr const char* kImStart = "<|im_start|>";
constexpr const char* kImEnd = "<|im_end|>";
constexpr const char* kVisionStart = "<|vision_start|>";
constexpr const char* kVisionEnd = "<|vision_end|>";
constexpr const char* kImagePad = "<|image_pad|>";

// Renders the template; each image contributes `pads(item)` copies of the pad token.
template <typename PadCount>
std::string render(const std::vector<ChatMessage>& messages, const ChatOptions& options, PadCount pads) {
  std::string out;
  int image_number = 0;
  for (size_t i = 0; i < messages.size(); ++i) {
    const ChatMessage& m = messages[i];
    const char* role = m.role == ChatRole::System ? "system" : m.role == ChatRole::User ? "user" : "assistant";
    if (m.role == ChatRole::System && i != 0) throw Error("chat template: a system message may only come first");
    out += kImStart;
    out += role;
    out += '\n';
    for (const ChatItem& item : m.items) {
      if (!item.is_image) {
        out += item.text;
        continue;
      }
      if (m.role != ChatRole::User) throw Error(std::string("chat template: image in a ") + role + " message");
      if (item.image_tokens <= 0) {
        throw Error("chat template: image with " + std::to_string(item.image_tokens) + " tokens");
      }
      ++image_number;
      if (options.add_vision_id) out += "Picture " + std::to_string(image_number) + ": ";
      out += kVisionStart;
      for (int32_t k = 0, n = pads(item); k < n; ++k) out += kImagePad;
      out += kVisionEnd;
    }
    out += kImEnd;
    out += '\n';
  }
  if (options.add_generation_prompt) {
    out += kImStart;
    out += "assistant\n";
  }
  return out;
}

int32_t required_id(const Tokenizer& tokenizer, const char* content) {
  auto id = tokenizer.token_id(content);
  if (!id || !tokenizer.is_added(*id)) {
    throw Error(std::string("chat template: the tokenizer has no ") + content + " token");
  }
  return *id;
}

}  // namespace

int32_t image_pad_count(int64_t height, int64_t width) {
  if (height < 32 || width < 32 || height % 32 || width % 32) {
    throw Error("image size " + std::to_string(height) + "x" + std::to_string(width) +
                " is not a positive multiple of 32");
  }
  return int32_t((height / 32) * (width / 32));
}

std::string render_chat(const std::vector<ChatMessage>& messages, const ChatOptions& options) {
  return render(messages, options, [](const ChatItem&) { return 1; });
}

ChatPrompt build_chat_prompt(const Tokenizer& tokenizer, const std::vector<ChatMessage>& messages,
                             const ChatOptions& options) {
  const int32_t vision_start = required_id(tokenizer, kVisionStart);
  const int32_t image_pad = required_id(tokenizer, kImagePad);
  required_id(tokenizer, kImStart);
  required_id(tokenizer, kImEnd);
  required_id(tokenizer, kVisionEnd);

  ChatPrompt prompt;
  prompt.text = render_chat(messages, options);
  // Encoding the whole expanded text (rather than gluing pieces) keeps every added-token rule of
  // the tokenizer in force exactly as HF's processor applies it.
  prompt.ids = tokenizer.encode(render(messages, options, [](const ChatItem& item) { return item.image_tokens; }));

  std::vector<int32_t> expected;
  for (const ChatMessage& m : messages) {
    for (const ChatItem& item : m.items) {
      if (item.is_image) expected.push_back(item.image_tokens);
    }
  }
  size_t pads_seen = 0;
  for (size_t i = 0; i < prompt.ids.size(); ++i) {
    if (prompt.ids[i] == image_pad) ++pads_seen;
    if (prompt.ids[i] != vision_start || i + 1 >= prompt.ids.size() || prompt.ids[i + 1] != image_pad) continue;
    size_t begin = i + 1, end = begin;
    while (end < prompt.ids.size() && prompt.ids[end] == image_pad) ++end;
    prompt.images.push_back({begin, int32_t(end - begin)});
  }
  size_t pads_expected = 0;
  for (int32_t n : expected) pads_expected += size_t(n);
  bool spans_match = prompt.images.size() == expected.size();
  for (size_t k = 0; spans_match && k < expected.size(); ++k) spans_match = prompt.images[k].count == expected[k];
  if (!spans_match || pads_seen != pads_expected) {
    throw Error("chat template: the text items contain vision tokens of their own");
  }
  return prompt;
}

}  // namespace taihri::tok
