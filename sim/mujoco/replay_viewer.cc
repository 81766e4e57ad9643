#include "sim/mujoco/replay_viewer.h"

#include <GLFW/glfw3.h>
#include <dlfcn.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <stdexcept>

#include "sim/image.h"
#include "sim/mujoco/mujoco_model.h"
#include "sim/mujoco/replay_renderer.h"
#include "sim/replay.h"

namespace shapeprobe::sim {
namespace {

constexpr int kWindowWidth = 1280;   // [px]
constexpr int kWindowHeight = 800;   // [px]
constexpr double kOrbitDegreesPerPixel = 0.3;
constexpr double kZoomPerWheelStep = 0.9;

// The GLFW functions the viewer uses, from libglfw.so.3 opened at run time.
struct Glfw {
  void* library = nullptr;
  decltype(&glfwInit) Init = nullptr;
  decltype(&glfwTerminate) Terminate = nullptr;
  decltype(&glfwCreateWindow) CreateWindow = nullptr;
  decltype(&glfwDestroyWindow) DestroyWindow = nullptr;
  decltype(&glfwMakeContextCurrent) MakeContextCurrent = nullptr;
  decltype(&glfwSwapInterval) SwapInterval = nullptr;
  decltype(&glfwWindowShouldClose) WindowShouldClose = nullptr;
  decltype(&glfwSetWindowShouldClose) SetWindowShouldClose = nullptr;
  decltype(&glfwSwapBuffers) SwapBuffers = nullptr;
  decltype(&glfwPollEvents) PollEvents = nullptr;
  decltype(&glfwGetFramebufferSize) GetFramebufferSize = nullptr;
  decltype(&glfwSetKeyCallback) SetKeyCallback = nullptr;
  decltype(&glfwSetScrollCallback) SetScrollCallback = nullptr;
  decltype(&glfwSetCursorPosCallback) SetCursorPosCallback = nullptr;
  decltype(&glfwGetMouseButton) GetMouseButton = nullptr;
  decltype(&glfwSetWindowUserPointer) SetWindowUserPointer = nullptr;
  decltype(&glfwGetWindowUserPointer) GetWindowUserPointer = nullptr;
  decltype(&glfwSetErrorCallback) SetErrorCallback = nullptr;

  // "" on success.
  std::string Load() {
    // libGL first, global: GLFW opens it locally, and libmujoco looks up glXGetProcAddressARB globally.
    if (dlopen("libGL.so.1", RTLD_NOW | RTLD_GLOBAL) == nullptr) return "cannot load libGL.so.1 (install libgl1)";
    library = dlopen("libglfw.so.3", RTLD_NOW | RTLD_LOCAL);
    if (library == nullptr) return "cannot load libglfw.so.3 (install libglfw3)";
    bool ok = true;
    auto get = [&](auto* fn, const char* name) {
      *fn = reinterpret_cast<std::remove_pointer_t<decltype(fn)>>(dlsym(library, name));
      ok = ok && *fn != nullptr;
    };
    get(&Init, "glfwInit");
    get(&Terminate, "glfwTerminate");
    get(&CreateWindow, "glfwCreateWindow");
    get(&DestroyWindow, "glfwDestroyWindow");
    get(&MakeContextCurrent, "glfwMakeContextCurrent");
    get(&SwapInterval, "glfwSwapInterval");
    get(&WindowShouldClose, "glfwWindowShouldClose");
    get(&SetWindowShouldClose, "glfwSetWindowShouldClose");
    get(&SwapBuffers, "glfwSwapBuffers");
    get(&PollEvents, "glfwPollEvents");
    get(&GetFramebufferSize, "glfwGetFramebufferSize");
    get(&SetKeyCallback, "glfwSetKeyCallback");
    get(&SetScrollCallback, "glfwSetScrollCallback");
    get(&SetCursorPosCallback, "glfwSetCursorPosCallback");
    get(&GetMouseButton, "glfwGetMouseButton");
    get(&SetWindowUserPointer, "glfwSetWindowUserPointer");
    get(&GetWindowUserPointer, "glfwGetWindowUserPointer");
    get(&SetErrorCallback, "glfwSetErrorCallback");
    return ok ? "" : "libglfw.so.3 lacks GLFW 3.3 functions";
  }
};

Glfw& TheGlfw() {
  static Glfw glfw;
  return glfw;
}

std::string& GlfwError() {
  static std::string error;
  return error;
}

struct ViewerState {
  Replay* replay = nullptr;
  ReplayRenderer* renderer = nullptr;
  Playback playback;
  bool help = true;
  double last_x = 0.0, last_y = 0.0;
  bool have_cursor = false;
};

void OnKey(GLFWwindow* window, int key, int, int action, int mods) {
  if (action != GLFW_PRESS && action != GLFW_REPEAT) return;
  auto* v = static_cast<ViewerState*>(TheGlfw().GetWindowUserPointer(window));
  Replay& r = *v->replay;
  const bool shift = (mods & GLFW_MOD_SHIFT) != 0;
  switch (key) {
    case GLFW_KEY_SPACE: v->playback.TogglePlay(); break;
    case GLFW_KEY_EQUAL:
    case GLFW_KEY_KP_ADD: v->playback.Faster(); break;
    case GLFW_KEY_MINUS:
    case GLFW_KEY_KP_SUBTRACT: v->playback.Slower(); break;
    case GLFW_KEY_RIGHT:
      if (shift) r.Seek(r.NextSamplePosition());
      else r.Step();
      break;
    case GLFW_KEY_LEFT:
      if (shift) {
        // Back to the previous sample insertion.
        int64_t p = r.position() - 1;
        while (p > 0 && r.run().events.kind(p - 1) != TrajectoryEvent::Kind::kSample) --p;
        r.Seek(p);
      } else {
        r.StepBack();
      }
      break;
    case GLFW_KEY_HOME: r.JumpToStart(); break;
    case GLFW_KEY_END: r.JumpToEnd(); break;
    case GLFW_KEY_H: v->help = !v->help; break;
    case GLFW_KEY_ESCAPE:
    case GLFW_KEY_Q: TheGlfw().SetWindowShouldClose(window, GLFW_TRUE); break;
    default:
      if (key >= GLFW_KEY_1 && key < GLFW_KEY_1 + kLayerCount) r.layers().ToggleKey(static_cast<char>('1' + key - GLFW_KEY_1));
  }
}

void OnScroll(GLFWwindow* window, double, double dy) {
  auto* v = static_cast<ViewerState*>(TheGlfw().GetWindowUserPointer(window));
  ReplayCamera& c = v->renderer->camera();
  if (c.distance <= 0.0) c.distance = ReplayCamera::kDistanceFactor * v->renderer->scale();
  c.distance *= std::pow(kZoomPerWheelStep, dy);
}

void OnCursor(GLFWwindow* window, double x, double y) {
  auto* v = static_cast<ViewerState*>(TheGlfw().GetWindowUserPointer(window));
  if (v->have_cursor && TheGlfw().GetMouseButton(window, GLFW_MOUSE_BUTTON_LEFT) == GLFW_PRESS) {
    ReplayCamera& c = v->renderer->camera();
    c.azimuth -= kOrbitDegreesPerPixel * (x - v->last_x);
    c.elevation = std::clamp(c.elevation - kOrbitDegreesPerPixel * (y - v->last_y), -89.0, 89.0);
  }
  v->last_x = x;
  v->last_y = y;
  v->have_cursor = true;
}

}  // namespace

std::string ViewerUnavailable() {
  const char* x = std::getenv("DISPLAY");
  const char* wayland = std::getenv("WAYLAND_DISPLAY");
  if ((x == nullptr || *x == '\0') && (wayland == nullptr || *wayland == '\0')) {
    return "no display (DISPLAY and WAYLAND_DISPLAY are unset); use `shapeprobe render RUN_DIR --out DIR` for "
           "pictures without a display, or run under xvfb-run";
  }
  Glfw& glfw = TheGlfw();
  if (glfw.library == nullptr) {
    const std::string why = glfw.Load();
    if (!why.empty()) return why;
  }
  return "";
}

void ViewerOptions::Validate() const {
  if (frames < 0) throw std::invalid_argument("viewer: frames must be >= 0 (got " + std::to_string(frames) + ")");
  if (!screenshot.empty() && frames == 0)
    throw std::invalid_argument("viewer: a screenshot needs frames > 0 (it is of the last frame)");
}

ViewerReport RunReplayViewer(const std::string& run_dir, const ViewerOptions& options) {
  options.Validate();
  const std::string unavailable = ViewerUnavailable();  // before seconds of reading a long run
  if (!unavailable.empty()) throw std::runtime_error(unavailable);
  return RunReplayViewer(LoadRunDirectory(run_dir), options);
}

ViewerReport RunReplayViewer(RunData run, const ViewerOptions& options) {
  options.Validate();
  const std::string unavailable = ViewerUnavailable();
  if (!unavailable.empty()) throw std::runtime_error(unavailable);
  Replay replay(std::move(run));
  // A jump far ahead re-runs the core up to there, which can take a minute: say so on the terminal meanwhile.
  if (ReplayHistory* history = replay.history()) {
    const int64_t total = replay.size();
    history->SetProgress([total](int64_t position) {
      std::fprintf(stderr, "shapeprobe view: re-running the core: event %lld of %lld\n",
                   static_cast<long long>(position), static_cast<long long>(total));
    });
  }
  Glfw& glfw = TheGlfw();
  glfw.SetErrorCallback([](int, const char* what) { GlfwError() = what; });
  if (!glfw.Init()) throw std::runtime_error("cannot open a window: glfwInit failed (" + GlfwError() + ")");
  struct Terminate {
    ~Terminate() { TheGlfw().Terminate(); }
  } terminate;
  GLFWwindow* window = glfw.CreateWindow(kWindowWidth, kWindowHeight, ("shapeprobe view " + replay.run().dir).c_str(),
                                         nullptr, nullptr);
  if (window == nullptr) throw std::runtime_error("cannot open a window: " + GlfwError());
  struct Destroy {
    GLFWwindow* w;
    ~Destroy() { TheGlfw().DestroyWindow(w); }
  } destroy{window};
  glfw.MakeContextCurrent(window);
  glfw.SwapInterval(1);

  InstallMujocoHandlers();
  ReplayRenderer renderer(replay);
  renderer.CreateGl(kWindowWidth, kWindowHeight);
  ViewerState v;
  v.replay = &replay;
  v.renderer = &renderer;
  glfw.SetWindowUserPointer(window, &v);
  glfw.SetKeyCallback(window, OnKey);
  glfw.SetScrollCallback(window, OnScroll);
  glfw.SetCursorPosCallback(window, OnCursor);

  ViewerReport report;
  auto last = std::chrono::steady_clock::now();
  while (!glfw.WindowShouldClose(window)) {
    const auto now = std::chrono::steady_clock::now();
    const double dt = std::chrono::duration<double>(now - last).count();
    last = now;
    if (options.frames > 0) {
      // Frame k of F shows position round(k N / (F - 1)): the first the start, the last the end.
      const int64_t k = report.frames;
      replay.Seek(options.frames == 1 ? replay.size() : (k * replay.size()) / (options.frames - 1));
    } else {
      const int64_t steps = v.playback.Advance(dt);
      if (steps > 0) replay.Seek(replay.position() + steps);
      if (replay.at_end() && v.playback.playing()) v.playback.Pause();
    }
    int w = 0, h = 0;
    glfw.GetFramebufferSize(window, &w, &h);
    std::string help = options.frames > 0
                           ? "auto-play: frame " + std::to_string(report.frames + 1) + " of " +
                                 std::to_string(options.frames)
                           : std::string(v.playback.playing() ? "playing" : "paused") + " at " +
                                 std::to_string(static_cast<int>(v.playback.speed())) + " events/s";
    if (v.help) {
      help += "   space play/pause  +/- speed  right/left step  shift+right/left next/previous sample  "
              "home/end  h help  q quit\nlayers: " + replay.layers().Describe();
    }
    renderer.Draw(replay.State(), replay.layers(), 0, 0, w, h, true, true, help);
    ++report.frames;
    report.width = w;
    report.height = h;
    const bool last_frame = options.frames > 0 && report.frames >= options.frames;
    if (last_frame && !options.screenshot.empty()) WritePng(renderer.ReadPixels(w, h), options.screenshot);
    glfw.SwapBuffers(window);
    glfw.PollEvents();
    if (last_frame) break;
  }
  report.final_position = replay.position();
  return report;
}

}  // namespace shapeprobe::sim
