// An OpenGL context without a display, for MuJoCo's renderer (shared/notes/mujoco-2.2.2.md, "Rendering without
// a display"): EGL surfaceless (Mesa, no X server) first, OSMesa as the fallback.
//
// libmujoco links no GL library: at mjr_makeContext it looks for eglGetProcAddress, then OSMesaGetProcAddress,
// then glXGetProcAddressARB among the libraries already loaded. The backend library is therefore opened at run
// time (dlopen, RTLD_GLOBAL) and only once it works, so that MuJoCo finds the backend in use and no other.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>

namespace shapeprobe::sim {

/// No headless OpenGL context could be created; what() lists what each backend said.
class GlUnavailable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A current OpenGL context on this thread, with no window. Not copyable; one per thread at a time.
class OffscreenGlContext {
 public:
  /// Creates the context and makes it current. `width` x `height` is the OSMesa buffer size [px] (EGL
  /// surfaceless renders into MuJoCo's own offscreen framebuffer only).
  /// @throws GlUnavailable naming the backends tried and why each failed.
  OffscreenGlContext(int width, int height);
  OffscreenGlContext(const OffscreenGlContext&) = delete;
  OffscreenGlContext& operator=(const OffscreenGlContext&) = delete;
  ~OffscreenGlContext();

  /// "egl-surfaceless" or "osmesa".
  const std::string& backend() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace shapeprobe::sim
