#include "apps/cli_common.h"

#include <time.h>

#include <atomic>
#include <csignal>
#include <cstdint>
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

namespace {
volatile std::sig_atomic_t g_stop_signal = 0;
std::atomic<int64_t> g_first_stop_ms{0};  // lock-free: safe in a handler
static_assert(std::atomic<int64_t>::is_always_lock_free);

extern "C" void OnStopSignal(int sig) {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);  // async-signal-safe
  const int64_t ms = static_cast<int64_t>(now.tv_sec) * 1000 + now.tv_nsec / 1000000;
  if (g_stop_signal == 0) {
    g_first_stop_ms = ms;
    g_stop_signal = sig;
    return;
  }
  if (sig == g_stop_signal && ms - g_first_stop_ms < 500) return;
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}
}  // namespace

void InstallStopHandlers() {
  g_stop_signal = 0;
  struct sigaction action {};
  action.sa_handler = OnStopSignal;
  sigemptyset(&action.sa_mask);
  sigaddset(&action.sa_mask, SIGINT);
  sigaddset(&action.sa_mask, SIGTERM);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

int StopSignal() { return g_stop_signal; }

const char* StopSignalText() {
  return g_stop_signal == SIGTERM ? "terminated (SIGTERM)" : "interrupted by Ctrl-C (SIGINT)";
}

}  // namespace shapeprobe::apps
