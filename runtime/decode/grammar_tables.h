// Internal to runtime/decode: the compiled tables of a Grammar, shared by its compiler
// (grammar_compile.cpp) and the per-request state machine (grammar_state.cpp).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "runtime/decode/grammar.h"

namespace taihri::grammar {

// Sections of the answer whose choices depend on the request: 0 = box or not, 1 = the 2D
// joints, 2 = the 3D joints. Options of sections 1 and 2 are the joints and kEnd (the
// section's end marker); section 0 has kBox and kNoBox.
inline constexpr int kEnd = kJointCount;
inline constexpr int kBox = 0;
inline constexpr int kNoBox = 1;
inline constexpr int kAnyJoint = kJointCount + 1;
inline constexpr uint32_t kAllJoints = (1u << kJointCount) - 1;
inline constexpr int kRows = 2 + 2 * (kJointCount + 1);
inline constexpr int16_t kFar = 30000;

inline int row_of(int section, int option) {
  return section == 0 ? option : 2 + (section - 1) * (kJointCount + 1) + option;
}

enum EventKind : uint8_t { kNone, kTrie, kCommit, kDigit, kClose, kBinValue };


struct Event {
  uint8_t kind = kNone;
  uint8_t where = 0;  // section (kTrie, kCommit) or box slot (kDigit, kClose, kBinValue)
  uint16_t value = 0;  // option (kCommit), digit (kDigit), bin (kBinValue)
  uint32_t mask = 0;   // options still reachable (kTrie)
};

// What a template state is, for the shortest-completion estimate: a node of a section's choice
// trie (section >= 0) or a state after option `post_option` of `post_section` was chosen; box
// bins also know their slot and phase (0 before '<', 1 after it, 2 after a leading 0, 3..5
// after 1..3 digits).
struct Role {
  int8_t section = -1;
  uint32_t mask = 0;
  int8_t post_section = -1;
  int8_t post_option = -1;
  int8_t slot = -1;
  int8_t phase = 0;
};

struct TemplateEdge {
  int16_t byte = -1;    // -1: an added token
  int32_t token = -1;   // the added token
  int32_t dest = 0;
  Event event;
};

struct TemplateState {
  Role role;
  std::vector<TemplateEdge> edges;
};

struct Grammar::Tables {
  int32_t logits_width = 0;
  int32_t end_token = -1;
  int32_t start = 0, c2 = 0, c3 = 0, final_state = 0, after_box = 0;
  bool atomic_bins = false;
  std::vector<TemplateState> states;
  // Token transitions of state s: [edge_begin[s], edge_begin[s + 1]), ascending token ids.
  std::vector<uint32_t> edge_begin;
  std::vector<int32_t> edge_token;
  std::vector<int32_t> edge_dest;
  std::vector<uint32_t> edge_event;  // first event in `events`
  std::vector<uint8_t> edge_event_count;
  std::vector<uint16_t> edge_length;  // bytes of the token (0 for added tokens)
  std::vector<int8_t> leading_digit;  // per id: the digit an ordinary token starts with, or -1
  std::vector<Event> events;
  std::vector<uint8_t> constrained;   // state has an edge with events
  std::vector<int16_t> dist;          // [kRows][states] tokens to the section's exit
  std::array<int32_t, kJointCount> entry2{}, entry3{};
  int32_t end2 = 0, end3 = 0;
  int64_t slack = 0;
  std::unordered_map<std::string, int32_t> atomic;
  std::function<std::vector<int32_t>(std::string_view)> encode;
  mutable std::mutex cache_mutex;
  mutable std::unordered_map<std::string, std::vector<int32_t>> encode_cache;
  GrammarStats stats;

  int16_t d(int section, int option, int32_t state) const {
    return dist[size_t(row_of(section, option)) * states.size() + size_t(state)];
  }
  std::vector<int32_t> encode_cached(const std::string& text) const {
    std::lock_guard<std::mutex> lock(cache_mutex);
    auto it = encode_cache.find(text);
    if (it == encode_cache.end()) it = encode_cache.emplace(text, encode(text)).first;
    return it->second;
  }
};

}  // namespace taihri::grammar
