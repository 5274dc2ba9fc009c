// Constrained-decoding cost per decode step against full-width logits rows (151,936 for the
// Qwen3 vocabularies, 152,704 for the TAIHRI one), per vocabulary kind: the allowed ids, the
// greedy pick among them and the transition (mean and p99 per step as counters), the
// jump-forward query, a dense mask of the whole row for comparison, and the session-start
// compile.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <random>

#include "runtime/decode/grammar.h"
#include "tokenizer/tokenizer.h"

namespace {

using namespace taihri::grammar;

enum class Kind { kStock, kTaihri, kRex };

std::string shared(const std::string& relative) { return std::string(TAIHRI_SHARED_DIR) + "/" + relative; }

Vocabulary load(Kind kind) {
  if (kind == Kind::kTaihri) {
    return vocabulary_from_tokenizer(taihri::tok::Tokenizer::from_json_file(shared("tokenizer/tokenizer_taihri.json")),
                                     152704);
  }
  Vocabulary v = vocabulary_from_tokenizer(
      taihri::tok::Tokenizer::from_json_file(shared("tokenizer/tokenizer.json")), 151936);
  if (kind == Kind::kRex) {
    for (int n = 0; n < 1000; ++n) {
      std::string bin = "<";
      bin.append(std::to_string(n)).append(">");
      v.bytes[size_t(150643 + n)] = bin;
      v.kinds[size_t(150643 + n)] = TokenKind::kAdded;
    }
  }
  return v;
}

const Vocabulary& vocabulary(Kind kind) {
  static std::map<Kind, Vocabulary> cache;
  auto it = cache.find(kind);
  if (it == cache.end()) it = cache.emplace(kind, load(kind)).first;
  return it->second;
}

const std::shared_ptr<const Grammar>& grammar(Kind kind) {
  static std::map<Kind, std::shared_ptr<const Grammar>> cache;
  auto it = cache.find(kind);
  if (it == cache.end()) it = cache.emplace(kind, Grammar::compile(vocabulary(kind))).first;
  return it->second;
}

// Eight random logits rows, used in turn, so that greedy picks vary between steps.
const std::vector<std::vector<float>>& rows(int32_t width) {
  static std::map<int32_t, std::vector<std::vector<float>>> cache;
  auto it = cache.find(width);
  if (it == cache.end()) {
    std::mt19937 rng(42);
    std::normal_distribution<float> normal;
    std::vector<std::vector<float>> r(8, std::vector<float>(size_t(width)));
    for (auto& row : r) {
      for (float& x : row) x = normal(rng);
    }
    it = cache.emplace(width, std::move(r)).first;
  }
  return it->second;
}

Request free_request() {
  Request r;
  r.max_new_tokens = 4096;
  return r;
}

// One iteration decodes one whole answer; every sampled step is timed on its own.
void BM_GrammarStep(benchmark::State& state, Kind kind) {
  const auto& g = grammar(kind);
  const auto& logits = rows(g->logits_width());
  std::vector<double> step_ns;
  int64_t steps = 0, allowed_total = 0;
  size_t turn = 0;
  for (auto _ : state) {
    GrammarState s(g, free_request());
    while (!s.finished()) {
      const std::vector<float>& row = logits[turn++ % logits.size()];
      const auto t0 = std::chrono::steady_clock::now();
      const Allowed allowed = s.allowed();
      const int32_t pick = argmax_allowed(row, allowed.ids);
      s.advance(pick);
      const auto t1 = std::chrono::steady_clock::now();
      step_ns.push_back(double(std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count()));
      allowed_total += int64_t(allowed.ids.size());
      ++steps;
    }
  }
  std::sort(step_ns.begin(), step_ns.end());
  double sum = 0;
  for (double x : step_ns) sum += x;
  state.counters["mean_us"] = sum / double(step_ns.size()) / 1000.0;
  state.counters["p99_us"] = step_ns[std::min(step_ns.size() - 1, size_t(0.99 * double(step_ns.size())))] / 1000.0;
  state.counters["steps_per_answer"] = double(steps) / double(state.iterations());
  state.counters["mean_allowed"] = double(allowed_total) / double(steps);
  state.counters["table_KiB"] = double(g->stats().table_bytes) / 1024.0;
}

// The jump-forward query after each sampled token, with the forced run taken.
void BM_GrammarForced(benchmark::State& state, Kind kind) {
  const auto& g = grammar(kind);
  const auto& logits = rows(g->logits_width());
  std::vector<double> query_ns;
  size_t turn = 0;
  int64_t forced_tokens = 0;
  for (auto _ : state) {
    GrammarState s(g, free_request());
    while (!s.finished()) {
      const auto t0 = std::chrono::steady_clock::now();
      const std::span<const int32_t> forced = s.forced();
      const auto t1 = std::chrono::steady_clock::now();
      query_ns.push_back(double(std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count()));
      if (!forced.empty()) {
        const std::vector<int32_t> run(forced.begin(), forced.end());
        for (int32_t id : run) s.advance(id);
        forced_tokens += int64_t(run.size());
        continue;
      }
      const Allowed allowed = s.allowed();
      s.advance(argmax_allowed(logits[turn++ % logits.size()], allowed.ids));
    }
  }
  std::sort(query_ns.begin(), query_ns.end());
  double sum = 0;
  for (double x : query_ns) sum += x;
  state.counters["mean_us"] = sum / double(query_ns.size()) / 1000.0;
  state.counters["p99_us"] = query_ns[std::min(query_ns.size() - 1, size_t(0.99 * double(query_ns.size())))] / 1000.0;
  state.counters["forced_per_answer"] = double(forced_tokens) / double(state.iterations());
}

// For comparison: writing -inf over the whole row, what a dense mask costs per step.
void BM_GrammarDenseMask(benchmark::State& state, Kind kind) {
  const auto& g = grammar(kind);
  std::vector<float> row = rows(g->logits_width())[0];
  GrammarState s(g, free_request());
  const std::vector<int32_t> ids(s.allowed().ids.begin(), s.allowed().ids.end());
  for (auto _ : state) {
    mask_logits(row, ids);
    benchmark::DoNotOptimize(row.data());
    benchmark::ClobberMemory();
  }
}

void BM_GrammarCompile(benchmark::State& state, Kind kind) {
  const Vocabulary& v = vocabulary(kind);
  for (auto _ : state) benchmark::DoNotOptimize(Grammar::compile(v));
}

#define TAIHRI_GRAMMAR_BENCH(fn)                                                \
  BENCHMARK_CAPTURE(fn, stock, Kind::kStock)->Unit(benchmark::kMicrosecond);   \
  BENCHMARK_CAPTURE(fn, taihri, Kind::kTaihri)->Unit(benchmark::kMicrosecond); \
  BENCHMARK_CAPTURE(fn, rex, Kind::kRex)->Unit(benchmark::kMicrosecond)

TAIHRI_GRAMMAR_BENCH(BM_GrammarStep);
TAIHRI_GRAMMAR_BENCH(BM_GrammarForced);
TAIHRI_GRAMMAR_BENCH(BM_GrammarDenseMask);
TAIHRI_GRAMMAR_BENCH(BM_GrammarCompile);

}  // namespace
