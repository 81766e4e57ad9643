// `shapeprobe validate SCENARIO [--set ...] [--print]`: loads and checks a scenario, builds its world
// (compiling formulas, loading assets), probes nothing.
#include <cstdio>
#include <exception>
#include <memory>

#include "apps/cli_common.h"
#include "apps/command_registry.h"
#include "apps/device_factory.h"
#include "apps/exit_codes.h"

namespace shapeprobe::apps {
namespace {

struct ValidateArgs {
  ScenarioArgs scenario;
  bool print = false;
};

int Validate(const ValidateArgs& args) {
  const std::optional<sim::Scenario> s = LoadForCli(args.scenario);
  if (!s) return kExitInvalidInput;
  try {
    s->probe.Validate();
    MakeDevice(*s);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shapeprobe: invalid scenario: %s\n", e.what());
    return kExitInvalidInput;
  }
  // With --print stdout is the resolved scenario alone (a file that loads again); the verdict goes to stderr.
  if (args.print) std::fputs(s->resolved_yaml.c_str(), stdout);
  std::fprintf(args.print ? stderr : stdout, "%s: valid (%s, %zu interior point%s, epsilon %s, epsilon_s %s)\n",
              s->path.c_str(), s->name.c_str(),
              s->probe.interior_points.size(), s->probe.interior_points.size() == 1 ? "" : "s",
              Short(s->probe.epsilon).c_str(), Short(s->probe.epsilon_s).c_str());
  return kExitConverged;
}

const bool kRegistered = RegisterCommand(
    {"validate", "Check a scenario file (and its --set overrides) without probing", 20, [](CLI::App& sub) {
       auto args = std::make_shared<ValidateArgs>();
       AddScenarioOptions(sub, &args->scenario);
       sub.add_flag("--print", args->print, "Print the resolved scenario (defaults and overrides applied) as YAML")
           ->disable_flag_override();  // --print=3 is a usage error, not true
       return [args] { return Validate(*args); };
     }});

}  // namespace
}  // namespace shapeprobe::apps
