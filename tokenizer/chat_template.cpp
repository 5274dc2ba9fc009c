#include "tokenizer/chat_template.h"

#include "taihri/error.h"

namespace taihri::tok {
namespace {

constexpr const char* kImStart = "<|im_start|>";
constexpr const char* kImEnd = "<|im_end|>";
constexpr const char* kVisionStart = "<|vision_start|>";
constexpr const char* kVisionEnd = "<|vision_end|>";
constexpr const char* kImagePad = "<|image_pad|>";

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
      out += kImagePad;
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

ChatPrompt build_chat_prompt(const Tokenizer& tokenizer, const std::vector<ChatMessage>& messages,
                             const ChatOptions& options) {
  const int32_t vision_start = required_id(tokenizer, kVisionStart);
  const int32_t vision_end = required_id(tokenizer, kVisionEnd);
  const int32_t image_pad = required_id(tokenizer, kImagePad);
  required_id(tokenizer, kImStart);
  required_id(tokenizer, kImEnd);

  ChatPrompt prompt;
  prompt.text = render_chat(messages, options);
  // The text is encoded with one pad per image, and each pad id is then repeated. This equals
  // encoding the expanded text: consecutive pads are separate added-token matches with nothing
  // between them, and their neighbours end and start with '>' and '<', so no added-token rule
  // sees a difference.
  std::vector<int32_t> counts;
  for (const ChatMessage& m : messages) {
    for (const ChatItem& item : m.items) {
      if (item.is_image) counts.push_back(item.image_tokens);
    }
  }
  std::vector<int32_t> ids = tokenizer.encode(prompt.text);
  size_t total = ids.size();
  for (int32_t n : counts) total += size_t(n) - 1;
  prompt.ids.reserve(total);
  size_t image = 0;
  for (size_t i = 0; i < ids.size(); ++i) {
    if (ids[i] != image_pad) {
      prompt.ids.push_back(ids[i]);
      continue;
    }
    if (image == counts.size() || i == 0 || ids[i - 1] != vision_start || i + 1 == ids.size() || ids[i + 1] != vision_end) {
      throw Error("chat template: the text items contain vision tokens of their own");
    }
    prompt.images.push_back({prompt.ids.size(), counts[image]});
    prompt.ids.insert(prompt.ids.end(), size_t(counts[image]), image_pad);
    ++image;
  }
  if (image != counts.size()) throw Error("chat template: the text items contain vision tokens of their own");
  return prompt;
}

}  // namespace taihri::tok
