// Exception-safe OpenMP loop: the body may throw; the first exception is captured inside the parallel
// region and rethrown on the calling thread after the loop. Static schedule (deterministic partition).
#pragma once
#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <string>
#include <vector>

#include "inflatable/core/types.hpp"

namespace inflatable {

int num_threads();       // threads used by parallel loops (omp_get_max_threads)
void set_num_threads(int n);  // sets them (omp_set_num_threads; the CLI's --threads)
int this_thread_index();  // index of the calling thread inside a parallel region, 0 outside
// File name of the OpenMP runtime that serves the process's parallel regions (the library whose
// GOMP_parallel@GOMP_4.0 comes first in the dynamic linker's global lookup, so the one CHOLMOD and OpenBLAS
// call): "libomp.so.5" for LLVM's, "libgomp.so.1" for gcc's (CMakeLists.txt, INFLATABLE_OPENMP_RUNTIME).
std::string openmp_runtime();
// Makes freed memory stay in the main heap for reuse instead of going back to the system (glibc's mmap and
// trim thresholds raised to 2 GiB). Call once at start-up. See the definition for why.
void keep_freed_memory();
// Large blocks on transparent huge pages. On this virtual machine a 4 KiB page fault costs about 8 us, so the
// first touch of a 460 MB factor took about 1 s; on 2 MiB pages, where the kernel has them, far less (see the
// definitions). advise_huge_pages asks for them (madvise, a hint; the kernel's THP mode `madvise` leaves it to
// the program) on the 2 MiB-aligned interior of [p, p + bytes) when that spans at least kHugeBlockMin bytes;
// memory already touched stays on what it has. allocate_large is malloc with that advice for its block.
constexpr std::size_t kHugeBlockMin = std::size_t{8} << 20;
void advise_huge_pages(const void* p, std::size_t bytes);
void* allocate_large(std::size_t bytes);
// Reserves capacity for n elements of v and advises its pages before the caller fills them.
template <class T>
void reserve_huge(std::vector<T>& v, std::size_t n) {
  v.reserve(n);
  advise_huge_pages(v.data(), v.capacity() * sizeof(T));
}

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

// Per-chunk accumulation for a reduction that gives the same bits on any number of threads: [0, n) is cut into
// chunks of `chunk` items (a count that does not depend on the thread count), body(i, acc) adds item i into its
// chunk's accumulator, items in order; the caller combines the returned accumulators in chunk order.
template <class Acc, class Body>
std::vector<Acc> parallel_chunk_accumulate(Index n, Index chunk, Body&& body) {
  if (chunk < 1) chunk = 1;
  const Index nc = n > 0 ? (n + chunk - 1) / chunk : 0;
  std::vector<Acc> acc(static_cast<std::size_t>(nc));
  parallel_for(nc, [&](Index c) {
    Acc& a = acc[static_cast<std::size_t>(c)];
    const Index end = std::min(n, (c + 1) * chunk);
    for (Index i = c * chunk; i < end; ++i) body(i, a);
  });
  return acc;
}

// A race-free schedule of an element loop: phases run one after the other (barrier between them); the tasks
// of one phase run in parallel (dynamic schedule), the items of one task in their order on one thread.
// Built by solve::block_schedule.
using TaskPhases = std::vector<std::vector<std::vector<Index>>>;

// body(item) for every item of every task of every phase, exception-safe like parallel_for (the remaining
// tasks are skipped after the first exception). Every item's position in its task and the phase
// order are fixed, so a body that only adds into memory no other task of its phase touches gives the same
// bits on any number of threads.
template <class Body>
void parallel_for_phases(const TaskPhases& phases, Body&& body) {
  std::exception_ptr error;
  std::mutex error_mutex;
  std::atomic<bool> failed{false};
#pragma omp parallel
  for (const auto& phase : phases) {
    const Index nt = static_cast<Index>(phase.size());
#pragma omp for schedule(dynamic, 1)
    for (Index t = 0; t < nt; ++t) {
      if (failed.load(std::memory_order_relaxed)) continue;
      try {
        for (const Index i : phase[static_cast<std::size_t>(t)]) body(i);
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
