#include "inflatable/core/parallel.hpp"

#include <dlfcn.h>
#include <fcntl.h>
#include <malloc.h>
#include <omp.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdint>
#include <cstdlib>
#include <cstring>

// LLVM's libomp 14 registers itself at start-up in a POSIX shared-memory object named
// "/__KMP_REGISTERED_LIB_<pid>_<uid>" and aborts ("OMP: System error #30") when /dev/shm is missing or
// read-only, as in some sandboxes. Later libomp versions fall back to a file in /tmp; this definition, which
// takes precedence over libc's for libomp too (ELF interposition), does the same for that one name and
// leaves every other call to libc's.
namespace {
constexpr char kKmpRegistration[] = "/__KMP_REGISTERED_LIB_";
bool is_kmp_registration(const char* name) {
  return name != nullptr && std::strncmp(name, kKmpRegistration, sizeof kKmpRegistration - 1) == 0;
}
std::string tmp_path(const char* name) { return std::string("/tmp") + name; }
}  // namespace

extern "C" int shm_open(const char* name, int oflag, mode_t mode) {
  using ShmOpen = int (*)(const char*, int, mode_t);
  static const auto real = reinterpret_cast<ShmOpen>(dlsym(RTLD_NEXT, "shm_open"));
  int fd = real ? real(name, oflag, mode) : (errno = ENOSYS, -1);
  if (fd == -1 && is_kmp_registration(name) && errno != EEXIST)
    fd = open(tmp_path(name).c_str(), oflag | O_CLOEXEC | O_NOFOLLOW, mode);
  return fd;
}

extern "C" int shm_unlink(const char* name) {
  using ShmUnlink = int (*)(const char*);
  static const auto real = reinterpret_cast<ShmUnlink>(dlsym(RTLD_NEXT, "shm_unlink"));
  int rc = real ? real(name) : (errno = ENOSYS, -1);
  if (rc == -1 && is_kmp_registration(name)) rc = unlink(tmp_path(name).c_str());
  return rc;
}

namespace inflatable {

int num_threads() { return omp_get_max_threads(); }
void set_num_threads(int n) { omp_set_num_threads(n); }
int this_thread_index() { return omp_get_thread_num(); }

std::string openmp_runtime() {
  // The version CHOLMOD and OpenBLAS reference; the unversioned lookup is the fallback (libomp also has a
  // default version of the symbol, which our own calls bind to).
  void* symbol = dlvsym(RTLD_DEFAULT, "GOMP_parallel", "GOMP_4.0");
  if (symbol == nullptr) symbol = dlsym(RTLD_DEFAULT, "GOMP_parallel");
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
// peak memory (docs/simulate-performance.md, "(s21)"). This applies to the main thread's heap, where requests
// up to 2 GiB (the thresholds are ints) now stay; the other threads' heaps are glibc's 64 MiB arenas, whose
// larger requests are still mapped. A glibc that refuses a threshold above 32 MiB (2.34 and older) gets 32 MiB,
// and when it refuses that too the trim threshold is left alone: setting it alone would also freeze the mmap
// threshold at 128 KiB.
void keep_freed_memory() {
  if (mallopt(M_MMAP_THRESHOLD, INT_MAX) == 0 && mallopt(M_MMAP_THRESHOLD, 32 << 20) == 0) return;
  mallopt(M_TRIM_THRESHOLD, INT_MAX);
}

// Measured on this machine (460 MB, fresh mapping): touching every 4 KiB page 0.96-1.00 s; on huge pages
// 0.03-0.06 s, or about 0.7 s when the kernel first has to assemble them; MADV_POPULATE_WRITE on 4 KiB pages 0.6 s
// in all. At 402 213 DoF the factor alone on huge pages took a run's page faults from 318 000 to 168 000.
void advise_huge_pages(const void* p, std::size_t bytes) {
#ifdef MADV_HUGEPAGE
  constexpr std::uintptr_t kHuge = std::uintptr_t{2} << 20;
  const auto begin = reinterpret_cast<std::uintptr_t>(p);
  const std::uintptr_t lo = (begin + kHuge - 1) & ~(kHuge - 1), hi = (begin + bytes) & ~(kHuge - 1);
  if (p != nullptr && hi >= lo + kHugeBlockMin) (void)madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);
#else
  (void)p;
  (void)bytes;
#endif
}

// The block is not aligned to 2 MiB: aligned blocks (aligned_alloc) kept glibc from reusing freed ones, and at
// 402 213 DoF a run's peak memory rose from 1.23 to 1.74 GB (1.64 GB and 441 000 page faults without the advice,
// against 323 000 with neither). Its 2 MiB-aligned interior is advised; the at most 4 MiB at its ends are not.
void* allocate_large(std::size_t bytes) {
  void* p = std::malloc(bytes);
  if (bytes >= kHugeBlockMin) advise_huge_pages(p, bytes);
  return p;
}

}  // namespace inflatable
