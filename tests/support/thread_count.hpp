// Sets the OpenMP thread count for a scope and restores it on exit (also when a REQUIRE throws).
#pragma once
#include <omp.h>

namespace inflatable::testing {

struct ThreadCount {
  int saved = omp_get_max_threads();
  explicit ThreadCount(int n) { omp_set_num_threads(n); }
  ~ThreadCount() { omp_set_num_threads(saved); }
  ThreadCount(const ThreadCount&) = delete;
  ThreadCount& operator=(const ThreadCount&) = delete;
};

}  // namespace inflatable::testing
