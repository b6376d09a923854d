// Error: the one exception type of the library. Each kind maps to a documented process exit code
// (README.md, "Exit codes"). Messages are one line and name the file, the element and the rule broken,
// e.g. "layout.obj: line 12: face index 40 out of range (file has 31 vertices)".
#pragma once
#include <stdexcept>
#include <string>

namespace inflatable {

enum class ErrorKind {
  Usage = 2,     // bad command line (unknown option, missing argument)
  Input = 3,     // unreadable or invalid input file (mesh, layout, seeds)
  Config = 4,    // invalid configuration (unknown key, value out of range)
  Solver = 5,    // a solver did not converge / equilibrium not reached
  Output = 6,    // output could not be written
  Internal = 70  // a bug: an invariant of the program itself was broken
};

class Error : public std::runtime_error {
 public:
  Error(ErrorKind kind, const std::string& message) : std::runtime_error(message), kind_(kind) {}
  ErrorKind kind() const noexcept { return kind_; }
  int exit_code() const noexcept { return static_cast<int>(kind_); }

 private:
  ErrorKind kind_;
};

[[noreturn]] inline void throw_input(const std::string& msg) { throw Error(ErrorKind::Input, msg); }
[[noreturn]] inline void throw_config(const std::string& msg) { throw Error(ErrorKind::Config, msg); }
[[noreturn]] inline void throw_internal(const std::string& msg) { throw Error(ErrorKind::Internal, msg); }

}  // namespace inflatable
