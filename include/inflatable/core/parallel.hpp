// Exception-safe OpenMP loop: the body may throw; the first exception is captured inside the parallel
// region and rethrown on the calling thread after the loop. Static schedule (deterministic partition).
#pragma once
#include <atomic>
#include <exception>
#include <mutex>
#include <vector>

#include "inflatable/core/types.hpp"

namespace inflatable {

int num_threads();       // threads used by parallel loops (omp_get_max_threads)
int this_thread_index();  // index of the calling thread inside a parallel region, 0 outside

template <class Body>
void parallel_for(Index n, Body&& body) {
  std::exception_ptr error;
  std::mutex error_mutex;
#pragma omp parallel for schedule(static)
  for (Index i = 0; i < n; ++i) {
    try {
      body(i);
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
    }
  }
  if (error) std::rethrow_exception(error);
}

// body(groups[g][i]) for every group in order, each group's items in parallel (static schedule), inside ONE
// parallel region with a barrier between groups: the colour loops of the assemblers (a group = a colour,
// whose elements share no node) without a fork and join per colour. Exception-safe like parallel_for (the
// remaining groups are skipped after the first exception).
template <class Body>
void parallel_for_groups(const std::vector<std::vector<Index>>& groups, Body&& body) {
  std::exception_ptr error;
  std::mutex error_mutex;
  std::atomic<bool> failed{false};
#pragma omp parallel
  for (const auto& group : groups) {
    const Index n = static_cast<Index>(group.size());
#pragma omp for schedule(static)
    for (Index i = 0; i < n; ++i) {
      if (failed.load(std::memory_order_relaxed)) continue;
      try {
        body(group[static_cast<std::size_t>(i)]);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        failed.store(true, std::memory_order_relaxed);
      }
    }
  }
  if (error) std::rethrow_exception(error);
}

}  // namespace inflatable
