// Draws a replay state (sim/replay.h) with MuJoCo's renderer: the run's world (object, gantry posed at the
// device position and aimed along the last beam) from a generated MJCF, plus scene geoms added after
// mjv_updateScene: the beam, the samples, the executed paths, the active Voronoi graph (lines), and the
// facets of Del^v (true or approximated, sim/replay.h) through the mesh overlay trick of
// shared/notes/mujoco-2.2.2.md (two placeholder meshes, good and bad, whose triangles are rewritten and
// re-uploaded when the shown facets change).
//
// Colours: object light grey and translucent (so the facets inside it show), facets red (good) / green (bad) as in
// Section 7 of the paper, the active Voronoi graph light blue (the paper's blue), samples blue, beam yellow
// (orange when it missed), paths cyan (positioning), magenta (detection), white (initialization); bright since
// the last sample, faint before; the move being executed thick white.
//
// Usage: construct (compiles the scene; no OpenGL needed), then with an OpenGL context current call
// CreateGl() once and Draw() / RenderImage() per frame. Not copyable; one thread.
#pragma once

#include <memory>
#include <string>

#include "sim/image.h"
#include "sim/replay.h"

namespace shapeprobe::sim {

inline constexpr float kBeamRgba[4] = {1.0f, 0.85f, 0.0f, 1.0f};       ///< a beam that hit
inline constexpr float kMissBeamRgba[4] = {1.0f, 0.45f, 0.0f, 0.8f};   ///< a beam that missed
inline constexpr float kGoodFacetRgba[4] = {0.85f, 0.12f, 0.12f, 1.0f};
inline constexpr float kBadFacetRgba[4] = {0.15f, 0.75f, 0.2f, 1.0f};
inline constexpr float kSampleRgba[4] = {0.15f, 0.35f, 1.0f, 1.0f};
/// The active Voronoi graph (lines come out about twice as bright: the scene lights them twice over).
inline constexpr float kVoronoiRgba[4] = {0.12f, 0.24f, 0.5f, 1.0f};

/// Camera of the replay: orbiting the scene centre (Omega's centre).
struct ReplayCamera {
  double azimuth = 60.0;     ///< [deg]
  double elevation = -25.0;  ///< [deg]
  double distance = 0.0;     ///< [m]; 0: kDistanceFactor x (Omega's circumradius + standoff)
  static constexpr double kDistanceFactor = 3.8;
};

class ReplayRenderer {
 public:
  /// Builds and compiles the scene of `replay`'s run (kept by reference: it must outlive the renderer). A world
  /// that cannot be shown (scenario gone, mesh file missing) still renders everything else; `notes()` says why.
  /// @throws MujocoError when even the fallback scene does not compile.
  explicit ReplayRenderer(const Replay& replay);
  ReplayRenderer(const ReplayRenderer&) = delete;
  ReplayRenderer& operator=(const ReplayRenderer&) = delete;
  ~ReplayRenderer();

  /// Creates MuJoCo's rendering context in the current OpenGL context, with an offscreen buffer of at least
  /// `offscreen_width` x `offscreen_height` px. @throws MujocoError.
  void CreateGl(int offscreen_width, int offscreen_height);

  /// Renders `state` into the current framebuffer: the window's when `window` is true, else the offscreen
  /// one; viewport (x, y, w, h) in pixels from the bottom left. `text` adds the on-screen overlay (with
  /// `extra_help` at the bottom); a non-empty `caption` is drawn top left instead when `text` is false.
  /// @pre CreateGl was called.
  void Draw(const ReplayState& state, const Layers& layers, int x, int y, int w, int h, bool window,
            bool text, const std::string& extra_help = "", const std::string& caption = "");

  /// Renders offscreen at w x h px and reads the pixels back (top row first).
  /// @pre CreateGl(w', h') with w' >= w, h' >= h.
  Image RenderImage(const ReplayState& state, const Layers& layers, int w, int h, bool text = true,
                    const std::string& caption = "");

  /// Reads the w x h px at the bottom left of the buffer the last Draw() rendered into (top row first).
  /// @pre Draw() was called with a viewport of at least w x h.
  Image ReadPixels(int w, int h) const;

  /// Pixel (column from the left, row from the top) of world point p in the last frame drawn, whose viewport
  /// was w x h. Returns false when p is behind the camera.
  bool Project(const Vec3& p, double* column, double* row) const;

  ReplayCamera& camera() { return camera_; }
  /// Scene centre [m] and size (Omega's circumradius + standoff, or the samples' extent) [m].
  const Vec3& center() const { return center_; }
  double scale() const { return scale_; }
  /// True when the scene shows the gantry / the object.
  bool has_gantry() const;
  bool has_object() const;
  /// Why parts of the world are not shown ("" when everything is).
  const std::string& notes() const { return notes_; }

  /// The overlay text: a left column of names and a right column of values, and the footer.
  static void OverlayText(const Replay& replay, const ReplayState& state, std::string* names,
                          std::string* values, std::string* footer);

 private:
  struct Impl;
  const Replay& replay_;
  ReplayCamera camera_;
  Vec3 center_ = Vec3::Zero();
  double scale_ = 1.0;
  std::string notes_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace shapeprobe::sim
