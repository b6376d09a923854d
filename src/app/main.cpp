// inflatable: computational inverse design of surface-based inflatables.
// The ONE top-level catch that maps errors to exit codes (README.md, "Exit codes").
#include <CLI/CLI.hpp>
#include <iostream>
#include <new>

#include "inflatable/cli/commands.hpp"
#include "inflatable/core/error.hpp"
#include "inflatable/core/log.hpp"
#include "inflatable/core/parallel.hpp"
#include "inflatable/core/version.hpp"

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
