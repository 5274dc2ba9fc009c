// The native Qwen3-VL chat template against the tiny fixture's input_ids (rendered by
// transformers and tokenized by HF) and the TAIHRI prompt golden case.
#include <gtest/gtest.h>

#include <cstring>

#include "taihri/error.h"
#include "test_util.h"
#include "tokenizer/chat_template.h"

namespace taihri::tok::test {
namespace {

// The int64 array of a little-endian .npy file, version 1 header.
std::vector<int64_t> read_npy_int64(const std::string& path) {
  std::string bytes = read_file(path);
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0 || bytes[6] != 1) throw std::runtime_error("not npy v1");
  size_t header_len = size_t(uint8_t(bytes[8])) | size_t(uint8_t(bytes[9])) << 8;
  std::string header = bytes.substr(10, header_len);
  if (header.find("'descr': '<i8'") == std::string::npos) throw std::runtime_error("not int64: " + header);
  std::vector<int64_t> values((bytes.size() - 10 - header_len) / 8);
  std::memcpy(values.data(), bytes.data() + 10 + header_len, values.size() * 8);
  return values;
}

std::vector<ChatMessage> fixture_messages() {
  return {{ChatRole::User, {ChatItem::Image(70), ChatItem::Text("Describe this image.")}}};
}

TEST(ChatTemplate, FixtureTextAndUnexpandedIds) {
  std::string text = render_chat(fixture_messages());
  EXPECT_EQ(text,
            "<|im_start|>user\n<|vision_start|><|image_pad|><|vision_end|>Describe this image.<|im_end|>\n"
            "<|im_start|>assistant\n");
  // The un-expanded ids listed in fixtures/qwen3vl-tiny/README.md.
  EXPECT_EQ(qwen3().encode(text), (std::vector<int32_t>{151644, 872, 198, 151652, 151655, 151653, 74785, 419, 2168, 13,
                                                        151645, 198, 151644, 77091, 198}));
}

TEST(ChatTemplate, FixtureExpandedIds) {
  std::vector<int64_t> golden = read_npy_int64(shared_path("fixtures/qwen3vl-tiny/input_ids.npy"));
  ASSERT_EQ(golden.size(), 84u);
  ChatPrompt prompt = build_chat_prompt(qwen3(), fixture_messages());
  EXPECT_EQ(prompt.ids, std::vector<int32_t>(golden.begin(), golden.end()));
  ASSERT_EQ(prompt.images.size(), 1u);
  EXPECT_EQ(prompt.images[0].begin, 4u);
  EXPECT_EQ(prompt.images[0].count, 70);
  EXPECT_EQ(image_pad_count(224, 320), 70);
}

TEST(ChatTemplate, TaihriPromptWithSystemMessage) {
  // Golden case pub-0330 of public_cases.jsonl (two pads typed out in its text).
  std::vector<ChatMessage> messages = {
      {ChatRole::System, {ChatItem::Text("You are a helpful assistant")}},
      {ChatRole::User, {ChatItem::Image(2), ChatItem::Text("Point to the left wrist.")}},
  };
  ChatPrompt prompt = build_chat_prompt(taihri(), messages);
  EXPECT_EQ(prompt.ids, (std::vector<int32_t>{151644, 8948, 198, 2610, 525, 264, 10950, 17847, 151645, 198, 151644, 872, 198,
                                              151652, 151655, 151655, 151653, 2609, 311, 279, 2115, 32171, 13, 151645, 198,
                                              151644, 77091, 198}));
}

TEST(ChatTemplate, TurnsVisionIdsAndGenerationPrompt) {
  std::vector<ChatMessage> messages = {
      {ChatRole::User, {ChatItem::Text("Compare "), ChatItem::Image(4), ChatItem::Text(" and "), ChatItem::Image(1)}},
      {ChatRole::Assistant, {ChatItem::Text("They differ.")}},
      {ChatRole::User, {ChatItem::Text("How?")}},
  };
  ChatOptions options;
  options.add_vision_id = true;
  options.add_generation_prompt = false;
  EXPECT_EQ(render_chat(messages, options),
            "<|im_start|>user\nCompare Picture 1: <|vision_start|><|image_pad|><|vision_end|> and Picture 2: "
            "<|vision_start|><|image_pad|><|vision_end|><|im_end|>\n<|im_start|>assistant\nThey differ.<|im_end|>\n"
            "<|im_start|>user\nHow?<|im_end|>\n");
  ChatPrompt prompt = build_chat_prompt(qwen3(), messages, options);
  ASSERT_EQ(prompt.images.size(), 2u);
  EXPECT_EQ(prompt.images[0].count, 4);
  EXPECT_EQ(prompt.images[1].count, 1);
  for (const auto& span : prompt.images) {
    EXPECT_EQ(prompt.ids[span.begin - 1], 151652);
    EXPECT_EQ(prompt.ids[span.begin + size_t(span.count)], 151653);
  }
  // The ids are those of the text with each image's pad repeated, and decode back to it.
  std::string expanded = prompt.text;
  const std::string pad = "<|image_pad|>";
  expanded.insert(expanded.find(pad), pad + pad + pad);
  EXPECT_EQ(prompt.ids, qwen3().encode(expanded));
  EXPECT_EQ(qwen3().decode(prompt.ids), expanded);
}

TEST(ChatTemplate, RejectsMisuse) {
  EXPECT_THROW(render_chat({{ChatRole::User, {ChatItem::Text("a")}}, {ChatRole::System, {ChatItem::Text("late")}}}),
               taihri::Error);
  EXPECT_THROW(render_chat({{ChatRole::Assistant, {ChatItem::Image(4)}}}), taihri::Error);
  EXPECT_THROW(render_chat({{ChatRole::User, {ChatItem::Image(0)}}}), taihri::Error);
  EXPECT_THROW(build_chat_prompt(qwen3(), {{ChatRole::User, {ChatItem::Image(2), ChatItem::Text("<|image_pad|>")}}}),
               taihri::Error);
  EXPECT_THROW(image_pad_count(100, 320), taihri::Error);
}

}  // namespace
}  // namespace taihri::tok::test
