// Compiling the TAIHRI answer language against one vocabulary (grammar.h).
#include "runtime/decode/grammar.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <mutex>
#include <string>
#include <unordered_map>
#include <utility>

#include "runtime/decode/grammar_tables.h"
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
int Grammar::leading_digit(int32_t id) const { return tables_->leading_digit[size_t(id)]; }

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
  t->leading_digit.assign(size_t(v.logits_width), -1);
  for (size_t id = 0; id < v.bytes.size(); ++id) {
    const std::string& b = v.bytes[id];
    if (v.kinds[id] == TokenKind::kOrdinary && !b.empty() && b[0] >= '0' && b[0] <= '9') {
      t->leading_digit[id] = int8_t(b[0] - '0');
    }
  }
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
                   bytes_of(t->edge_event_count) + bytes_of(t->edge_length) + bytes_of(t->leading_digit) +
                   bytes_of(t->events) + bytes_of(t->constrained) + bytes_of(t->dist);
  return std::shared_ptr<const Grammar>(new Grammar(std::move(t)));
}

}  // namespace taihri::grammar
