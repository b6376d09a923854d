cmake_minimum_required(VERSION 3.20)
project(inflatable VERSION 0.1.0 DESCRIPTION "Inverse design of surface-based inflatables" LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(INFLATABLE_WERROR "Treat warnings as errors on the project's own targets" ON)
option(INFLATABLE_BUILD_TESTS "Build the Catch2 test suite" ON)
option(INFLATABLE_NATIVE "Tune for the build machine (-march=native)" OFF)

# ccache: CI builds a fresh clone on every stop; the cache lives outside the tree.
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(CGAL 5 REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(Threads REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.9 REQUIRED)
find_package(spdlog REQUIRED)

# CHOLMOD (SuiteSparse). Debian's libcholmod links the BLAS/LAPACK alternatives, which scripts/setup points
# at OpenBLAS's OpenMP variant.
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
find_library(SUITESPARSECONFIG_LIBRARY suitesparseconfig REQUIRED)
# The split factorization (src/solve/cholmod.cpp) calls the BLAS and LAPACK itself for its dense separator block.
find_package(LAPACK REQUIRED)
add_library(inflatable_cholmod INTERFACE)
target_include_directories(inflatable_cholmod SYSTEM INTERFACE ${CHOLMOD_INCLUDE_DIR})
target_link_libraries(inflatable_cholmod INTERFACE ${CHOLMOD_LIBRARY} ${SUITESPARSECONFIG_LIBRARY} ${LAPACK_LIBRARIES})

# The OpenMP runtime. gcc compiles our loops, and Debian built CHOLMOD and OpenBLAS, against the GNU OpenMP
# interface (GOMP_parallel, omp_*). LLVM's runtime (libomp, Debian libomp-dev) implements that interface too,
# with libgomp's symbol versions (GOMP_4.0, OMP_1.0, ...), and the executable links it instead of libgomp, so
# that every OpenMP call in the process (ours, CHOLMOD's, OpenBLAS's) resolves to it: a direct dependency
# comes before libgomp, which CHOLMOD and OpenBLAS pull in indirectly, in the dynamic linker's lookup order.
# Why: libgomp makes a futex system call at the end of every parallel region, even one serialised to a
# single thread. CHOLMOD's supernodal factorization opens several such regions per supernode and per update
# (3.6 million system calls on the forward design), and libomp runs a serialised region without any. The
# results are the same to the bit (docs/simulate-performance.md, "(s21)"). INFLATABLE_OPENMP_RUNTIME: auto
# (libomp when found, else libgomp with a warning), llvm (libomp or a configure error; scripts/setup asks
# for it) or gnu (gcc's libgomp).
set(INFLATABLE_OPENMP_RUNTIME "auto" CACHE STRING "OpenMP runtime to link: auto, llvm (libomp) or gnu (libgomp)")
set_property(CACHE INFLATABLE_OPENMP_RUNTIME PROPERTY STRINGS auto llvm gnu)
if(NOT INFLATABLE_OPENMP_RUNTIME MATCHES "^(auto|llvm|gnu)$")
  message(FATAL_ERROR "INFLATABLE_OPENMP_RUNTIME must be auto, llvm or gnu, not '${INFLATABLE_OPENMP_RUNTIME}'")
endif()
set(INFLATABLE_OPENMP "gnu")
if(NOT INFLATABLE_OPENMP_RUNTIME STREQUAL "gnu")
  if(INFLATABLE_LIBOMP AND NOT EXISTS "${INFLATABLE_LIBOMP}")
    unset(INFLATABLE_LIBOMP CACHE)  # e.g. removed by an LLVM upgrade
  endif()
  # The runtime under its own name in the system's library directories first (the program then needs no run
  # path), else the newest LLVM's library directory.
  find_library(INFLATABLE_LIBOMP NAMES libomp.so.5 omp)
  file(GLOB _inflatable_llvm_libdirs LIST_DIRECTORIES true /usr/lib/llvm-*/lib)
  list(SORT _inflatable_llvm_libdirs COMPARE NATURAL ORDER DESCENDING)
  find_library(INFLATABLE_LIBOMP NAMES omp libomp.so.5 HINTS ${_inflatable_llvm_libdirs} NO_DEFAULT_PATH)
  if(INFLATABLE_LIBOMP)
    set(INFLATABLE_OPENMP "llvm")
  elseif(INFLATABLE_OPENMP_RUNTIME STREQUAL "llvm")
    message(FATAL_ERROR "LLVM's OpenMP runtime (libomp, Debian package libomp-dev) was not found; install it "
                        "(scripts/setup does) or configure with -DINFLATABLE_OPENMP_RUNTIME=gnu")
  else()
    message(WARNING "LLVM's OpenMP runtime (libomp, Debian package libomp-dev) was not found: linking gcc's "
                    "libgomp, which makes CHOLMOD's factorizations 20-30 % slower. scripts/setup installs it.")
  endif()
endif()
add_library(inflatable_openmp INTERFACE)
if(INFLATABLE_OPENMP STREQUAL "llvm")
  message(STATUS "OpenMP runtime: ${INFLATABLE_LIBOMP}")
  separate_arguments(_inflatable_openmp_flags UNIX_COMMAND "${OpenMP_CXX_FLAGS}")
  target_compile_options(inflatable_openmp INTERFACE ${_inflatable_openmp_flags})
  target_link_libraries(inflatable_openmp INTERFACE ${INFLATABLE_LIBOMP} Threads::Threads ${CMAKE_DL_LIBS})
  set(INFLATABLE_OPENMP_LIBRARY "libomp")
else()
  message(STATUS "OpenMP runtime: gcc's libgomp")
  target_link_libraries(inflatable_openmp INTERFACE OpenMP::OpenMP_CXX ${CMAKE_DL_LIBS})
  set(INFLATABLE_OPENMP_LIBRARY "libgomp")
endif()

function(inflatable_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor)
  if(INFLATABLE_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(INFLATABLE_NATIVE)
    target_compile_options(${target} PRIVATE -march=native)
    # With the wider vector code GCC 12 reports false positives inside headers inlined into ours: "'__Y' (may be)
    # used uninitialized" in its own AVX-512 intrinsics (GCC bug 105593, fixed in GCC 13) and "pointer may be used
    # after realloc" in Eigen's aligned realloc. They are not in this project's code.
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
      target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized -Wno-uninitialized -Wno-use-after-free)
    endif()
  endif()
endfunction()

configure_file(${CMAKE_CURRENT_SOURCE_DIR}/include/inflatable/core/version.hpp.in
               ${CMAKE_CURRENT_BINARY_DIR}/generated/inflatable/core/version.hpp @ONLY)

# ---- the library: all logic --------------------------------------------------------------------------
file(GLOB_RECURSE INFLATABLE_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER INFLATABLE_CORE_SOURCES EXCLUDE REGEX ".*/src/app/.*")
add_library(inflatable_core STATIC ${INFLATABLE_CORE_SOURCES})
target_include_directories(inflatable_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                                  ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(inflatable_core PUBLIC Eigen3::Eigen inflatable_openmp nlohmann_json::nlohmann_json
                                             spdlog::spdlog inflatable_cholmod
                                      PRIVATE CGAL::CGAL)
target_compile_definitions(inflatable_core PUBLIC EIGEN_MPL2_ONLY)
inflatable_warnings(inflatable_core)
# CGAL is slow to compile: only the translation units named *_cgal.cpp include it.

# ---- the program -------------------------------------------------------------------------------------
add_executable(inflatable ${CMAKE_CURRENT_SOURCE_DIR}/src/app/main.cpp)
target_link_libraries(inflatable PRIVATE inflatable_core CLI11::CLI11)
target_compile_definitions(inflatable PRIVATE INFLATABLE_OPENMP_LLVM=$<STREQUAL:${INFLATABLE_OPENMP},llvm>)
inflatable_warnings(inflatable)
install(TARGETS inflatable RUNTIME DESTINATION bin)

# ---- benchmark helper (scripts/bench-assembly; not part of ctest) --------------------------------------
add_executable(inflatable_bench_assembly ${CMAKE_CURRENT_SOURCE_DIR}/scripts/bench_assembly.cpp)
target_link_libraries(inflatable_bench_assembly PRIVATE inflatable_core)
inflatable_warnings(inflatable_bench_assembly)

# ---- tests ---------------------------------------------------------------------------------------------
if(INFLATABLE_BUILD_TESTS)
  find_package(Catch2 2 REQUIRED)
  enable_testing()
  file(GLOB_RECURSE INFLATABLE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/*.cpp)
  add_executable(inflatable_tests ${INFLATABLE_TEST_SOURCES})
  target_link_libraries(inflatable_tests PRIVATE inflatable_core Catch2::Catch2)
  target_compile_definitions(inflatable_tests PRIVATE
    INFLATABLE_SHARED_DATA="${CMAKE_CURRENT_SOURCE_DIR}/../shared/data/reference"
    INFLATABLE_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
    INFLATABLE_EXE="$<TARGET_FILE:inflatable>"
    INFLATABLE_OPENMP_LIBRARY="${INFLATABLE_OPENMP_LIBRARY}")
  add_dependencies(inflatable_tests inflatable)
  inflatable_warnings(inflatable_tests)
  include(Catch)
  # -w NoTests: a ctest entry whose name filter matches no test case fails instead of passing empty (ctest
  # cuts test names at ';', so such a name used to run nothing).
  catch_discover_tests(inflatable_tests WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR} EXTRA_ARGS -w NoTests)
endif()
