#include "inflatable/core/log.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>

#include "inflatable/core/error.hpp"

namespace inflatable {

void setup_logging(const std::string& level, bool quiet) {
  auto logger = spdlog::stderr_color_mt("inflatable");
  logger->set_pattern("[%H:%M:%S.%e] %^%l%$ %v");
  spdlog::set_default_logger(logger);
  if (quiet) {
    spdlog::set_level(spdlog::level::err);
    return;
  }
  auto lvl = spdlog::level::from_str(level);
  if (lvl == spdlog::level::off && level != "off")
    throw Error(ErrorKind::Usage, "--log-level: unknown level '" + level +
                                      "' (use trace, debug, info, warn, error or off)");
  spdlog::set_level(lvl);
}

}  // namespace inflatable
