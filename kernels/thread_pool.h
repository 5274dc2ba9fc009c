// A small fixed thread pool for tiled kernels: parallel_for hands out task indices from one
// atomic word (dynamic claiming balances uneven tiles and busy cores), the calling thread works
// too, and idle workers spin briefly before sleeping so back-to-back decode matmuls do not pay a
// futex wake each. A call returns when every task is done, without waiting for workers that
// claimed none: on cores shared with other processes a descheduled worker costs nothing.
#pragma once

#include <atomic>
#include <cstdint>
#include <exception>
#include <mutex>
#include <thread>
#include <type_traits>
#include <vector>

namespace taihri::kernels {

// Physical cores (SMT siblings counted once), from sysfs; falls back to the logical count.
int physical_core_count();

class ThreadPool {
 public:
  // threads <= 0 means physical_core_count(). The caller counts as one of the threads.
  explicit ThreadPool(int threads = 0);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int size() const { return int(workers_.size()) + 1; }

  // Calls fn(task) once for every task in [0, n) (n < 2^32 - 1, else taihri::Error) and returns
  // when all have finished. Called from inside a task it runs the tasks serially on that thread.
  // If a task throws, tasks not yet started are skipped and the first exception is rethrown here
  // once no thread is inside a task of the call; the pool stays usable.
  template <class Fn>
  void parallel_for(int64_t n, Fn&& fn) {
    using F = std::remove_reference_t<Fn>;
    run(n, [](void* ctx, int64_t task) { (*static_cast<F*>(ctx))(task); },
        const_cast<void*>(static_cast<const void*>(&fn)));
  }

 private:
  using TaskFn = void (*)(void* ctx, int64_t task);
  void run(int64_t n, TaskFn fn, void* ctx);
  void worker_loop();
  // Claims and runs tasks of job `generation` until none is left.
  void work_on(uint32_t generation);

  std::vector<std::thread> workers_;
  // The job being run. Its fields stay valid while any task is unfinished, and a task can only
  // be claimed through claim_, whose word names the job: generation (high 32 bits), next task
  // (low 32 bits). A worker that wakes after its job ended sees another generation and claims
  // nothing.
  TaskFn job_fn_ = nullptr;
  void* job_ctx_ = nullptr;
  std::atomic<int64_t> job_n_{0};
  std::atomic<uint64_t> claim_{0};
  std::atomic<int64_t> done_{0};
  // The first exception a task of the job threw; failed_ tells the others to skip their tasks.
  std::atomic<bool> failed_{false};
  // With the stage profile on (kernels/profile.h), the job's task nanoseconds over all threads.
  bool job_profiled_ = false;
  std::atomic<int64_t> task_ns_{0};
  std::mutex error_mu_;
  std::exception_ptr error_;
  std::atomic<uint32_t> generation_{0};
  std::atomic<bool> stop_{false};
};

// Calls fn(r0, r1) over disjoint ranges of up to 32 rows covering [0, rows), on the pool: the
// row-wise work of a many-row pass (activation quantization, norms, RoPE, residual adds) between
// its threaded matmuls. One call on this thread without a pool or for a single range (a decode
// step is cheaper than waking the pool).
template <class Fn>
void for_row_chunks(ThreadPool* pool, int64_t rows, Fn&& fn) {
  constexpr int64_t kRowsPerTask = 32;
  const int64_t tasks = (rows + kRowsPerTask - 1) / kRowsPerTask;
  if (!pool || pool->size() == 1 || tasks < 2) {
    fn(int64_t(0), rows);
    return;
  }
  pool->parallel_for(tasks, [&](int64_t t) {
    const int64_t r0 = t * kRowsPerTask;
    fn(r0, r0 + kRowsPerTask < rows ? r0 + kRowsPerTask : rows);
  });
}

}  // namespace taihri::kernels
