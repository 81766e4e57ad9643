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

/// Ctrl-C and SIGTERM for `run` and `bench`: the first one is recorded (StopSignal) and the command stops at
/// its next check and writes what it has; a second one ends the process at once, but not the same signal again
/// within 500 ms (timeout(1) signals its command and then the command's process group, twice within
/// microseconds: the run died of the second half the time before writing anything). Both signals are masked
/// while the handler runs, so the two never interleave. Clears the recorded signal.
void InstallStopHandlers();
/// The first SIGINT or SIGTERM since InstallStopHandlers(), 0 when none.
int StopSignal();
/// "interrupted by Ctrl-C (SIGINT)" or "terminated (SIGTERM)".
const char* StopSignalText();

}  // namespace shapeprobe::apps
