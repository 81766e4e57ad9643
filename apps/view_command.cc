// `shapeprobe view RUN_DIR`: replays a run directory in a window (sim/mujoco/replay_viewer.h, issue 7).
// Without a display it fails with a message and exit code 2.
#include <cstdio>
#include <exception>
#include <memory>
#include <string>

#include "apps/command_registry.h"
#include "apps/exit_codes.h"
#include "sim/replay.h"

#if SHAPEPROBE_HAS_MUJOCO
#include "sim/mujoco/replay_viewer.h"
#endif

namespace shapeprobe::apps {
namespace {

int View(const std::string& run_dir) {
  try {
    // Check the run directory first: its errors are the user's to fix whether or not there is a display.
    const sim::RunData run = sim::LoadRunDirectory(run_dir);
    for (const std::string& note : run.notes) std::fprintf(stderr, "shapeprobe view: note: %s\n", note.c_str());
  } catch (const sim::RunDirectoryError& e) {
    std::fprintf(stderr, "shapeprobe view: %s\n", e.what());
    return kExitInvalidInput;
  }
#if SHAPEPROBE_HAS_MUJOCO
  const std::string unavailable = sim::ViewerUnavailable();
  if (!unavailable.empty()) {
    std::fprintf(stderr, "shapeprobe view: cannot open a window: %s\n", unavailable.c_str());
    return kExitInvalidInput;
  }
  try {
    sim::RunReplayViewer(run_dir);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shapeprobe view: %s\n", e.what());
    return kExitInvalidInput;
  }
  return kExitConverged;
#else
  std::fprintf(stderr, "shapeprobe view: this shapeprobe was built without MuJoCo (the viewer needs it)\n");
  return kExitInvalidInput;
#endif
}

const bool kRegistered = RegisterCommand(
    {"view", "Replay a run directory in a window (space, +/-, arrows, home/end, 1-6 layers)", 40,
     [](CLI::App& sub) {
       auto run_dir = std::make_shared<std::string>();
       sub.add_option("run_dir", *run_dir, "Run directory written by `shapeprobe run`")->required();
       return [run_dir] { return View(*run_dir); };
     }});

}  // namespace
}  // namespace shapeprobe::apps
