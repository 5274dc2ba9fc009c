// Row-wise work (norms, RoPE, residual adds) split over a thread pool by chunks of rows. Between
// the threaded matmuls of a many-row pass (the ViT, prefill) these ran on one thread.
#pragma once

#include <algorithm>
#include <cstdint>

#include "kernels/thread_pool.h"

namespace taihri {

// Calls fn(r0, r1) over disjoint row ranges covering [0, rows); one call without a pool or when
// the rows are few (a decode step is cheaper than waking the pool).
template <class Fn>
void for_row_chunks(kernels::ThreadPool* pool, int64_t rows, Fn&& fn) {
  constexpr int64_t kRowsPerTask = 32;
  const int64_t tasks = (rows + kRowsPerTask - 1) / kRowsPerTask;
  if (!pool || pool->size() == 1 || tasks < 2) {
    fn(int64_t(0), rows);
    return;
  }
  pool->parallel_for(tasks, [&](int64_t t) {
    const int64_t r0 = t * kRowsPerTask;
    fn(r0, std::min(rows, r0 + kRowsPerTask));
  });
}

}  // namespace taihri
