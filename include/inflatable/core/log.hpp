// Logging set-up (spdlog) and progress reporting for long work.
#pragma once
#include <spdlog/spdlog.h>

#include <chrono>
#include <string>

namespace inflatable {

// level: trace, debug, info, warn, error, off. quiet = only errors. Throws Error(Usage) on an unknown level.
void setup_logging(const std::string& level, bool quiet);

// Wall-clock stopwatch in seconds.
class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  void reset() { start_ = std::chrono::steady_clock::now(); }

 private:
  std::chrono::steady_clock::time_point start_;
};

}  // namespace inflatable
