#include "inflatable/core/parallel.hpp"

#include <dlfcn.h>
#include <malloc.h>
#include <omp.h>

#include <climits>

namespace inflatable {

int num_threads() { return omp_get_max_threads(); }
void set_num_threads(int n) { omp_set_num_threads(n); }
int this_thread_index() { return omp_get_thread_num(); }

std::string openmp_runtime() {
  void* symbol = dlsym(RTLD_DEFAULT, "GOMP_parallel");
  Dl_info info{};
  if (symbol == nullptr || dladdr(symbol, &info) == 0 || info.dli_fname == nullptr) return "unknown";
  const std::string path = info.dli_fname;
  return path.substr(path.find_last_of('/') + 1);
}

// glibc serves requests above its mmap threshold (128 KiB, rising to at most 32 MiB as such blocks are freed)
// with fresh mappings and unmaps them on free; every reuse then faults its pages in again, and on this
// virtual machine a page fault is expensive. A Newton solve allocates and frees blocks of tens to hundreds of
// megabytes in every phase (Hessian patterns, CHOLMOD's analysis and workspace, the split's halves). At
// 402 000 DoF, keeping them in the heap took the page faults of a run from 508 000-553 000 to 356 000, the
// symbolic analysis from 2.5 s to 1.9-2.0 s and the run from 34.1-34.6 s to 33.3-33.9 s, for about 100 MB more
// peak memory (docs/simulate-performance.md, "(s21)").
// The thresholds are ints; requests above 2 GiB are still mapped. A glibc that refuses the values keeps its own.
void keep_freed_memory() {
  mallopt(M_MMAP_THRESHOLD, INT_MAX);
  mallopt(M_TRIM_THRESHOLD, INT_MAX);
}

}  // namespace inflatable
