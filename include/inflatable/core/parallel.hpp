// Exception-safe OpenMP loop: the body may throw; the first exception is captured inside the parallel
// region and rethrown on the calling thread after the loop. Static schedule (deterministic partition).
#pragma once
#include <exception>
#include <mutex>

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

}  // namespace inflatable
