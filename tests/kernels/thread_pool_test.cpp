// ThreadPool: every task runs once (nested calls too), back-to-back jobs never share a claim, and
// an exception thrown by a task reaches the caller of parallel_for, with the pool usable after.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "kernels/thread_pool.h"

namespace taihri::kernels {
namespace {

TEST(ThreadPool, RunsEveryTaskOnceAndNests) {
  ThreadPool pool(3);
  EXPECT_EQ(pool.size(), 3);
  for (int64_t n : {0, 1, 2, 7, 1000}) {
    std::vector<std::atomic<int>> hits(static_cast<size_t>(n));
    pool.parallel_for(n, [&](int64_t i) {
      hits[size_t(i)]++;
      pool.parallel_for(2, [&](int64_t) {});
    });
    for (auto& h : hits) EXPECT_EQ(h.load(), 1);
  }
  EXPECT_GE(physical_core_count(), 1);
}

// Back-to-back jobs of growing size: a worker still leaving job G must not take task n_G of job
// G + 1 through G's spent claim word (it did, and the extra completion made run() wait forever).
// A watchdog turns a hang into a failure.
TEST(ThreadPool, BackToBackJobsOfGrowingSize) {
  std::atomic<bool> finished{false}, wrong{false};
  std::thread stress([&] {
    ThreadPool pool(2);
    std::vector<std::atomic<int>> hits(16);
    for (int round = 0; round < 100000 && !wrong; ++round) {
      for (int64_t n : {2, 16}) {
        for (auto& h : hits) h.store(0, std::memory_order_relaxed);
        pool.parallel_for(n, [&](int64_t i) { hits[size_t(i)].fetch_add(1, std::memory_order_relaxed); });
        for (int64_t i = 0; i < 16; ++i) {
          if (hits[size_t(i)].load() != (i < n ? 1 : 0)) wrong = true;
        }
      }
    }
    finished = true;
  });
  for (int s = 0; s < 600 && !finished; ++s) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  if (!finished) {
    std::fprintf(stderr, "ThreadPool.BackToBackJobsOfGrowingSize: parallel_for hung\n");
    std::abort();
  }
  stress.join();
  EXPECT_FALSE(wrong) << "a task ran twice, or in the wrong job";
}

// Runs every task of n once on a pool of `threads`, checking the count: the pool after a throw.
void expect_every_task_once(ThreadPool& pool, int64_t n) {
  std::vector<std::atomic<int>> hits(static_cast<size_t>(n));
  pool.parallel_for(n, [&](int64_t i) { hits[size_t(i)]++; });
  for (auto& h : hits) EXPECT_EQ(h.load(), 1);
}

// Two tasks on two threads, each waiting until the other thread has started its own, so one runs
// on the caller and one on the worker whichever claims first; the one on `thrower` throws.
enum class Thrower { Worker, Caller };

void throw_from(Thrower thrower) {
  ThreadPool pool(2);
  const std::thread::id caller = std::this_thread::get_id();
  std::atomic<int> started{0};
  std::atomic<bool> other_finished{false};
  auto task = [&](int64_t) {
    started++;
    while (started.load() < 2) std::this_thread::yield();
    const bool on_caller = std::this_thread::get_id() == caller;
    if (on_caller == (thrower == Thrower::Caller)) throw std::runtime_error("task failed");
    // The other task outlasts the throw: parallel_for must wait for it before rethrowing.
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    other_finished = true;
  };
  try {
    pool.parallel_for(2, task);
    ADD_FAILURE() << "parallel_for returned without the task's exception";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), "task failed");
  }
  EXPECT_TRUE(other_finished.load()) << "rethrown before every thread had left the call";
  for (int64_t n : {1, 2, 100}) expect_every_task_once(pool, n);
  // Many tasks throwing at once: one exception comes back, and the pool still works.
  EXPECT_THROW(pool.parallel_for(1000, [](int64_t i) { if (i % 3 == 0) throw std::logic_error("x"); }),
               std::logic_error);
  expect_every_task_once(pool, 1000);
}

TEST(ThreadPool, AWorkersExceptionReachesTheCaller) { throw_from(Thrower::Worker); }

TEST(ThreadPool, TheCallersOwnExceptionWaitsForTheWorkers) { throw_from(Thrower::Caller); }

}  // namespace
}  // namespace taihri::kernels
