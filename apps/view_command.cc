// `shapeprobe view RUN_DIR [--frames N [--screenshot PNG]]`: replays a run directory in a window
// (sim/mujoco/replay_viewer.h, issue 7). Without a display it fails with a message and exit code 2. With
// --frames the window plays the run over N frames and closes by itself (exit 0): for xvfb-run on CI.
#include <cstdint>
#include <cstdio>
#include <exception>
#include <memory>
#include <string>
#include <utility>

#include "apps/command_registry.h"
#include "apps/exit_codes.h"
#include "sim/replay.h"

#if SHAPEPROBE_HAS_MUJOCO
#include "sim/mujoco/replay_viewer.h"
#endif

namespace shapeprobe::apps {
namespace {

struct ViewArgs {
  std::string run_dir;
  int64_t frames = 0;
  std::string screenshot;
};

int View(const ViewArgs& args) {
  const std::string& run_dir = args.run_dir;
  if (args.frames < 0 || (!args.screenshot.empty() && args.frames == 0)) {
    if (args.frames < 0)
      std::fprintf(stderr, "shapeprobe view: --frames %lld: allowed: 0 (until the window closes) or more frames\n",
                   static_cast<long long>(args.frames));
    else
      std::fprintf(stderr, "shapeprobe view: --screenshot needs --frames N >= 1 (the run played over N frames, then "
                           "the shot)\n");
    return kExitInvalidInput;
  }
  sim::RunData run;
  try {
    // Check the run directory first: its errors are the user's to fix whether or not there is a display. Read
    // once (a long run's trajectory takes seconds).
    std::fprintf(stderr, "shapeprobe view: reading %s\n", run_dir.c_str());
    run = sim::LoadRunDirectory(run_dir);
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
    sim::ViewerOptions options;
    options.frames = args.frames;
    options.screenshot = args.screenshot;
    const sim::ViewerReport report = sim::RunReplayViewer(std::move(run), options);
    if (args.frames > 0) {
      std::printf("drew %lld frames at %d x %d px, ended at event %lld\n", static_cast<long long>(report.frames),
                  report.width, report.height, static_cast<long long>(report.final_position));
      if (!args.screenshot.empty()) std::printf("  %s\n", args.screenshot.c_str());
    }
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
    {"view", "Replay a run directory in a window (space, +/-, arrows, home/end, 1-7 layers)", 40,
     [](CLI::App& sub) {
       auto args = std::make_shared<ViewArgs>();
       sub.add_option("run_dir", args->run_dir, "Run directory written by `shapeprobe run`")->required();
       sub.add_option("--frames", args->frames,
                      "Play the run over N frames from start to end, then close the window (exit 0)");
       sub.add_option("--screenshot", args->screenshot, "With --frames: write the last frame as this PNG");
       return [args] { return View(*args); };
     }});

}  // namespace
}  // namespace shapeprobe::apps
