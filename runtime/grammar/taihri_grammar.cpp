#include "runtime/grammar/taihri_grammar.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <mutex>
#include <string>
#include <unordered_map>
#include <utility>

#include "taihri/error.h"
#include "tokenizer/tokenizer.h"

namespace taihri::grammar {

Vocabulary vocabulary_from_tokenizer(const tok::Tokenizer& tokenizer, int32_t logits_width) {
  const int32_t size = tokenizer.size();
  if (logits_width < size) {
    throw Error("the model's " + std::to_string(logits_width) + " logits are fewer than the " +
                std::to_string(size) + " ids of the tokenizer");
  }
  Vocabulary v;
  v.logits_width = logits_width;
  v.bytes.resize(size_t(size));
  v.kinds.assign(size_t(size), TokenKind::kUndefined);
  for (int32_t id = 0; id < size; ++id) {
    if (!tokenizer.is_token(id)) continue;
    v.bytes[size_t(id)] = tokenizer.token_bytes(id);
    v.kinds[size_t(id)] = tokenizer.is_special(id) ? TokenKind::kSpecial
                          : tokenizer.is_added(id) ? TokenKind::kAdded
                                                   : TokenKind::kOrdinary;
  }
  v.encode = [tokenizer](std::string_view text) { return tokenizer.encode(text); };
  return v;
}

namespace {

// Sections of the answer whose choices depend on the request: 0 = box or not, 1 = the 2D
// joints, 2 = the 3D joints. Options of sections 1 and 2 are the joints and kEnd (the
// section's end marker); section 0 has kBox and kNoBox.
constexpr int kEnd = kJointCount;
constexpr int kBox = 0;
constexpr int kNoBox = 1;
constexpr int kAnyJoint = kJointCount + 1;
constexpr uint32_t kAllJoints = (1u << kJointCount) - 1;
constexpr int kRows = 2 + 2 * (kJointCount + 1);
constexpr int16_t kFar = 30000;

int row_of(int section, int option) {
  return section == 0 ? option : 2 + (section - 1) * (kJointCount + 1) + option;
}

enum EventKind : uint8_t { kNone, kTrie, kCommit, kDigit, kClose, kBinValue };

}  // namespace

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

namespace {

using Tables = Grammar::Tables;

std::string wrapped(std::string_view open, std::string_view inner, std::string_view close) {
  std::string text;
  text.reserve(open.size() + inner.size() + close.size());
  text.append(open).append(inner).append(close);
  return text;
}
std::string bin_text(int value) { return wrapped("<", std::to_string(value), ">"); }
std::string joint_text(int joint) { return wrapped("<|", kJointNames[size_t(joint)], "|>"); }

class Builder {
 public:
  explicit Builder(Tables& t) : t_(t) {}

  int32_t state(const Role& role) {
    t_.states.push_back(TemplateState{role, {}});
    return int32_t(t_.states.size() - 1);
  }

  void byte_edge(int32_t from, uint8_t byte, int32_t to, Event event = {}) {
    t_.states[size_t(from)].edges.push_back(TemplateEdge{int16_t(byte), -1, to, event});
  }

  void token_edge(int32_t from, int32_t token, int32_t to, Event event = {}) {
    t_.states[size_t(from)].edges.push_back(TemplateEdge{-1, token, to, event});
  }

  std::optional<int32_t> atomic(const std::string& text) const {
    auto it = t_.atomic.find(text);
    if (it == t_.atomic.end()) return std::nullopt;
    return it->second;
  }

  // `text` from `from` to `to` (a new state when -1); the last edge carries `last`.
  int32_t lexeme(int32_t from, const std::string& text, const Role& role, int32_t to = -1,
                 Event last = {}) {
    if (to < 0) to = state(role);
    if (auto token = atomic(text)) {
      token_edge(from, *token, to, last);
      return to;
    }
    int32_t at = from;
    for (size_t i = 0; i + 1 < text.size(); ++i) {
      const int32_t next = state(role);
      byte_edge(at, uint8_t(text[i]), next);
      at = next;
    }
    byte_edge(at, uint8_t(text.back()), to, last);
    return to;
  }

  struct Option {
    std::string text;
    int option;
    int32_t dest;
  };

  // The options of `section` from `root` (a trie state): atomic ones as one added token, the
  // rest merged into a byte trie whose nodes know which options they still reach.
  void choice(int32_t root, int section, const std::vector<Option>& options) {
    for (const Option& o : options) {
      const Event commit{kCommit, uint8_t(section), uint16_t(o.option), 0};
      t_.states[size_t(root)].role.mask |= 1u << o.option;
      if (auto token = atomic(o.text)) {
        token_edge(root, *token, o.dest, commit);
        continue;
      }
      int32_t at = root;
      for (size_t i = 0; i + 1 < o.text.size(); ++i) {
        const uint8_t byte = uint8_t(o.text[i]);
        int32_t next = -1;
        for (const TemplateEdge& e : t_.states[size_t(at)].edges) {
          if (e.byte == byte) next = e.dest;
        }
        if (next < 0) {
          Role node;
          node.section = int8_t(section);
          next = state(node);
          byte_edge(at, byte, next, Event{kTrie, uint8_t(section), 0, 0});
        }
        t_.states[size_t(next)].role.mask |= 1u << o.option;
        at = next;
      }
      byte_edge(at, uint8_t(o.text.back()), o.dest, commit);
    }
  }

  // A bin `<N>`, N in 0..999 without leading zeros, from `from` to a new state; box slots
  // (slot >= 0) record their digits for the x0 <= x1, y0 <= y1 rule.
  int32_t bin(int32_t from, Role role, int slot = -1, int32_t to = -1) {
    Role phase = role;
    phase.slot = int8_t(slot);
    auto at_phase = [&](int p) {
      phase.phase = int8_t(p);
      return state(phase);
    };
    if (to < 0) {
      Role after = role;
      if (slot >= 0 && slot < 3) after.slot = int8_t(slot + 1);
      else after.slot = -1;
      to = state(after);
    }
    const uint8_t s = uint8_t(std::max(slot, 0));
    if (t_.atomic_bins) {
      for (int v = 0; v < 1000; ++v) {
        const Event e = slot >= 0 ? Event{kBinValue, s, uint16_t(v), 0} : Event{};
        token_edge(from, *atomic(bin_text(v)), to, e);
      }
      return to;
    }
    const auto digit = [&](int d) {
      return slot >= 0 ? Event{kDigit, s, uint16_t(d), 0} : Event{};
    };
    const Event close = slot >= 0 ? Event{kClose, s, 0, 0} : Event{};
    const int32_t d0 = at_phase(1), dz = at_phase(2), d1 = at_phase(3), d2 = at_phase(4),
                  d3 = at_phase(5);
    byte_edge(from, '<', d0);
    byte_edge(d0, '0', dz, digit(0));
    for (int d = 1; d <= 9; ++d) byte_edge(d0, uint8_t('0' + d), d1, digit(d));
    for (int d = 0; d <= 9; ++d) {
      byte_edge(d1, uint8_t('0' + d), d2, digit(d));
      byte_edge(d2, uint8_t('0' + d), d3, digit(d));
    }
    for (int32_t end : {dz, d1, d2, d3}) byte_edge(end, '>', to, close);
    return to;
  }

 private:
  Tables& t_;
};

void build_template(Tables& t, const std::string& end_text) {
  Builder b(t);
  const auto trie = [](int section) {
    Role r;
    r.section = int8_t(section);
    return r;
  };
  const auto post = [](int section, int option) {
    Role r;
    r.post_section = int8_t(section);
    r.post_option = int8_t(option);
    return r;
  };
  t.start = b.state(trie(0));
  t.c2 = b.state(trie(1));
  t.c3 = b.state(trie(2));
  t.final_state = b.state(post(2, kEnd));

  // Box path: <|box_start|><x0><y0><x1><y1><|box_end|> <|kpt2d_start|> then the 2D section.
  Role slot0 = post(0, kBox);
  slot0.slot = 0;
  const int32_t box_first = b.state(slot0);
  int32_t at = box_first;
  for (int slot = 0; slot < 4; ++slot) at = b.bin(at, post(0, kBox), slot);
  t.after_box = at;
  at = b.lexeme(at, "<|box_end|>", post(0, kBox));
  at = b.lexeme(at, " ", post(0, kBox));
  at = b.lexeme(at, "<|kpt2d_start|>", post(0, kBox));
  b.lexeme(at, " ", post(0, kBox), t.c2);
  const int32_t no_box = b.state(post(0, kNoBox));
  b.lexeme(no_box, " ", post(0, kNoBox), t.c2);
  b.choice(t.start, 0, {{"<|box_start|>", kBox, box_first}, {"<|kpt2d_start|>", kNoBox, no_box}});

  // 2D entries: <|name|> <x>, <y> then a space; the section ends with <|kpt2d_end|>.
  const int32_t entry2 = b.state(post(1, kAnyJoint));
  const int32_t end2 = b.state(post(1, kEnd));
  std::vector<Builder::Option> options2, options3;
  const int32_t entry3 = b.state(post(2, kAnyJoint));
  const int32_t end3 = b.state(post(2, kEnd));
  for (int j = 0; j < kJointCount; ++j) {
    options2.push_back({joint_text(j), j, entry2});
    options3.push_back({joint_text(j), j, entry3});
  }
  options2.push_back({"<|kpt2d_end|>", kEnd, end2});
  options3.push_back({"<|kpt3d_end|>", kEnd, end3});
  b.choice(t.c2, 1, options2);
  at = b.lexeme(entry2, " ", post(1, kAnyJoint));
  at = b.bin(at, post(1, kAnyJoint));
  at = b.lexeme(at, ",", post(1, kAnyJoint));
  at = b.lexeme(at, " ", post(1, kAnyJoint));
  at = b.bin(at, post(1, kAnyJoint));
  b.lexeme(at, " ", post(1, kAnyJoint), t.c2);
  at = b.lexeme(end2, " ", post(1, kEnd));
  at = b.lexeme(at, "<|kpt3d_start|>", post(1, kEnd));
  b.lexeme(at, " ", post(1, kEnd), t.c3);

  // 3D entries: <|name|> <x>, <y>, <z> then a space; then <|kpt3d_end|> and the end token.
  b.choice(t.c3, 2, options3);
  at = b.lexeme(entry3, " ", post(2, kAnyJoint));
  for (int axis = 0; axis < 3; ++axis) {
    at = b.bin(at, post(2, kAnyJoint));
    if (axis < 2) {
      at = b.lexeme(at, ",", post(2, kAnyJoint));
      at = b.lexeme(at, " ", post(2, kAnyJoint));
    }
  }
  b.lexeme(at, " ", post(2, kAnyJoint), t.c3);
  b.lexeme(end3, end_text, post(2, kEnd), t.final_state);

  // A trie edge's event names the options its destination still reaches.
  for (TemplateState& s : t.states) {
    for (TemplateEdge& e : s.edges) {
      if (e.event.kind == kTrie) e.event.mask = t.states[size_t(e.dest)].role.mask;
    }
  }
}

const TemplateEdge* byte_step(const Tables& t, int32_t state, uint8_t byte) {
  for (const TemplateEdge& e : t.states[size_t(state)].edges) {
    if (e.byte == byte) return &e;
  }
  return nullptr;
}

// Every (state, token) transition: ordinary tokens walk their bytes through the template,
// added tokens are the template's token edges.
void compile_edges(Tables& t, const Vocabulary& v) {
  std::array<bool, 256> alphabet{};
  for (const TemplateState& s : t.states) {
    for (const TemplateEdge& e : s.edges) {
      if (e.byte >= 0) alphabet[size_t(e.byte)] = true;
    }
  }
  std::array<std::vector<int32_t>, 256> by_first;
  std::array<bool, 256> single{};
  for (size_t id = 0; id < v.bytes.size(); ++id) {
    const std::string& text = v.bytes[id];
    if (v.kinds[id] != TokenKind::kOrdinary || text.empty() || text.size() > 0xffff) continue;
    if (!std::all_of(text.begin(), text.end(),
                     [&](char c) { return alphabet[uint8_t(c)]; })) {
      continue;
    }
    by_first[uint8_t(text[0])].push_back(int32_t(id));
    if (text.size() == 1) single[uint8_t(text[0])] = true;
  }
  for (int byte = 0; byte < 256; ++byte) {
    if (alphabet[size_t(byte)] && !single[size_t(byte)]) {
      throw Error("the vocabulary has no single-byte token for byte " + std::to_string(byte) +
                  ", which TAIHRI answers spell");
    }
  }
  struct Built {
    int32_t token, dest;
    uint16_t length;
    std::vector<Event> events;
  };
  t.edge_begin.assign(1, 0);
  std::vector<Built> built;
  std::vector<Event> walk_events;
  for (int32_t s = 0; s < int32_t(t.states.size()); ++s) {
    built.clear();
    std::array<bool, 256> seen{};
    for (const TemplateEdge& first : t.states[size_t(s)].edges) {
      if (first.byte < 0) {
        std::vector<Event> events;
        if (first.event.kind != kNone) events.push_back(first.event);
        built.push_back({first.token, first.dest, 0, std::move(events)});
        continue;
      }
      if (seen[size_t(first.byte)]) continue;
      seen[size_t(first.byte)] = true;
      for (int32_t id : by_first[size_t(first.byte)]) {
        const std::string& text = v.bytes[size_t(id)];
        int32_t at = s;
        walk_events.clear();
        bool ok = true;
        for (char c : text) {
          const TemplateEdge* e = byte_step(t, at, uint8_t(c));
          if (!e) {
            ok = false;
            break;
          }
          if (e->event.kind == kTrie && !walk_events.empty() && walk_events.back().kind == kTrie &&
              walk_events.back().where == e->event.where) {
            walk_events.back() = e->event;  // a deeper node of the same trie: its mask is a subset
          } else if (e->event.kind != kNone) {
            walk_events.push_back(e->event);
          }
          at = e->dest;
        }
        if (ok) built.push_back({id, at, uint16_t(text.size()), walk_events});
      }
    }
    std::sort(built.begin(), built.end(),
              [](const Built& a, const Built& b) { return a.token < b.token; });
    bool constrained = false;
    for (const Built& e : built) {
      t.edge_token.push_back(e.token);
      t.edge_dest.push_back(e.dest);
      t.edge_length.push_back(e.length);
      t.edge_event.push_back(uint32_t(t.events.size()));
      t.edge_event_count.push_back(uint8_t(e.events.size()));
      t.events.insert(t.events.end(), e.events.begin(), e.events.end());
      constrained = constrained || !e.events.empty();
    }
    t.constrained.push_back(constrained ? 1 : 0);
    t.edge_begin.push_back(uint32_t(t.edge_token.size()));
  }
}

// dist[row(section, option)][s]: fewest tokens from s to the section's exit (the next entry's
// choice, or the next section for kEnd) through `option`. These are the costs of one fixed
// completion policy, so the estimate built on them drops by exactly one along that policy;
// the policy writes box bins one byte at a time (GrammarState::box_rest counts the same way)
// and never spells past its exit.
void compute_distances(Tables& t) {
  const size_t n = t.states.size();
  t.dist.assign(size_t(kRows) * n, kFar);
  for (int section = 0; section < 3; ++section) {
    const int options = section == 0 ? 2 : kJointCount + 1;
    for (int option = 0; option < options; ++option) {
      const int32_t target = section == 0                      ? t.c2
                             : section == 1 && option != kEnd ? t.c2
                             : section == 1                    ? t.c3
                             : option != kEnd                  ? t.c3
                                                               : t.final_state;
      int16_t* dist = t.dist.data() + size_t(row_of(section, option)) * n;
      const auto compatible = [&](int32_t s, uint32_t edge) {
        const Role& role = t.states[size_t(s)].role;
        if (role.slot >= 0 && t.edge_length[edge] > 1) return false;
        bool committed = false;
        for (uint32_t k = 0; k < t.edge_event_count[edge]; ++k) {
          const Event& e = t.events[t.edge_event[edge] + k];
          if (e.kind == kTrie) {
            if (committed || e.where != section || !((e.mask >> option) & 1u)) return false;
          } else if (e.kind == kCommit) {
            if (committed || e.where != section || e.value != option) return false;
            committed = true;
          }
        }
        return true;
      };
      for (bool changed = true; changed;) {
        changed = false;
        for (int32_t s = int32_t(n) - 1; s >= 0; --s) {
          const Role& role = t.states[size_t(s)].role;
          if (role.section != section && role.post_section != section) continue;
          int16_t best = dist[s];
          for (uint32_t e = t.edge_begin[size_t(s)]; e < t.edge_begin[size_t(s) + 1]; ++e) {
            if (!compatible(s, e)) continue;
            const int32_t dest = t.edge_dest[e];
            const int16_t via = dest == target ? 1 : int16_t(std::min<int>(dist[dest] + 1, kFar));
            best = std::min(best, via);
          }
          if (best < dist[s]) {
            dist[s] = best;
            changed = true;
          }
        }
      }
    }
  }
  for (int j = 0; j < kJointCount; ++j) {
    t.entry2[size_t(j)] = t.d(1, j, t.c2);
    t.entry3[size_t(j)] = t.d(2, j, t.c3);
  }
  t.end2 = t.d(1, kEnd, t.c2);
  t.end3 = t.d(2, kEnd, t.c3);
  int32_t widest = 0;
  for (int j = 0; j < kJointCount; ++j) {
    if (t.entry2[size_t(j)] >= kFar || t.entry3[size_t(j)] >= kFar) {
      throw Error("the vocabulary cannot spell the joint " + std::string(kJointNames[size_t(j)]));
    }
    widest = std::max(widest, t.entry2[size_t(j)] + t.entry3[size_t(j)]);
  }
  const int32_t box = t.d(0, kBox, t.start), plain = t.d(0, kNoBox, t.start);
  if (box >= kFar || plain >= kFar || t.end2 >= kFar || t.end3 >= kFar) {
    throw Error("the vocabulary cannot spell the TAIHRI section markers");
  }
  // One token can raise the remaining work by at most one joint's two entries, a box, or the
  // digits that x1 >= x0 and y1 >= y0 force; twice that is a safe margin for switching the
  // exact budget check on.
  t.slack = 2 * (int64_t(widest) + std::abs(box - plain) + 16);
}

template <class T>
int64_t bytes_of(const std::vector<T>& v) {
  return int64_t(v.capacity() * sizeof(T));
}

}  // namespace

Grammar::Grammar(std::unique_ptr<Tables> tables) : tables_(std::move(tables)) {}
Grammar::~Grammar() = default;

const GrammarStats& Grammar::stats() const { return tables_->stats; }
int32_t Grammar::end_token() const { return tables_->end_token; }
int32_t Grammar::logits_width() const { return tables_->logits_width; }

std::optional<int32_t> Grammar::atomic_token(std::string_view lexeme) const {
  auto it = tables_->atomic.find(std::string(lexeme));
  if (it == tables_->atomic.end()) return std::nullopt;
  return it->second;
}

std::shared_ptr<const Grammar> Grammar::compile(const Vocabulary& v, std::string_view end_token) {
  if (v.kinds.size() != v.bytes.size()) throw Error("vocabulary: bytes and kinds differ in length");
  if (int64_t(v.bytes.size()) > v.logits_width) {
    throw Error("vocabulary: " + std::to_string(v.bytes.size()) + " ids exceed the " +
                std::to_string(v.logits_width) + " logits");
  }
  if (!v.encode) throw Error("vocabulary: no encoder for forced text");
  auto t = std::make_unique<Tables>();
  t->logits_width = v.logits_width;
  t->encode = v.encode;
  // Added tokens that are lexemes of the language; the first id wins for a repeated content.
  std::unordered_map<std::string, int32_t> added;
  for (size_t id = 0; id < v.bytes.size(); ++id) {
    if (v.kinds[id] == TokenKind::kAdded || v.kinds[id] == TokenKind::kSpecial) {
      added.emplace(v.bytes[id], int32_t(id));
    }
  }
  std::vector<std::string> lexemes = {"<|box_start|>",   "<|box_end|>",  "<|kpt2d_start|>",
                                      "<|kpt2d_end|>",   "<|kpt3d_start|>", "<|kpt3d_end|>",
                                      std::string(end_token)};
  for (int j = 0; j < kJointCount; ++j) lexemes.push_back(joint_text(j));
  int atomic_bins = 0;
  for (int n = 0; n < 1000; ++n) {
    const std::string text = bin_text(n);
    if (auto it = added.find(text); it != added.end()) {
      t->atomic.emplace(text, it->second);
      ++atomic_bins;
    }
  }
  if (atomic_bins != 0 && atomic_bins != 1000) {
    throw Error("vocabulary: only " + std::to_string(atomic_bins) +
                " of the bins <0>..<999> are single tokens; all or none must be");
  }
  t->atomic_bins = atomic_bins == 1000;
  for (const std::string& text : lexemes) {
    if (auto it = added.find(text); it != added.end()) t->atomic.emplace(text, it->second);
  }
  auto end = t->atomic.find(std::string(end_token));
  if (end == t->atomic.end()) {
    throw Error("vocabulary: the end token " + std::string(end_token) + " is not an added token");
  }
  t->end_token = end->second;

  build_template(*t, std::string(end_token));
  compile_edges(*t, v);
  compute_distances(*t);

  GrammarStats& st = t->stats;
  st.states = int64_t(t->states.size());
  st.token_edges = int64_t(t->edge_token.size());
  for (size_t e = 0; e < t->edge_token.size(); ++e) st.constrained_edges += t->edge_event_count[e] > 0;
  int64_t template_bytes = 0;
  for (const TemplateState& s : t->states) template_bytes += bytes_of(s.edges) + int64_t(sizeof(s));
  st.table_bytes = template_bytes + bytes_of(t->edge_begin) + bytes_of(t->edge_token) +
                   bytes_of(t->edge_dest) + bytes_of(t->edge_event) +
                   bytes_of(t->edge_event_count) + bytes_of(t->edge_length) +
                   bytes_of(t->events) + bytes_of(t->constrained) + bytes_of(t->dist);
  return std::shared_ptr<const Grammar>(new Grammar(std::move(t)));
}

GrammarState::GrammarState(std::shared_ptr<const Grammar> grammar, const Request& request)
    : grammar_(std::move(grammar)),
      t_(grammar_->tables_.get()),
      any_order_(request.any_order),
      box_(request.box),
      budget_(request.max_new_tokens) {
  for (int j : request.joints) {
    if (j < 0 || j >= kJointCount) throw Error("unknown joint index " + std::to_string(j));
    if ((requested_ >> j) & 1u) {
      throw Error("joint " + std::string(kJointNames[size_t(j)]) + " is requested twice");
    }
    requested_ |= 1u << j;
    order_.push_back(uint8_t(j));
  }
  state_ = t_->start;
  shortest_answer_ = estimate(state_, context_);
  if (budget_ < shortest_answer_) {
    throw Error("max_new_tokens " + std::to_string(budget_) + " cannot hold the shortest valid " +
                "answer (" + std::to_string(shortest_answer_) + " tokens)");
  }
}

uint32_t GrammarState::available(int section, const Context& c) const {
  if (section == 0) {
    return box_ == BoxMode::kOn    ? 1u << kBox
           : box_ == BoxMode::kOff ? 1u << kNoBox
                                   : (1u << kBox) | (1u << kNoBox);
  }
  if (section == 2) return c.count3 < c.count2 ? 1u << c.order[c.count3] : 1u << kEnd;
  if (order_.empty()) return (kAllJoints & ~c.used) | (c.count2 > 0 ? 1u << kEnd : 0u);
  if (any_order_) {
    const uint32_t left = requested_ & ~c.used;
    return left ? left : 1u << kEnd;
  }
  return c.count2 < order_.size() ? 1u << order_[c.count2] : 1u << kEnd;
}

namespace {

int lower_bound_of(const GrammarState::Context& c, int slot) {
  return slot >= 2 ? c.box[size_t(slot - 2)] : 0;
}

int digits_of(int v) { return v < 10 ? 1 : v < 100 ? 2 : 3; }

constexpr int kPow10[4] = {1, 10, 100, 1000};

}  // namespace

bool GrammarState::apply_events(Context& c, const Event* events, uint32_t count) const {
  for (uint32_t k = 0; k < count; ++k) {
    const Event& e = events[k];
    switch (e.kind) {
      case kTrie:
        if (!(e.mask & available(e.where, c))) return false;
        break;
      case kCommit:
        if (!((available(e.where, c) >> e.value) & 1u)) return false;
        if (e.value != kEnd && e.where == 1) {
          c.used |= 1u << e.value;
          c.order[c.count2++] = uint8_t(e.value);
        } else if (e.value != kEnd && e.where == 2) {
          ++c.count3;
        }
        break;
      case kDigit: {
        const int digits = c.bin_digits + 1;
        const int value = c.bin_value * 10 + e.value;
        const int free = 3 - digits;
        const int largest = (digits == 1 && e.value == 0) ? 0 : value * kPow10[free] + kPow10[free] - 1;
        if (largest < lower_bound_of(c, e.where)) return false;
        c.bin_value = int16_t(value);
        c.bin_digits = int8_t(digits);
        break;
      }
      case kClose:
        if (c.bin_value < lower_bound_of(c, e.where)) return false;
        c.box[e.where] = c.bin_value;
        c.bin_value = 0;
        c.bin_digits = 0;
        break;
      case kBinValue:
        if (e.value < lower_bound_of(c, e.where)) return false;
        c.box[e.where] = int16_t(e.value);
        break;
      default:
        break;
    }
  }
  return true;
}

int64_t GrammarState::rest2(const Context& c) const {
  int64_t r = t_->end2 + t_->end3;
  for (uint32_t w = c.used; w; w &= w - 1) r += t_->entry3[size_t(std::countr_zero(w))];
  if (order_.empty()) {
    if (c.count2 == 0) {
      int64_t cheapest = std::numeric_limits<int64_t>::max();
      for (int j = 0; j < kJointCount; ++j) {
        cheapest = std::min<int64_t>(cheapest, t_->entry2[size_t(j)] + t_->entry3[size_t(j)]);
      }
      r += cheapest;
    }
  } else {
    for (uint32_t w = requested_ & ~c.used; w; w &= w - 1) {
      const int j = std::countr_zero(w);
      r += t_->entry2[size_t(j)] + t_->entry3[size_t(j)];
    }
  }
  return r;
}

int64_t GrammarState::rest3(const Context& c) const {
  int64_t r = t_->end3;
  for (int i = c.count3; i < c.count2; ++i) r += t_->entry3[c.order[size_t(i)]];
  return r;
}

// Tokens to the end of the box when the remaining bins are written one byte per token with the
// smallest digits the x0 <= x1, y0 <= y1 rule leaves (atomic bins: one token each).
int64_t GrammarState::box_rest(int32_t state, const Context& c) const {
  const Role& role = t_->states[size_t(state)].role;
  const int slot = role.slot;
  int64_t cost = t_->d(0, kBox, t_->after_box);
  if (t_->atomic_bins) return cost + (4 - slot);
  std::array<int, 4> value{};
  for (int i = 0; i < slot; ++i) value[size_t(i)] = c.box[size_t(i)];
  const int lower = slot >= 2 ? value[size_t(slot - 2)] : 0;
  if (role.phase <= 1) {
    cost += (role.phase == 0 ? 1 : 0) + digits_of(lower) + 1;
    value[size_t(slot)] = lower;
  } else {
    const int v = c.bin_value, nd = c.bin_digits;
    int extra = 0;
    if (role.phase != 2) {
      while (extra < 3 - nd && (extra == 0 ? v : v * kPow10[extra] + kPow10[extra] - 1) < lower) {
        ++extra;
      }
    }
    cost += extra + 1;
    value[size_t(slot)] = extra == 0 ? v : std::max(lower, v * kPow10[extra]);
  }
  for (int i = slot + 1; i < 4; ++i) {
    value[size_t(i)] = i >= 2 ? value[size_t(i - 2)] : 0;
    cost += 2 + digits_of(value[size_t(i)]);
  }
  return cost;
}

// Tokens of the shortest completion from (state, context) under the fixed policy of
// compute_distances: at a choice, the cheapest option the request allows.
int64_t GrammarState::estimate(int32_t state, const Context& c) const {
  if (state == t_->final_state) return 0;
  const Role& role = t_->states[size_t(state)].role;
  if (role.section >= 0) {
    int64_t best = std::numeric_limits<int32_t>::max();
    for (uint32_t w = role.mask & available(role.section, c); w; w &= w - 1) {
      const int o = std::countr_zero(w);
      const int64_t d = t_->d(role.section, o, state);
      if (d >= kFar) continue;
      int64_t after = 0;
      if (role.section == 0) {
        after = rest2(c);
      } else if (o == kEnd) {
        after = role.section == 1 ? rest3(c) : 0;
      } else {
        Context next = c;
        if (role.section == 1) {
          next.used |= 1u << o;
          next.order[next.count2++] = uint8_t(o);
          after = rest2(next);
        } else {
          ++next.count3;
          after = rest3(next);
        }
      }
      best = std::min(best, d + after);
    }
    return best;
  }
  const int section = role.post_section;
  const int option = role.post_option;
  if (section == 0) {
    if (role.slot >= 0) return box_rest(state, c) + rest2(c);
    return t_->d(0, option, state) + rest2(c);
  }
  if (option == kEnd) {
    return t_->d(section, kEnd, state) + (section == 1 ? rest3(c) : 0);
  }
  if (section == 1) return t_->d(1, c.order[size_t(c.count2 - 1)], state) + rest2(c);
  return t_->d(2, c.order[size_t(c.count3 - 1)], state) + rest3(c);
}

bool GrammarState::budget_tight() const {
  return budget_ - used_ < estimate(state_, context_) + t_->slack;
}

Allowed GrammarState::allowed() {
  const int32_t s = state_;
  if (s == t_->final_state) return Allowed{std::span<const int32_t>(&t_->end_token, 1), false};
  const uint32_t begin = t_->edge_begin[size_t(s)], end = t_->edge_begin[size_t(s) + 1];
  const bool tight = budget_tight();
  std::span<const int32_t> ids;
  if (!t_->constrained[size_t(s)] && !tight) {
    ids = std::span<const int32_t>(t_->edge_token.data() + begin, end - begin);
  } else {
    const int64_t left = budget_ - used_;
    scratch_.clear();
    for (uint32_t e = begin; e < end; ++e) {
      Context next = context_;
      if (t_->edge_event_count[e] &&
          !apply_events(next, t_->events.data() + t_->edge_event[e], t_->edge_event_count[e])) {
        continue;
      }
      if (tight && 1 + estimate(t_->edge_dest[e], next) > left) continue;
      scratch_.push_back(t_->edge_token[e]);
    }
    if (scratch_.empty()) throw Error("grammar: no token can continue the answer within the budget");
    ids = scratch_;
  }
  return Allowed{ids, int64_t(ids.size()) * 16 > t_->logits_width};
}

void GrammarState::advance(int32_t id) {
  if (state_ == t_->final_state) throw Error("grammar: the answer is already finished");
  const uint32_t begin = t_->edge_begin[size_t(state_)], end = t_->edge_begin[size_t(state_) + 1];
  const int32_t* first = t_->edge_token.data() + begin;
  const int32_t* last = t_->edge_token.data() + end;
  const int32_t* it = std::lower_bound(first, last, id);
  Context next = context_;
  const uint32_t e = uint32_t(it - t_->edge_token.data());
  if (it == last || *it != id ||
      !apply_events(next, t_->events.data() + t_->edge_event[e], t_->edge_event_count[e])) {
    throw Error("grammar: token " + std::to_string(id) + " is not allowed here");
  }
  if (1 + estimate(t_->edge_dest[e], next) > budget_ - used_) {
    throw Error("grammar: token " + std::to_string(id) +
                " leaves no room to close the answer within max_new_tokens");
  }
  state_ = t_->edge_dest[e];
  context_ = next;
  ++used_;
  forced_valid_ = false;
}

std::span<const int32_t> GrammarState::forced() {
  if (forced_valid_) return forced_;
  forced_valid_ = true;
  forced_.clear();
  // The forced text: follow the template while exactly one edge is open under the request.
  struct Piece {
    std::string bytes;  // a run of spelled text, or
    int32_t token = -1;  // one added token
  };
  std::vector<Piece> pieces;
  int32_t s = state_;
  Context c = context_;
  while (s != t_->final_state) {
    const TemplateEdge* only = nullptr;
    Context only_context;
    int open = 0;
    for (const TemplateEdge& e : t_->states[size_t(s)].edges) {
      Context next = c;
      if (e.event.kind != kNone && !apply_events(next, &e.event, 1)) continue;
      if (++open > 1) break;
      only = &e;
      only_context = next;
    }
    if (open != 1) break;
    if (only->byte >= 0) {
      if (pieces.empty() || pieces.back().token >= 0) pieces.push_back({});
      pieces.back().bytes.push_back(char(only->byte));
    } else {
      pieces.push_back({{}, only->token});
    }
    s = only->dest;
    c = only_context;
  }
  if (pieces.empty()) return forced_;
  const bool ends_at_choice = s != t_->final_state;

  // Spell it as the tokenizer would, and keep only what the automaton and the budget accept.
  std::vector<int32_t> spelled;
  for (const Piece& p : pieces) {
    if (p.token >= 0) {
      spelled.push_back(p.token);
    } else {
      const std::vector<int32_t> ids = t_->encode_cached(p.bytes);
      spelled.insert(spelled.end(), ids.begin(), ids.end());
    }
  }
  std::vector<int32_t> before;       // state before each accepted token
  std::vector<size_t> end_offset;    // bytes of the last spelled run covered after each token
  int32_t at = state_;
  Context context = context_;
  int64_t left = budget_ - used_;
  size_t run_bytes = 0;
  for (int32_t id : spelled) {
    const uint32_t begin = t_->edge_begin[size_t(at)], end = t_->edge_begin[size_t(at) + 1];
    const int32_t* first = t_->edge_token.data() + begin;
    const int32_t* last = t_->edge_token.data() + end;
    const int32_t* it = std::lower_bound(first, last, id);
    if (it == last || *it != id) break;
    const uint32_t e = uint32_t(it - t_->edge_token.data());
    Context next = context;
    if (!apply_events(next, t_->events.data() + t_->edge_event[e], t_->edge_event_count[e])) break;
    if (1 + estimate(t_->edge_dest[e], next) > left) break;
    run_bytes = t_->edge_length[e] == 0 ? 0 : run_bytes + t_->edge_length[e];
    before.push_back(at);
    end_offset.push_back(run_bytes);
    forced_.push_back(id);
    at = t_->edge_dest[e];
    context = next;
    --left;
  }
  // A longer token could start where the last spelled tokens start and run past the forced
  // text into the choice; forcing those tokens would rule it out, so leave them to the model.
  if (ends_at_choice && forced_.size() == spelled.size() && pieces.back().token < 0) {
    const size_t total = pieces.back().bytes.size();
    while (!forced_.empty()) {
      const size_t k = forced_.size() - 1;
      const uint32_t e_len = [&] {
        const uint32_t begin = t_->edge_begin[size_t(before[k])];
        const uint32_t end = t_->edge_begin[size_t(before[k]) + 1];
        return uint32_t(std::lower_bound(t_->edge_token.data() + begin, t_->edge_token.data() + end,
                                         forced_[k]) - t_->edge_token.data());
      }();
      if (t_->edge_length[e_len] == 0) break;
      const size_t remaining = total - (end_offset[k] - t_->edge_length[e_len]);
      bool spans = false;
      for (uint32_t e = t_->edge_begin[size_t(before[k])]; e < t_->edge_begin[size_t(before[k]) + 1]; ++e) {
        spans = spans || t_->edge_length[e] > remaining;
      }
      if (!spans) break;
      forced_.pop_back();
    }
  }
  return forced_;
}

bool GrammarState::finished() const { return state_ == t_->final_state; }
int64_t GrammarState::tokens_used() const { return used_; }
int64_t GrammarState::tokens_left() const { return budget_ - used_; }
int64_t GrammarState::shortest_completion() const { return estimate(state_, context_); }

std::vector<int> GrammarState::joints_written() const {
  return std::vector<int>(context_.order.begin(), context_.order.begin() + context_.count2);
}

void mask_logits(std::span<float> logits, std::span<const int32_t> allowed) {
  size_t next = 0;
  for (int32_t id : allowed) {
    std::fill(logits.begin() + ptrdiff_t(next), logits.begin() + id,
              -std::numeric_limits<float>::infinity());
    next = size_t(id) + 1;
  }
  std::fill(logits.begin() + ptrdiff_t(next), logits.end(), -std::numeric_limits<float>::infinity());
}

int32_t argmax_allowed(std::span<const float> logits, std::span<const int32_t> allowed) {
  if (allowed.empty()) throw Error("argmax over an empty allowed set");
  int32_t best = allowed[0];
  for (int32_t id : allowed) {
    if (logits[size_t(id)] > logits[size_t(best)]) best = id;
  }
  return best;
}

int32_t argmax_sparse(std::span<const float> values, std::span<const int32_t> ids) {
  if (ids.empty() || values.size() != ids.size()) throw Error("argmax_sparse: bad sizes");
  size_t best = 0;
  for (size_t i = 1; i < ids.size(); ++i) {
    if (values[i] > values[best]) best = i;
  }
  return ids[best];
}

std::vector<int16_t> bin_values(const Grammar& grammar) {
  std::vector<int16_t> value(size_t(grammar.logits_width()), -1);
  for (int n = 0; n < 1000; ++n) {
    // Appended piece by piece: GCC 12 warns (-Wrestrict, a known false positive) on "<" + ... + ">".
    std::string lexeme(1, '<');
    lexeme += std::to_string(n);
    lexeme += '>';
    if (auto id = grammar.atomic_token(lexeme)) value[size_t(*id)] = int16_t(n);
  }
  return value;
}

int32_t median_bin(std::span<const float> values, std::span<const int32_t> ids,
                   std::span<const int16_t> bin_value) {
  if (ids.empty() || values.size() != ids.size()) throw Error("median_bin: bad sizes");
  std::vector<std::pair<int16_t, size_t>> order(ids.size());
  for (size_t i = 0; i < ids.size(); ++i) {
    const int32_t id = ids[i];
    if (id < 0 || size_t(id) >= bin_value.size() || bin_value[size_t(id)] < 0) {
      throw Error("median_bin: id " + std::to_string(id) + " is not a bin token");
    }
    order[i] = {bin_value[size_t(id)], i};
  }
  std::sort(order.begin(), order.end());
  const float top = *std::max_element(values.begin(), values.end());
  double total = 0;
  for (float v : values) total += std::exp(double(v) - top);
  double cumulative = 0;
  for (const auto& [value, i] : order) {
    cumulative += std::exp(double(values[i]) - top);
    if (cumulative >= 0.5 * total) return ids[i];
  }
  return ids[order.back().second];
}

}  // namespace taihri::grammar
