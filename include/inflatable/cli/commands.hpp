// Subcommands of the `inflatable` program. Each registers its options on the app and returns the action
// to run when it was selected. Actions throw inflatable::Error; main() maps them to exit codes.
#pragma once
#include <CLI/CLI.hpp>
#include <functional>

namespace inflatable::cli {

using Action = std::function<int()>;

Action register_flatten(CLI::App& app);
Action register_simulate(CLI::App& app);
Action register_trace(CLI::App& app);

}  // namespace inflatable::cli
