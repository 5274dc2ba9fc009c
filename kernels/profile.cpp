#include "kernels/profile.h"

#include <algorithm>
#include <atomic>
#include <mutex>
#include <utility>

namespace taihri::profile {
namespace {

std::atomic<bool> g_enabled{false};
thread_local Scope* t_innermost = nullptr;

struct Totals {
  std::mutex mu;
  std::vector<Stage> stages;
  std::vector<Part> parts;
};

Totals& totals() {
  static Totals t;
  return t;
}

template <class T>
T& entry(std::vector<T>& list, const char* name) {
  for (T& e : list) {
    if (e.name == name) return e;
  }
  list.push_back(T{});
  list.back().name = name;
  return list.back();
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

void set_enabled(bool on) { g_enabled.store(on, std::memory_order_relaxed); }
bool enabled() { return g_enabled.load(std::memory_order_relaxed); }

Scope::Scope(const char* name) {
  if (!enabled()) return;
  name_ = name;
  parent_ = t_innermost;
  t_innermost = this;
  start_ = std::chrono::steady_clock::now();
}

void Scope::close() {
  if (!name_) return;
  const double elapsed = seconds_since(start_);
  const double own = std::max(0.0, elapsed - inner_seconds_);
  t_innermost = parent_;
  if (parent_) parent_->inner_seconds_ += elapsed;
  Totals& t = totals();
  std::lock_guard lock(t.mu);
  Stage& s = entry(t.stages, std::exchange(name_, nullptr));
  s.calls += 1;
  s.seconds += own;
  s.ops += ops_;
  s.busy_seconds += pool_task_seconds_ + std::max(0.0, own - pool_wall_seconds_);
  s.threads = std::max(s.threads, threads_);
}

void add_ops(double ops) {
  if (t_innermost) t_innermost->ops_ += ops;
}

void add_pool_job(double wall_seconds, double task_seconds, int threads) {
  if (!t_innermost) return;
  t_innermost->pool_wall_seconds_ += wall_seconds;
  t_innermost->pool_task_seconds_ += task_seconds;
  t_innermost->threads_ = std::max(t_innermost->threads_, threads);
}

void add_part_seconds(const char* name, double thread_seconds) {
  if (!enabled()) return;
  Totals& t = totals();
  std::lock_guard lock(t.mu);
  entry(t.parts, name).thread_seconds += thread_seconds;
}

std::vector<Stage> stages() {
  Totals& t = totals();
  std::lock_guard lock(t.mu);
  return t.stages;
}

std::vector<Part> parts() {
  Totals& t = totals();
  std::lock_guard lock(t.mu);
  return t.parts;
}

void reset() {
  Totals& t = totals();
  std::lock_guard lock(t.mu);
  t.stages.clear();
  t.parts.clear();
}

}  // namespace taihri::profile
