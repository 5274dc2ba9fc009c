#include "kernels/thread_pool.h"

#include <algorithm>
#include <chrono>
#include <fstream>
#include <set>
#include <string>
#include <utility>

#include "kernels/profile.h"
#include "taihri/error.h"

namespace taihri::kernels {
namespace {

thread_local bool t_inside_task = false;

void cpu_relax() {
#if defined(__x86_64__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#endif
}

// Spin iterations before a worker sleeps: about 50-100 us, longer than the gap between two
// matmuls of one decode step, short enough not to burn a core that others need.
constexpr int kSpinIterations = 20000;

// Low half of a claim word whose job takes no more claims: no task index reaches it.
constexpr uint64_t kClaimClosed = 0xFFFFFFFFu;

}  // namespace

int physical_core_count() {
  std::set<std::pair<std::string, std::string>> cores;
  const unsigned logical = std::max(1u, std::thread::hardware_concurrency());
  for (unsigned cpu = 0; cpu < logical; ++cpu) {
    const std::string dir = "/sys/devices/system/cpu/cpu" + std::to_string(cpu) + "/topology/";
    std::ifstream pkg(dir + "physical_package_id"), core(dir + "core_id");
    std::string p, c;
    if (!(pkg >> p) || !(core >> c)) return int(logical);
    cores.emplace(p, c);
  }
  return cores.empty() ? int(logical) : int(cores.size());
}

ThreadPool::ThreadPool(int threads) {
  if (threads <= 0) threads = physical_core_count();
  for (int i = 1; i < threads; ++i) workers_.emplace_back([this] { worker_loop(); });
}

ThreadPool::~ThreadPool() {
  stop_.store(true);
  generation_.fetch_add(1);
  generation_.notify_all();
  for (std::thread& t : workers_) t.join();
}

void ThreadPool::work_on(uint32_t generation) {
  t_inside_task = true;
  uint64_t c = claim_.load(std::memory_order_acquire);
  for (;;) {
    if (uint32_t(c >> 32) != generation) break;
    const int64_t task = int64_t(c & 0xFFFFFFFFu);
    // Acquire: seeing a later job's job_n_ implies seeing the closed word (run()), so the
    // claim below fails instead of taking that job's task through this job's word.
    if (task >= job_n_.load(std::memory_order_acquire)) break;
    if (!claim_.compare_exchange_weak(c, c + 1, std::memory_order_acq_rel)) continue;
    // An exception must not leave a thread of the pool (that terminates the process): it is kept
    // for run() to rethrow, and the task still counts as done so that run() can return.
    if (!failed_.load(std::memory_order_relaxed)) {
      try {
        if (job_profiled_) {
          const auto start = std::chrono::steady_clock::now();
          job_fn_(job_ctx_, task);
          task_ns_.fetch_add(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                 std::chrono::steady_clock::now() - start).count(),
                             std::memory_order_relaxed);
        } else {
          job_fn_(job_ctx_, task);
        }
      } catch (...) {
        std::lock_guard lock(error_mu_);
        if (!error_) error_ = std::current_exception();
        failed_.store(true, std::memory_order_relaxed);
      }
    }
    done_.fetch_add(1, std::memory_order_release);
    c = claim_.load(std::memory_order_acquire);
  }
  t_inside_task = false;
}

void ThreadPool::worker_loop() {
  // Jobs are counted from construction, so a worker that starts late still sees the first one.
  uint32_t seen = 0;
  for (;;) {
    uint32_t now = seen;
    for (int spin = 0; spin < kSpinIterations && now == seen; ++spin) {
      cpu_relax();
      now = generation_.load(std::memory_order_acquire);
    }
    while (now == seen) {
      generation_.wait(seen, std::memory_order_acquire);
      now = generation_.load(std::memory_order_acquire);
    }
    seen = now;
    if (stop_.load()) return;
    work_on(now);
  }
}

void ThreadPool::run(int64_t n, TaskFn fn, void* ctx) {
  if (n <= 0) return;
  if (workers_.empty() || n == 1 || t_inside_task) {
    for (int64_t i = 0; i < n; ++i) fn(ctx, i);
    return;
  }
  if (n >= int64_t(kClaimClosed)) throw Error("ThreadPool: " + std::to_string(n) + " tasks in one job");
  const uint32_t generation = generation_.load(std::memory_order_relaxed) + 1;
  // A worker still leaving the last job may hold its spent claim word (every task claimed). Were
  // it to read this job's larger job_n_ while that word still stood, its claim would succeed and
  // run a task of this job twice, and done_ would overshoot n forever. Closing the word first,
  // and publishing job_n_ with release, makes such a claim fail.
  claim_.store((uint64_t(generation - 1) << 32) | kClaimClosed, std::memory_order_relaxed);
  job_fn_ = fn;
  job_ctx_ = ctx;
  job_n_.store(n, std::memory_order_release);
  done_.store(0, std::memory_order_relaxed);
  failed_.store(false, std::memory_order_relaxed);
  job_profiled_ = profile::enabled();
  task_ns_.store(0, std::memory_order_relaxed);
  const auto job_start = std::chrono::steady_clock::now();
  claim_.store(uint64_t(generation) << 32, std::memory_order_release);
  generation_.store(generation, std::memory_order_release);
  generation_.notify_all();
  work_on(generation);
  // A worker may still be inside a task it claimed: after a short spin, give the core away
  // instead of burning it while that worker waits for a time slice.
  for (int spin = 0; done_.load(std::memory_order_acquire) != n; ++spin) {
    if (spin < kSpinIterations) cpu_relax();
    else std::this_thread::yield();
  }
  if (job_profiled_) {
    profile::add_pool_job(std::chrono::duration<double>(std::chrono::steady_clock::now() - job_start).count(),
                          double(task_ns_.load(std::memory_order_relaxed)) * 1e-9, size());
  }
  // Every task has counted itself done, so no thread touches error_ any more.
  if (failed_.load(std::memory_order_relaxed)) std::rethrow_exception(std::exchange(error_, nullptr));
}

}  // namespace taihri::kernels
