// `shapeprobe view RUN_DIR`: a GLFW window replaying a run (issue 7) with sim/replay.h's cursor and playback
// and the drawing of replay_renderer.h.
//
// Keys: space play/pause, + / - speed, right arrow step, left arrow step back, shift+right / shift+left jump
// to the next / previous sample insertion, home / end start / end, 1..7 toggle the layers (gantry, beam,
// samples, facets, paths, object, voronoi), h the help text, escape or q quit. Mouse: left drag orbits, wheel
// zooms.
//
// libglfw.so.3 and libGL.so.1 are opened at run time (the build links no windowing library), so a machine
// without them, or without a display, gets a message instead of a crash. Under `xvfb-run` the window opens
// on the virtual display; ViewerOptions::frames makes such a run end by itself (tests, CI).
#pragma once

#include <cstdint>
#include <string>

namespace shapeprobe::sim {

struct RunData;  // sim/replay.h

/// Why the window cannot open ("" when it can): no DISPLAY / WAYLAND_DISPLAY, no libglfw.so.3, glfwInit fails.
std::string ViewerUnavailable();

struct ViewerOptions {
  /// > 0: play the run from the start over this many frames (the last one at the end of the run), then close
  /// the window; 0: interactive, until the window is closed.
  int64_t frames = 0;
  /// With frames > 0: a PNG of the last frame's window contents is written here ("" for none).
  std::string screenshot;
  /// @throws std::invalid_argument naming the field.
  void Validate() const;
};

/// What a viewer session did.
struct ViewerReport {
  int64_t frames = 0;         ///< frames drawn
  int64_t final_position = 0; ///< the replay's position when the window closed
  int width = 0, height = 0;  ///< framebuffer size of the last frame [px]
};

/// Opens the window and replays the run in `run_dir` until it is closed (or options.frames are drawn).
/// @throws std::runtime_error when the window cannot open (the message says why: no display, no GLFW);
///         RunDirectoryError / MujocoError from loading and drawing; std::invalid_argument for bad options.
ViewerReport RunReplayViewer(const std::string& run_dir, const ViewerOptions& options = {});
/// The same for a run directory already read (LoadRunDirectory): a long run's trajectory takes seconds to read.
ViewerReport RunReplayViewer(RunData run, const ViewerOptions& options = {});

}  // namespace shapeprobe::sim
