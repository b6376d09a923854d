// Running the real `inflatable` program from tests: exit code and stderr of one invocation.
#pragma once
#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

namespace inflatable::testing {

struct CliRun {
  int code;
  std::string err;
};

// A per-process scratch directory under the system temp dir, created once per name.
inline std::filesystem::path scratch_dir(const std::string& name) {
  const std::filesystem::path d = std::filesystem::temp_directory_path() / (name + "_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d;
}

// Runs `inflatable ARGS` (stdout discarded) and returns its exit code (-1 if it did not exit) and stderr.
// env: variable assignments for the shell to put before the command ("NAME=value ..."), or empty.
inline CliRun run_cli(const std::string& args, const std::string& env = "") {
  const std::filesystem::path errf = scratch_dir("inflatable_cli") / "stderr.txt";
  const std::string cmd = (env.empty() ? "" : env + " ") + std::string(INFLATABLE_EXE) + " " + args +
                          " > /dev/null 2> " + errf.string();
  const int st = std::system(cmd.c_str());
  std::ifstream in(errf);
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, ss.str()};
}

inline int count_lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

// Runs `inflatable ARGS --out OUT` and checks the error contract: exit code `code`, exactly one line on
// stderr containing `needle`, and no OUT left behind.
inline void expect_cli_failure(const std::string& args, const std::filesystem::path& out, int code,
                               const std::string& needle) {
  std::filesystem::remove_all(out);
  const CliRun r = run_cli(args + " --out " + out.string());
  INFO("args: " << args << "\nstderr: " << r.err);
  CHECK(r.code == code);
  CHECK(count_lines(r.err) == 1);
  CHECK(r.err.find(needle) != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(out));
}

}  // namespace inflatable::testing
