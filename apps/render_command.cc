// `shapeprobe render RUN_DIR --out DIR [--events 0,100,last] [--size 640x480] [--sheet N]`: the replay of a run
// directory drawn offscreen with no display (EGL surfaceless, else OSMesa): PNG stills at the chosen events,
// a contact sheet of the run, the cost plot as SVG, and RUN_DIR/scene.xml for mujoco-simulate (issue 7).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "apps/command_registry.h"
#include "apps/exit_codes.h"
#include "sim/cost_plot.h"
#include "sim/image.h"
#include "sim/replay.h"

#if SHAPEPROBE_HAS_MUJOCO
#include "sim/mujoco/gl_context.h"
#include "sim/mujoco/mujoco_model.h"
#include "sim/mujoco/replay_renderer.h"
#include "sim/mujoco/run_scene.h"
#endif

namespace shapeprobe::apps {
namespace {

constexpr int kMaxSide = 4096;  // [px] largest --size side

struct RenderArgs {
  std::string run_dir;
  std::string out;
  std::string events = "last";
  std::string size = "640x480";
  int sheet = 12;
  std::string layers = "all";
  bool no_scene = false;
};

// --layers: "all" or names of sim::Layers separated by commas (the layers drawn; the others are off).
bool ParseLayers(const std::string& text, sim::Layers* layers) {
  if (text == "all") return true;
  for (int i = 0; i < sim::kLayerCount; ++i) layers->Set(static_cast<sim::Layer>(i), false);
  size_t at = 0;
  while (at <= text.size()) {
    const size_t comma = std::min(text.find(',', at), text.size());
    const std::string name = text.substr(at, comma - at);
    bool known = false;
    for (int i = 0; i < sim::kLayerCount && !known; ++i) {
      if (name != sim::Layers::Name(static_cast<sim::Layer>(i))) continue;
      layers->Set(static_cast<sim::Layer>(i), true);
      known = true;
    }
    if (!known) return false;
    at = comma + 1;
  }
  return true;
}

bool ParseSize(const std::string& text, int* w, int* h) {
  const size_t x = text.find('x');
  if (x == std::string::npos) return false;
  try {
    size_t a = 0, b = 0;
    *w = std::stoi(text.substr(0, x), &a);
    *h = std::stoi(text.substr(x + 1), &b);
    return a == x && b == text.size() - x - 1 && *w >= 16 && *h >= 16 && *w <= kMaxSide && *h <= kMaxSide;
  } catch (const std::exception&) {
    return false;
  }
}

int Render(const RenderArgs& args) {
  int w = 0, h = 0;
  if (!ParseSize(args.size, &w, &h)) {
    std::fprintf(stderr, "shapeprobe render: --size %s: expected WIDTHxHEIGHT, each in [16, %d] px\n",
                 args.size.c_str(), kMaxSide);
    return kExitInvalidInput;
  }
  sim::Layers layers;
  if (!ParseLayers(args.layers, &layers)) {
    std::string names;
    for (int i = 0; i < sim::kLayerCount; ++i) names += std::string(", ") + sim::Layers::Name(static_cast<sim::Layer>(i));
    std::fprintf(stderr, "shapeprobe render: --layers %s: expected all or a comma-separated list of%s\n",
                 args.layers.c_str(), names.substr(1).c_str());
    return kExitInvalidInput;
  }
  if (args.sheet < 1 || args.sheet > 64) {
    std::fprintf(stderr, "shapeprobe render: --sheet %d: allowed 1 .. 64 frames\n", args.sheet);
    return kExitInvalidInput;
  }
  // Progress, a plain line per stage and frame on stderr: a long run's trajectory takes seconds to read, and the
  // core's re-run to a frame (sim/replay_history.h) up to minutes.
  const auto start = std::chrono::steady_clock::now();
  const auto progress = [&start](const std::string& what) {
    std::fprintf(stderr, "shapeprobe render: %6.1f s  %s\n",
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), what.c_str());
  };
  std::unique_ptr<sim::Replay> replay;
  std::vector<int64_t> positions;
  try {
    progress("reading " + args.run_dir);
    replay = std::make_unique<sim::Replay>(sim::LoadRunDirectory(args.run_dir));
    positions = replay->ParsePositions(args.events);
  } catch (const sim::RunDirectoryError& e) {
    std::fprintf(stderr, "shapeprobe render: %s\n", e.what());
    return kExitInvalidInput;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "shapeprobe render: --events: %s\n", e.what());
    return kExitInvalidInput;
  }
  for (const std::string& note : replay->run().notes) std::fprintf(stderr, "shapeprobe render: note: %s\n", note.c_str());

  std::error_code ec;
  std::filesystem::create_directories(args.out, ec);
  if (ec) {
    std::fprintf(stderr, "shapeprobe render: %s: cannot create the output folder (%s)\n", args.out.c_str(),
                 ec.message().c_str());
    return kExitInvalidInput;
  }
  const std::filesystem::path out(args.out);
  std::vector<std::string> written;
  try {
    // The cost plot needs no OpenGL.
    sim::CostPlotOptions plot;
    plot.title = replay->run().name;
    plot.epsilon = replay->run().epsilon;
    {
      const std::string svg_path = (out / "costs.svg").string();
      std::ofstream svg(svg_path, std::ios::binary);
      svg << sim::CostPlotSvg(replay->CostCurve(), plot);
      svg.close();
      if (!svg) throw std::runtime_error(svg_path + ": cannot write");
      written.push_back(svg_path);
    }
#if SHAPEPROBE_HAS_MUJOCO
    // Mesa's software rasterizer (llvmpipe, the usual offscreen GL here) with worker threads grew by 75-300 MB a
    // frame over a contact sheet of a large run (the chair at 0.05: 1.2 -> 3.6 GB over 14 frames); drawing on
    // this thread only kept it flat for ~20 % more time a frame. A value the caller set is kept.
    setenv("LP_NUM_THREADS", "0", 0);
    sim::OffscreenGlContext gl(w, h);
    progress("building the scene (the object tessellated for display)");
    sim::ReplayRenderer renderer(*replay);
    const auto& run_notes = replay->run().notes;  // printed above; the renderer repeats the scenario's problem
    if (!renderer.notes().empty() &&
        std::find(run_notes.begin(), run_notes.end(), renderer.notes()) == run_notes.end())
      std::fprintf(stderr, "shapeprobe render: note: %s\n", renderer.notes().c_str());
    renderer.CreateGl(w, h);
    // The core's re-run first, as far as the run goes, with progress: the frames are then drawings only.
    if (sim::ReplayHistory* history = replay->history(); history != nullptr && history->available()) {
      progress("re-running the core over the run's probe log (" + std::to_string(replay->size()) + " events)");
      history->SetProgress([&](int64_t position) {
        progress("  re-run at event " + std::to_string(position) + " of " + std::to_string(replay->size()));
      });
      history->ComputeAll();
      history->SetProgress(nullptr);
    }
    const size_t frames_total = positions.size() + static_cast<size_t>(args.sheet);
    size_t frame = 0;
    const auto next_frame = [&](int64_t p) {
      progress("frame " + std::to_string(++frame) + "/" + std::to_string(frames_total) + " at event " +
               std::to_string(p) + " of " + std::to_string(replay->size()));
    };
    for (int64_t p : positions) {
      next_frame(p);
      const std::string path = (out / ("event_" + std::to_string(p) + ".png")).string();
      sim::WritePng(renderer.RenderImage(replay->StateAt(p), layers, w, h), path);
      written.push_back(path);
    }
    // Contact sheet: frames at evenly spaced positions (the last one is the end), at half size.
    const int tw = std::max(16, w / 2), th = std::max(16, h / 2);
    std::vector<sim::Image> frames;
    const int64_t n = replay->size();
    for (int i = 0; i < args.sheet; ++i) {
      const int64_t p = args.sheet == 1 ? n : (n * (i + 1)) / args.sheet;
      next_frame(p);
      const sim::ReplayState s = replay->StateAt(p);
      const std::string caption = "event " + std::to_string(p) + "/" + std::to_string(n) + "  N=" +
                                  std::to_string(s.samples) + "  probes " + std::to_string(s.probes);
      frames.push_back(renderer.RenderImage(s, layers, tw, th, false, caption));
    }
    const std::string sheet_path = (out / "contact_sheet.png").string();
    sim::WritePng(sim::ContactSheet(frames, args.sheet >= 4 ? 4 : args.sheet), sheet_path);
    written.push_back(sheet_path);
    if (!args.no_scene) {
      try {
        written.push_back(sim::WriteRunScene(replay->run()));
      } catch (const std::exception& e) {
        std::fprintf(stderr, "shapeprobe render: warning: no scene.xml in the run directory: %s\n", e.what());
      }
    }
    if (!replay->core_note().empty())
      std::fprintf(stderr, "shapeprobe render: note: %s\n", replay->core_note().c_str());
    std::printf("rendered with %s\n", gl.backend().c_str());
#else
    std::fprintf(stderr, "shapeprobe render: this shapeprobe was built without MuJoCo: only %s was written\n",
                 written.front().c_str());
    return kExitInternalError;
#endif
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shapeprobe render: %s\n", e.what());
    return kExitInternalError;
  }
  for (const std::string& path : written) std::printf("  %s\n", path.c_str());
  return kExitConverged;
}

const bool kRegistered = RegisterCommand(
    {"render", "Draw a run directory offscreen: PNG stills, a contact sheet, the cost plot (SVG), scene.xml", 50,
     [](CLI::App& sub) {
       auto args = std::make_shared<RenderArgs>();
       sub.add_option("run_dir", args->run_dir, "Run directory written by `shapeprobe run`")->required();
       sub.add_option("--out", args->out, "Folder for the images (created)")->required();
       sub.add_option("--events", args->events,
                      "Stills at these positions: events executed, integers in [0, N] or last (or end) (default: last)");
       sub.add_option("--size", args->size, "Still size WIDTHxHEIGHT [px] (default 640x480)");
       sub.add_option("--sheet", args->sheet, "Frames in the contact sheet (default 12)");
       sub.add_option("--layers", args->layers,
                      "Layers drawn: all (default) or a comma-separated list of gantry, beam, samples, facets, "
                      "paths, object, voronoi (the mesh alone: facets,samples)");
       sub.add_flag("--no-scene", args->no_scene, "Do not write RUN_DIR/scene.xml")
           ->disable_flag_override();  // --print=3 is a usage error, not true
       return [args] { return Render(*args); };
     }});

}  // namespace
}  // namespace shapeprobe::apps
