// Exhaustive mask checks: along random walks through the language, every id of the logits row
// is allowed by the grammar exactly when the test's own matcher (oracle.h) says that appending
// its text keeps a valid prefix. Plus the fixed facts: padded and unnamed special ids are never
// allowed, canonical answers are accepted and forced text is their canonical spelling.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "oracle.h"
#include "runtime/decode/bin_distribution.h"
#include "taihri/error.h"
#include "tokenizer/tokenizer.h"
#include "vocabularies.h"

namespace taihri::grammar::test {
namespace {

const std::string kEnd = "<|im_end|>";

struct Mode {
  const char* name;
  Request request;
};

std::vector<Mode> modes() {
  Request free_any;
  Request ordered;
  ordered.joints = {16, 18, 20};
  ordered.box = BoxMode::kOff;
  Request any_order;
  any_order.joints = {1, 2, 15};
  any_order.any_order = true;
  any_order.box = BoxMode::kOn;
  return {{"free_box_optional", free_any}, {"ordered_box_off", ordered}, {"any_order_box_on", any_order}};
}

bool contains(std::span<const int32_t> ids, int32_t id) {
  return std::binary_search(ids.begin(), ids.end(), id);
}

// Walks `walks` random answers; at every `check_every`-th step (and the first) compares the mask
// over `ids_to_check` with the oracle. Returns the number of (prefix, id) pairs compared.
int64_t compare_masks(const Vocabulary& v, const std::shared_ptr<const Grammar>& g, const Mode& mode,
                      int walks, uint32_t seed, const std::vector<int32_t>& ids_to_check,
                      size_t check_every = 1) {
  const std::set<std::string> atomic = atomic_lexemes(v, kEnd);
  std::mt19937 rng(seed);
  int64_t compared = 0;
  for (int w = 0; w < walks; ++w) {
    Request request = mode.request;
    request.max_new_tokens = 100000;
    GrammarState state(g, request);
    std::vector<int32_t> prefix;
    while (!state.finished()) {
      const Allowed allowed = state.allowed();
      const std::vector<int32_t> ids(allowed.ids.begin(), allowed.ids.end());
      EXPECT_FALSE(ids.empty());
      const bool check = prefix.size() % check_every == 0;
      const auto prefix_units = units_of(v, prefix);
      // Valid prefixes are closed under truncation, so an ordinary token whose first byte
      // already fails is invalid; the 256 one-byte extensions are asked once per step.
      std::array<int8_t, 256> first_byte_ok;
      first_byte_ok.fill(-1);
      const auto byte_ok = [&](char c) {
        int8_t& known = first_byte_ok[uint8_t(c)];
        if (known < 0) {
          std::vector<Unit> units = *prefix_units;
          units.push_back(Unit{false, c, {}});
          known = is_valid_prefix(units, request, atomic, kEnd) ? 1 : 0;
        }
        return known == 1;
      };
      for (int32_t id : check ? ids_to_check : std::vector<int32_t>{}) {
        const bool ordinary = id < int32_t(v.bytes.size()) && v.kinds[size_t(id)] == TokenKind::kOrdinary;
        bool valid = false;
        if (!ordinary || byte_ok(v.bytes[size_t(id)][0])) {
          std::vector<int32_t> extended = prefix;
          extended.push_back(id);
          const auto units = units_of(v, extended);
          valid = units && is_valid_prefix(*units, request, atomic, kEnd);
        }
        if (valid != contains(ids, id)) {
          ADD_FAILURE() << mode.name << " walk " << w << " step " << prefix.size() << ": id " << id
                        << " (" << (id < int32_t(v.bytes.size()) ? v.bytes[size_t(id)] : "<none>")
                        << ") oracle " << valid << " mask " << contains(ids, id);
          return compared;
        }
        ++compared;
      }
      // Every other step heads for the nearest end, so that walks stay short and still visit
      // every section.
      int32_t next = ids[rng() % ids.size()];
      if (rng() % 2) {
        int64_t nearest = std::numeric_limits<int64_t>::max();
        for (int32_t id : ids) {
          GrammarState probe = state;
          probe.advance(id);
          if (probe.shortest_completion() < nearest) {
            nearest = probe.shortest_completion();
            next = id;
          }
        }
      }
      prefix.push_back(next);
      state.advance(next);
    }
    EXPECT_EQ(prefix.back(), g->end_token());
  }
  return compared;
}

std::vector<int32_t> all_ids(const Vocabulary& v) {
  std::vector<int32_t> ids(size_t(v.logits_width));
  for (int32_t i = 0; i < v.logits_width; ++i) ids[size_t(i)] = i;
  return ids;
}

class TinyMasks : public ::testing::TestWithParam<Kind> {};

TEST_P(TinyMasks, MaskEqualsOracleOnEveryId) {
  const Vocabulary v = tiny_vocabulary(GetParam());
  const auto g = Grammar::compile(v);
  // The atomic vocabularies have 1,000 bin tokens, so they get fewer walks.
  const int walks = GetParam() == Kind::kStock ? 6 : 2;
  int64_t compared = 0;
  for (const Mode& mode : modes()) compared += compare_masks(v, g, mode, walks, 7, all_ids(v));
  EXPECT_GT(compared, 5000);
  RecordProperty("pairs_compared", std::to_string(compared));
}

INSTANTIATE_TEST_SUITE_P(Kinds, TinyMasks, ::testing::Values(Kind::kStock, Kind::kTaihri, Kind::kRex),
                         [](const auto& info) { return std::string(kind_name(info.param)); });

class RealMasks : public ::testing::TestWithParam<Kind> {};

// On the 151k vocabularies only ids that could matter are run through the oracle: added tokens
// and ordinary tokens made only of bytes that occur in answers, at every fourth step; every
// other id must be masked at every step.
TEST_P(RealMasks, MaskEqualsOracleOnEveryId) {
  const Vocabulary& v = vocabulary(GetParam());
  std::set<char> answer_bytes;
  for (const char* s : {"<|box_start|><|box_end|><|kpt2d_start|><|kpt2d_end|><|kpt3d_start|>",
                        "<|kpt3d_end|><|im_end|><>, 0123456789"}) {
    answer_bytes.insert(s, s + std::strlen(s));
  }
  for (std::string_view name : kJointNames) answer_bytes.insert(name.begin(), name.end());
  std::vector<int32_t> candidates, never;
  for (int32_t id = 0; id < v.logits_width; ++id) {
    const bool ordinary = id < int32_t(v.bytes.size()) && v.kinds[size_t(id)] == TokenKind::kOrdinary;
    const bool added = id < int32_t(v.bytes.size()) && (v.kinds[size_t(id)] == TokenKind::kAdded ||
                                                         v.kinds[size_t(id)] == TokenKind::kSpecial);
    const std::string& b = id < int32_t(v.bytes.size()) ? v.bytes[size_t(id)] : std::string();
    const bool plausible = added || (ordinary && !b.empty() &&
                                     std::all_of(b.begin(), b.end(), [&](char c) { return answer_bytes.count(c); }));
    (plausible ? candidates : never).push_back(id);
  }
  int64_t compared = 0;
  for (const Mode& mode : modes()) {
    compared += compare_masks(v, grammar(GetParam()), mode, 1, 11, candidates, 4);
    // Ids the oracle was not asked about are never allowed anywhere on a walk.
    Request request = mode.request;
    GrammarState state(grammar(GetParam()), request);
    while (!state.finished()) {
      const Allowed allowed = state.allowed();
      for (int32_t id : allowed.ids) {
        ASSERT_FALSE(std::binary_search(never.begin(), never.end(), id)) << id;
      }
      state.advance(allowed.ids[allowed.ids.size() / 2]);
    }
  }
  RecordProperty("pairs_compared", std::to_string(compared));
  RecordProperty("candidate_ids", std::to_string(candidates.size()));
}

INSTANTIATE_TEST_SUITE_P(Kinds, RealMasks, ::testing::Values(Kind::kStock, Kind::kTaihri, Kind::kRex),
                         [](const auto& info) { return std::string(kind_name(info.param)); });

std::string canonical_answer(bool box) {
  std::string s = box ? "<|box_start|><12><40><310><977><|box_end|> " : "";
  s += "<|kpt2d_start|> <|left_shoulder|> <261>, <630> <|left_elbow|> <0>, <999> "
       "<|left_wrist|> <100>, <7> <|kpt2d_end|> <|kpt3d_start|> <|left_shoulder|> <394>, <559>, "
       "<416> <|left_elbow|> <10>, <20>, <30> <|left_wrist|> <999>, <0>, <5> <|kpt3d_end|><|im_end|>";
  return s;
}

// The canonical answer, encoded by the real tokenizer, is accepted token by token, and wherever
// the grammar forces tokens they are exactly the tokenizer's next ids.
TEST(RealVocabularies, CanonicalAnswerIsAcceptedAndForcedTextIsCanonical) {
  const auto stock = tok::Tokenizer::from_json_file(std::string(TAIHRI_SHARED_DIR) + "/tokenizer/tokenizer.json");
  const auto taihri = tok::Tokenizer::from_json_file(std::string(TAIHRI_SHARED_DIR) + "/tokenizer/tokenizer_taihri.json");
  for (Kind kind : {Kind::kStock, Kind::kTaihri}) {
    for (bool box : {false, true}) {
      const std::vector<int32_t> ids = (kind == Kind::kStock ? stock : taihri).encode(canonical_answer(box));
      for (bool ordered : {false, true}) {
        Request request;
        if (ordered) request.joints = {16, 18, 20};
        GrammarState state(grammar(kind), request);
        int64_t forced_total = 0;
        for (size_t i = 0; i < ids.size(); ++i) {
          const std::span<const int32_t> forced = state.forced();
          ASSERT_LE(i + forced.size(), ids.size());
          for (size_t k = 0; k < forced.size(); ++k) {
            ASSERT_EQ(forced[k], ids[i + k]) << kind_name(kind) << " position " << i + k;
          }
          forced_total += int64_t(forced.size());
          ASSERT_TRUE(contains(state.allowed().ids, ids[i])) << kind_name(kind) << " position " << i;
          state.advance(ids[i]);
        }
        EXPECT_TRUE(state.finished());
        EXPECT_GT(forced_total, 0);
        EXPECT_EQ(state.joints_written(), (std::vector<int>{16, 18, 20}));
      }
    }
  }
}

TEST(RealVocabularies, PaddedAndUnnamedSpecialIdsAreNeverAllowed) {
  for (Kind kind : {Kind::kStock, Kind::kTaihri, Kind::kRex}) {
    const Vocabulary& v = vocabulary(kind);
    const std::set<std::string> atomic = atomic_lexemes(v, kEnd);
    std::mt19937 rng(3);
    for (int walk = 0; walk < 20; ++walk) {
      GrammarState state(grammar(kind), Request{});
      while (!state.finished()) {
        const Allowed allowed = state.allowed();
        for (int32_t id : allowed.ids) {
          ASSERT_LT(id, int32_t(v.bytes.size()));
          ASSERT_NE(v.kinds[size_t(id)], TokenKind::kUndefined);
          if (v.kinds[size_t(id)] != TokenKind::kOrdinary) {
            ASSERT_TRUE(atomic.count(v.bytes[size_t(id)]));
          }
        }
        state.advance(allowed.ids[rng() % allowed.ids.size()]);
      }
    }
  }
}

TEST(GrammarState, AfterTheLastSectionOnlyTheEndTokenIsAllowed) {
  const auto g = grammar(Kind::kTaihri);
  Request request;
  request.joints = {0};
  request.box = BoxMode::kOff;
  GrammarState state(g, request);
  const auto kpt3d_end = *g->atomic_token("<|kpt3d_end|>");
  while (true) {
    const Allowed allowed = state.allowed();
    const int32_t id = allowed.ids[0];
    state.advance(id);
    if (id == kpt3d_end) break;
  }
  const Allowed after = state.allowed();
  ASSERT_EQ(after.ids.size(), 1u);
  EXPECT_EQ(after.ids[0], g->end_token());
  state.advance(g->end_token());
  EXPECT_TRUE(state.finished());
  EXPECT_EQ(state.allowed().ids[0], g->end_token());
  EXPECT_THROW(state.advance(g->end_token()), Error);
}

TEST(GrammarState, RejectsBadRequestsAndTokens) {
  const auto g = grammar(Kind::kTaihri);
  Request unknown;
  unknown.joints = {22};
  EXPECT_THROW(GrammarState(g, unknown), Error);
  Request twice;
  twice.joints = {3, 3};
  EXPECT_THROW(GrammarState(g, twice), Error);
  Request tiny;
  tiny.max_new_tokens = 5;
  EXPECT_THROW(GrammarState(g, tiny), Error);
  GrammarState state(g, Request{});
  EXPECT_THROW(state.advance(*g->atomic_token("<|kpt3d_start|>")), Error);
  EXPECT_THROW(state.advance(151700 + 5000), Error);
}

TEST(Compile, RejectsVocabulariesItCannotServe) {
  Vocabulary no_end = tiny_vocabulary(Kind::kStock);
  for (size_t id = 0; id < no_end.bytes.size(); ++id) {
    if (no_end.bytes[id] == kEnd) no_end.kinds[id] = TokenKind::kOrdinary;
  }
  EXPECT_THROW(Grammar::compile(no_end), Error);
  Vocabulary some_bins = tiny_vocabulary(Kind::kStock);
  some_bins.bytes.push_back("<5>");
  some_bins.kinds.push_back(TokenKind::kAdded);
  EXPECT_THROW(Grammar::compile(some_bins), Error);
  Vocabulary narrow = tiny_vocabulary(Kind::kStock);
  narrow.logits_width = int32_t(narrow.bytes.size()) - 1;
  EXPECT_THROW(Grammar::compile(narrow), Error);
  Vocabulary no_digit = tiny_vocabulary(Kind::kStock);
  no_digit.kinds[size_t('7' - 32)] = TokenKind::kUndefined;
  EXPECT_THROW(Grammar::compile(no_digit), Error);
}

TEST(Compile, AtomicLexemesFollowTheVocabulary) {
  EXPECT_EQ(grammar(Kind::kTaihri)->atomic_token("<|left_wrist|>"), 151693);
  EXPECT_EQ(grammar(Kind::kTaihri)->atomic_token("<261>"), 151956);
  EXPECT_EQ(grammar(Kind::kStock)->atomic_token("<|left_wrist|>"), std::nullopt);
  EXPECT_EQ(grammar(Kind::kStock)->atomic_token("<|box_start|>"), 151648);
  EXPECT_EQ(grammar(Kind::kRex)->atomic_token("<0>"), 150643);
  EXPECT_EQ(grammar(Kind::kRex)->atomic_token("<999>"), 151642);
  for (Kind kind : {Kind::kStock, Kind::kTaihri, Kind::kRex}) {
    EXPECT_EQ(grammar(kind)->end_token(), 151645);
  }
}

TEST(Masks, DenseMaskMatchesSparsePick) {
  std::mt19937 rng(5);
  std::normal_distribution<float> normal;
  std::vector<float> logits(kQwenLogits);
  for (float& x : logits) x = normal(rng);
  const std::vector<int32_t> allowed = {3, 99, 151000, 151935};
  std::vector<float> masked = logits;
  mask_logits(masked, allowed);
  const int32_t dense = int32_t(std::max_element(masked.begin(), masked.end()) - masked.begin());
  EXPECT_EQ(dense, argmax_allowed(logits, allowed));
  std::vector<float> rows;
  for (int32_t id : allowed) rows.push_back(logits[size_t(id)]);
  EXPECT_EQ(dense, argmax_sparse(rows, allowed));
  for (int32_t id = 0; id < kQwenLogits; ++id) {
    if (!contains(allowed, id)) {
      ASSERT_TRUE(std::isinf(masked[size_t(id)])) << id;
    }
  }
}

TEST(Masks, DenseFlagOnNarrowLogits) {
  // In the tiny vocabulary a digit choice allows 10 of about 150 ids: masking the full row is
  // cheaper than computing those rows one by one.
  const auto g = Grammar::compile(tiny_vocabulary(Kind::kStock));
  Request request;
  request.joints = {15};
  request.box = BoxMode::kOff;
  GrammarState state(g, request);
  bool saw_dense = false;
  while (!state.finished()) {
    const Allowed allowed = state.allowed();
    saw_dense = saw_dense || allowed.dense;
    state.advance(allowed.ids.back());
  }
  EXPECT_TRUE(saw_dense);
  GrammarState real(grammar(Kind::kStock), request);
  while (!real.finished()) {
    const Allowed allowed = real.allowed();
    EXPECT_FALSE(allowed.dense);
    real.advance(allowed.ids.front());
  }
}

TEST(Budget, TightestBudgetStillCloses) {
  for (Kind kind : {Kind::kStock, Kind::kTaihri, Kind::kRex}) {
    for (const Mode& mode : modes()) {
      Request request = mode.request;
      const int64_t shortest = GrammarState(grammar(kind), request).shortest_answer();
      request.max_new_tokens = shortest;
      std::mt19937 rng(9);
      for (int walk = 0; walk < 50; ++walk) {
        GrammarState state(grammar(kind), request);
        while (!state.finished()) {
          const Allowed allowed = state.allowed();
          state.advance(allowed.ids[rng() % allowed.ids.size()]);
        }
        EXPECT_LE(state.tokens_used(), shortest) << kind_name(kind) << " " << mode.name;
      }
      request.max_new_tokens = shortest - 1;
      EXPECT_THROW(GrammarState(grammar(kind), request), Error);
    }
  }
}

TEST(Stats, TablesAreSmall) {
  for (Kind kind : {Kind::kStock, Kind::kTaihri, Kind::kRex}) {
    const GrammarStats& s = grammar(kind)->stats();
    std::printf("grammar %s: %lld states, %lld token edges (%lld request-dependent), %.1f KiB\n",
                kind_name(kind), (long long)s.states, (long long)s.token_edges,
                (long long)s.constrained_edges, double(s.table_bytes) / 1024.0);
    EXPECT_LT(s.table_bytes, 4 << 20);
  }
}

TEST(BinDecoding, BinValuesFollowTheWholeBinTokens) {
  const std::vector<int16_t> taihri = bin_values(*grammar(Kind::kTaihri));
  ASSERT_EQ(int64_t(taihri.size()), grammar(Kind::kTaihri)->logits_width());
  EXPECT_EQ(taihri[151956], 261);
  EXPECT_EQ(std::count_if(taihri.begin(), taihri.end(), [](int16_t v) { return v >= 0; }), 1000);
  EXPECT_EQ(taihri[151693], -1);  // <|left_wrist|>
  const std::vector<int16_t> rex = bin_values(*grammar(Kind::kRex));
  EXPECT_EQ(rex[150643], 0);
  EXPECT_EQ(rex[151642], 999);
  const std::vector<int16_t> stock = bin_values(*grammar(Kind::kStock));
  EXPECT_EQ(std::count(stock.begin(), stock.end(), int16_t(-1)), grammar(Kind::kStock)->logits_width());
}

TEST(BinDecoding, MedianStaysInTheBodyOfASpreadDistribution) {
  const std::vector<int16_t> value = bin_values(*grammar(Kind::kTaihri));
  const int32_t bin0 = *grammar(Kind::kTaihri)->atomic_token("<0>");
  std::vector<int32_t> ids;
  for (int32_t id = 0; id < int32_t(value.size()); ++id) {
    if (value[size_t(id)] >= 0) ids.push_back(id);
  }
  ASSERT_EQ(ids.size(), 1000u);
  for (int n = 0; n < 1000; ++n) ASSERT_EQ(value[size_t(ids[size_t(n)])], n);
  // 30% on the border bin 0, 70% spread evenly over bins 400..599: the argmax is the border, the
  // median the bin where the cumulative mass reaches one half (0.3 + 58 * 0.0035 at bin 457).
  std::vector<float> logits(1000, -1e9f);
  logits[0] = std::log(0.30f);
  for (int n = 400; n < 600; ++n) logits[size_t(n)] = std::log(0.70f / 200);
  EXPECT_EQ(argmax_sparse(logits, ids), bin0);
  const auto median = [&](std::span<const float> v, std::span<const int32_t> of) {
    return median_of(whole_bin_softmax(v, of, value));
  };
  EXPECT_EQ(median(logits, ids), 457);
  // A symmetric single mode: median = argmax.
  for (int n = 0; n < 1000; ++n) logits[size_t(n)] = -0.5f * float((n - 612) * (n - 612)) / 25.0f;
  EXPECT_EQ(ids[size_t(median(logits, ids))], argmax_sparse(logits, ids));
  // The order of the ids does not matter; a subset is its own distribution.
  std::vector<int32_t> some = {ids[900], ids[10], ids[500]};
  const std::vector<float> some_logits = {0.0f, 0.0f, 0.0f};
  EXPECT_EQ(median(some_logits, some), 500);
  const std::vector<int32_t> not_bins = {151693, ids[3]};
  EXPECT_THROW(median(std::vector<float>{0.0f, 0.0f}, not_bins), Error);
  EXPECT_THROW(median(std::vector<float>{0.0f}, some), Error);
}

}  // namespace
}  // namespace taihri::grammar::test
