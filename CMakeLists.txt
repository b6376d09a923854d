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

function(inflatable_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor)
  if(INFLATABLE_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(INFLATABLE_NATIVE)
    target_compile_options(${target} PRIVATE -march=native)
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
target_link_libraries(inflatable_core PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json
                                             spdlog::spdlog inflatable_cholmod
                                      PRIVATE CGAL::CGAL)
target_compile_definitions(inflatable_core PUBLIC EIGEN_MPL2_ONLY)
inflatable_warnings(inflatable_core)
# CGAL is slow to compile: only the translation units named *_cgal.cpp include it.

# ---- the program -------------------------------------------------------------------------------------
add_executable(inflatable ${CMAKE_CURRENT_SOURCE_DIR}/src/app/main.cpp)
target_link_libraries(inflatable PRIVATE inflatable_core CLI11::CLI11)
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
    INFLATABLE_EXE="$<TARGET_FILE:inflatable>")
  add_dependencies(inflatable_tests inflatable)
  inflatable_warnings(inflatable_tests)
  include(Catch)
  # -w NoTests: a ctest entry whose name filter matches no test case fails instead of passing empty (ctest
  # cuts test names at ';', so such a name used to run nothing).
  catch_discover_tests(inflatable_tests WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR} EXTRA_ARGS -w NoTests)
endif()
