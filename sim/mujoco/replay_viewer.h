// `shapeprobe view RUN_DIR`: a GLFW window replaying a run (issue 7) with sim/replay.h's cursor and playback
// and the drawing of replay_renderer.h.
//
// Keys: space play/pause, + / - speed, right arrow step, left arrow step back, shift+right / shift+left jump
// to the next / previous sample insertion, home / end start / end, 1..6 toggle the layers (gantry, beam,
// samples, facets, paths, object), h the help text, escape or q quit. Mouse: left drag orbits, wheel zooms.
//
// libglfw.so.3 and libGL.so.1 are opened at run time (the build links no windowing library), so a machine
// without them, or without a display, gets a message instead of a crash.
#pragma once

#include <string>

namespace shapeprobe::sim {

/// Why the window cannot open ("" when it can): no DISPLAY / WAYLAND_DISPLAY, no libglfw.so.3, glfwInit fails.
std::string ViewerUnavailable();

/// Opens the window and replays `replay` until it is closed.
/// @throws std::runtime_error when the window cannot open (the message says why: no display, no GLFW);
///         RunDirectoryError / MujocoError from loading and drawing.
void RunReplayViewer(const std::string& run_dir);

}  // namespace shapeprobe::sim
