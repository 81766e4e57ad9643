// Subcommands of `shapeprobe`. Each apps/*_command.cc registers itself with a static initializer, so adding a
// subcommand (e.g. `bench`) means adding one file to apps/, not editing main.cc:
//
//   const bool kRegistered = RegisterCommand({"bench", "Run a suite of scenarios", 30, [](CLI::App& sub) {
//     auto args = std::make_shared<BenchArgs>();
//     sub.add_option("suite", args->suite, "Suite file")->required();
//     return [args] { return RunBench(*args); };
//   }});
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace shapeprobe::apps {

struct Command {
  std::string name;
  std::string description;
  int order = 0;  ///< position in `--help` (ascending)
  /// Adds the subcommand's options to `sub` and returns what runs it (returning the exit code).
  std::function<std::function<int()>(CLI::App& sub)> setup;
};

/// Adds `command` to the registry. Returns true (for use in a static initializer).
bool RegisterCommand(Command command);
/// All registered commands, sorted by order then name.
std::vector<Command> RegisteredCommands();

}  // namespace shapeprobe::apps
