#include "apps/cli_common.h"

#include <cstdio>
#include <filesystem>

namespace shapeprobe::apps {

void AddScenarioOptions(CLI::App& sub, ScenarioArgs* args) {
  sub.add_option("SCENARIO", args->scenario, "Scenario file (YAML, documented in scenarios/README.md)")->required();
  sub.add_option("--set", args->sets,
                 "Override a scenario value before validation, e.g. --set epsilon=0.05 --set omega.ball.radius=3 "
                 "--set interior_points[0].point=[1,0,0] (repeatable; the value is YAML)")
      ->type_name("KEY.PATH=VALUE")
      ->allow_extra_args(false);
}

std::optional<sim::Scenario> LoadForCli(const ScenarioArgs& args) {
  std::vector<std::string> overrides = args.sets;
  if (!args.out.empty()) {
    // A double-quoted YAML string, so that any folder name stays a string.
    std::string quoted = "\"";
    for (char c : std::filesystem::absolute(args.out).lexically_normal().string()) {
      if (c == '"' || c == '\\') quoted += '\\';
      quoted += c;
    }
    overrides.push_back("output.dir=" + quoted + "\"");
  }
  try {
    return sim::LoadScenario(args.scenario, overrides);
  } catch (const sim::ScenarioError& e) {
    std::fprintf(stderr, "shapeprobe: invalid scenario: %s\n", e.what());
  }
  return std::nullopt;
}

std::string Short(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.3g", value);
  return buffer;
}

}  // namespace shapeprobe::apps
