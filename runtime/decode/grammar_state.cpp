// One answer decoded under a compiled Grammar: allowed ids, forced runs, the token budget; and
// the choice of an allowed id from logits.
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

namespace taihri::grammar {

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
int GrammarState::bin_digits() const {
  // Role phases of a spelled bin (grammar_compile.cpp, Builder::bin): 1 after '<', 2 after a
  // leading 0, 3..5 after 1..3 digits.
  switch (t_->states[size_t(state_)].role.phase) {
    case 1: return 0;
    case 2: case 3: return 1;
    case 4: return 2;
    case 5: return 3;
    default: return -1;
  }
}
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

}  // namespace taihri::grammar
