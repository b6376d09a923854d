#include "inflatable/core/parallel.hpp"

#include <omp.h>

namespace inflatable {

int num_threads() { return omp_get_max_threads(); }
void set_num_threads(int n) { omp_set_num_threads(n); }
int this_thread_index() { return omp_get_thread_num(); }

}  // namespace inflatable
