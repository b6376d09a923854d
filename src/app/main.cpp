// inflatable: computational inverse design of surface-based inflatables.
// The ONE top-level catch that maps errors to exit codes (README.md, "Exit codes").
#include <CLI/CLI.hpp>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include "inflatable/cli/commands.hpp"
#include "inflatable/core/error.hpp"
#include "inflatable/core/log.hpp"
#include "inflatable/core/parallel.hpp"
#include "inflatable/core/version.hpp"

#if INFLATABLE_OPENMP_LLVM
namespace {
// The program runs its OpenMP on LLVM's libomp, but CHOLMOD and OpenBLAS load gcc's libgomp as well, and
// libgomp's constructor pins the main thread to the first place when OMP_PROC_BIND, OMP_PLACES or
// GOMP_CPU_AFFINITY ask for binding. libomp, which OpenBLAS's constructor starts next, then takes that one
// core for the whole machine and runs everything on one thread (measured: OMP_PROC_BIND=true made the
// radial-disk sample take 6.0 s on one thread instead of 3.6 s on two). So these variables are taken out of
// the environment before any library constructor runs (the .preinit_array functions of an executable run
// before the constructors of its shared libraries), put back in main, and reported as ignored.
constexpr const char* kBindingVariables[] = {"OMP_PROC_BIND", "OMP_PLACES", "GOMP_CPU_AFFINITY"};
std::vector<std::pair<std::string, std::string>>* g_held_binding = nullptr;
// libc has not set up getenv yet at this point: the entries are taken out of the initial environment array
// itself (envp, which libc then adopts as `environ`), the rest moved up.
void hold_binding_variables(int, char**, char** envp) {
  if (envp == nullptr) return;
  char** out = envp;
  for (char** e = envp; *e != nullptr; ++e) {
    const char* held = nullptr;  // the variable's name when *e is "NAME=value" for a binding variable
    for (const char* b : kBindingVariables) {
      const std::size_t n = std::strlen(b);
      if (std::strncmp(*e, b, n) == 0 && (*e)[n] == '=') held = b;
    }
    if (held) {
      if (!g_held_binding) g_held_binding = new std::vector<std::pair<std::string, std::string>>();
      g_held_binding->emplace_back(held, *e + std::strlen(held) + 1);
    } else {
      *out++ = *e;
    }
  }
  *out = nullptr;
}
__attribute__((section(".preinit_array"), used)) void (*const k_hold_binding_variables)(int, char**, char**) =
    hold_binding_variables;

// Puts the variables back (for child processes) and says that they were ignored.
void release_binding_variables() {
  if (!g_held_binding) return;
  std::string names;
  for (const auto& [name, value] : *g_held_binding) {
    setenv(name.c_str(), value.c_str(), 1);
    names += (names.empty() ? "" : ", ") + name + "=" + value;
  }
  spdlog::warn("thread binding is not supported by this build's OpenMP set-up (libomp next to CHOLMOD's libgomp); "
               "ignored: {}", names);
  delete g_held_binding;
  g_held_binding = nullptr;
}
}  // namespace
#endif

int main(int argc, char** argv) {
  using namespace inflatable;
  keep_freed_memory();
  CLI::App app{"inflatable: computational inverse design of surface-based inflatables (units: mm)"};
  app.set_version_flag("--version", std::string("inflatable ") + kVersion);
  std::string log_level = "info";
  bool quiet = false;
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off")->capture_default_str();
  app.add_flag("-q,--quiet", quiet, "only print errors");
  int threads = 0;
  app.add_option("--threads", threads,
                 "threads for the element loops and CHOLMOD (default: OMP_NUM_THREADS, else one per core); "
                 "results do not depend on it (README: Threads)")
      ->check(CLI::Range(1, 1024));
  app.require_subcommand(1);
  app.fallthrough();
  cli::Action flatten = cli::register_flatten(app);
  cli::Action trace = cli::register_trace(app);
  cli::Action simulate = cli::register_simulate(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "inflatable: error: " << e.what() << " (see --help)\n";
    return static_cast<int>(ErrorKind::Usage);
  }
  try {
    setup_logging(log_level, quiet);
#if INFLATABLE_OPENMP_LLVM
    release_binding_variables();
#endif
    if (threads > 0) set_num_threads(threads);
    if (app.got_subcommand("flatten")) return flatten();
    if (app.got_subcommand("trace")) return trace();
    if (app.got_subcommand("simulate")) return simulate();
    return static_cast<int>(ErrorKind::Usage);
  } catch (const Error& e) {
    std::cerr << "inflatable: error: " << e.what() << "\n";
    return e.exit_code();
  } catch (const std::bad_alloc&) {
    std::cerr << "inflatable: error: out of memory\n";
    return static_cast<int>(ErrorKind::Internal);
  } catch (const std::exception& e) {
    std::cerr << "inflatable: internal error: " << e.what() << "\n";
    return static_cast<int>(ErrorKind::Internal);
  }
}
