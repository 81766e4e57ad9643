// What `run` and `validate` share: loading a scenario with the command line's overrides, and messages.
#pragma once

#include <CLI/CLI.hpp>
#include <optional>
#include <string>
#include <vector>

#include "sim/scenario.h"

namespace shapeprobe::apps {

struct ScenarioArgs {
  std::string scenario;            ///< path of the YAML file
  std::vector<std::string> sets;   ///< --set key.path=value, in order
  std::string out;                 ///< --out DIR ("" when not given)
};

/// Adds SCENARIO and --set to `sub`.
void AddScenarioOptions(CLI::App& sub, ScenarioArgs* args);

/// Loads args.scenario with the overrides (--out becomes the last override, output.dir = the absolute DIR).
/// Prints the error to stderr and returns nullopt when the scenario is invalid.
std::optional<sim::Scenario> LoadForCli(const ScenarioArgs& args);

/// "x.yz" with 3 significant digits, for summaries.
std::string Short(double value);

}  // namespace shapeprobe::apps
