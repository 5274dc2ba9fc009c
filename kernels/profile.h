// A stage profile of the vision encoder and the prefill (`taihri bench --profile`,
// bench/profile_stages.sh): wall time, operations and thread use per named stage, so that each
// speed change aims at a measured share. Off unless enabled: a scope then costs one relaxed
// atomic load, so the forward passes keep their scopes in every build.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

namespace taihri::profile {

void set_enabled(bool on);
bool enabled();

// One stage's totals since the last reset().
struct Stage {
  std::string name;
  int64_t calls = 0;
  double seconds = 0;       // wall time on the thread that opened it, nested stages excluded
  double ops = 0;           // operations (a multiply-add counts 2) reported inside it
  double busy_seconds = 0;  // thread-seconds working: pool tasks, plus the opening thread outside pool jobs
  int threads = 1;          // the most threads one of its pool jobs had
};

// A part of a stage timed inside pool tasks (the attention's products and softmax), in
// thread-seconds summed over the threads: it says how a stage's work divides, and is not
// subtracted from the stage's wall time.
struct Part {
  std::string name;
  double thread_seconds = 0;
};

// Times the enclosing block, on the thread that opens it, as stage `name` (a string that
// outlives the profile, e.g. a literal). Scopes nest: a stage's time excludes its inner stages'.
class Scope {
 public:
  explicit Scope(const char* name);
  ~Scope() { close(); }
  // Ends the stage before the end of the block (later calls do nothing).
  void close();
  Scope(const Scope&) = delete;
  Scope& operator=(const Scope&) = delete;

 private:
  friend void add_ops(double);
  friend void add_pool_job(double, double, int);
  const char* name_ = nullptr;  // null: profiling was off when the scope opened
  Scope* parent_ = nullptr;
  std::chrono::steady_clock::time_point start_;
  double inner_seconds_ = 0, ops_ = 0, pool_wall_seconds_ = 0, pool_task_seconds_ = 0;
  int threads_ = 1;
};

// Adds to the innermost scope open on this thread (dropped when none is).
void add_ops(double ops);
// One pool job started from this thread: its wall seconds and its tasks' seconds summed over threads.
void add_pool_job(double wall_seconds, double task_seconds, int threads);
// Adds to part `name` (a string that outlives the profile) from any thread, while the profile is on.
void add_part_seconds(const char* name, double thread_seconds);

// In order of first appearance.
std::vector<Stage> stages();
std::vector<Part> parts();
void reset();

}  // namespace taihri::profile
