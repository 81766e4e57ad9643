#include "sim/mujoco/gl_context.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <dlfcn.h>

#include <cstdlib>
#include <vector>

namespace shapeprobe::sim {
namespace {

constexpr int kOsmesaRgba = 0x1908;          // OSMESA_RGBA (= GL_RGBA)
constexpr unsigned kGlUnsignedByte = 0x1401;  // GL_UNSIGNED_BYTE

using OsmesaContext = void*;
using OsmesaCreateContextExtFn = OsmesaContext (*)(int format, int depth, int stencil, int accum, OsmesaContext share);
using OsmesaMakeCurrentFn = unsigned char (*)(OsmesaContext, void* buffer, unsigned type, int width, int height);
using OsmesaDestroyContextFn = void (*)(OsmesaContext);

std::string DlError() {
  const char* e = dlerror();
  return e ? e : "unknown dlopen error";
}

// libmujoco loads its OpenGL function pointers once per process from the backend library: that library must
// stay loaded after the first context, so handles of a backend in use are never closed (see Keep()).
struct DlCloser {
  void operator()(void* handle) const {
    if (handle) dlclose(handle);
  }
};
using DlHandle = std::unique_ptr<void, DlCloser>;

void Keep(DlHandle* handle) { handle->release(); }

}  // namespace

struct OffscreenGlContext::Impl {
  std::string backend;
  DlHandle egl_local;  // libEGL while trying it (its functions are used until ResetEgl)
  DlHandle library;
  // EGL
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  PFNEGLMAKECURRENTPROC egl_make_current = nullptr;
  PFNEGLDESTROYCONTEXTPROC egl_destroy_context = nullptr;
  PFNEGLTERMINATEPROC egl_terminate = nullptr;
  // OSMesa
  OsmesaContext osmesa = nullptr;
  OsmesaDestroyContextFn osmesa_destroy = nullptr;
  std::vector<unsigned char> osmesa_buffer;

  // The EGL display stays initialised (eglTerminate would invalidate the GL state libmujoco keeps).
  ~Impl() {
    if (context != EGL_NO_CONTEXT) {
      egl_make_current(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      egl_destroy_context(display, context);
    }
    if (osmesa != nullptr) osmesa_destroy(osmesa);
    if (!backend.empty()) {
      Keep(&egl_local);
      Keep(&library);
    }
  }

  // Returns "" on success, else why EGL surfaceless did not work.
  std::string TryEgl() {
    egl_local.reset(dlopen("libEGL.so.1", RTLD_NOW | RTLD_LOCAL));
    if (!egl_local) return "cannot load libEGL.so.1 (" + DlError() + "; install libegl1 / libegl-dev)";
    auto get = reinterpret_cast<PFNEGLGETPROCADDRESSPROC>(dlsym(egl_local.get(), "eglGetProcAddress"));
    if (!get) return "libEGL.so.1 has no eglGetProcAddress";
    auto get_platform_display =
        reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(get("eglGetPlatformDisplayEXT"));
    auto initialize = reinterpret_cast<PFNEGLINITIALIZEPROC>(get("eglInitialize"));
    auto bind_api = reinterpret_cast<PFNEGLBINDAPIPROC>(get("eglBindAPI"));
    auto choose_config = reinterpret_cast<PFNEGLCHOOSECONFIGPROC>(get("eglChooseConfig"));
    auto create_context = reinterpret_cast<PFNEGLCREATECONTEXTPROC>(get("eglCreateContext"));
    auto query_string = reinterpret_cast<PFNEGLQUERYSTRINGPROC>(get("eglQueryString"));
    egl_make_current = reinterpret_cast<PFNEGLMAKECURRENTPROC>(get("eglMakeCurrent"));
    egl_destroy_context = reinterpret_cast<PFNEGLDESTROYCONTEXTPROC>(get("eglDestroyContext"));
    egl_terminate = reinterpret_cast<PFNEGLTERMINATEPROC>(get("eglTerminate"));
    if (!get_platform_display || !initialize || !bind_api || !choose_config || !create_context || !query_string ||
        !egl_make_current || !egl_destroy_context || !egl_terminate) {
      return "libEGL lacks eglGetPlatformDisplayEXT or core EGL 1.4 functions";
    }
    const char* client = query_string(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    if (client == nullptr || std::string(client).find("EGL_MESA_platform_surfaceless") == std::string::npos) {
      return "EGL has no EGL_MESA_platform_surfaceless (not Mesa?)";
    }
    display = get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    EGLint major = 0, minor = 0;
    if (display == EGL_NO_DISPLAY || !initialize(display, &major, &minor)) {
      display = EGL_NO_DISPLAY;
      return "eglInitialize failed on the surfaceless platform";
    }
    const EGLint config_attributes[] = {EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8, EGL_ALPHA_SIZE, 8,
                                        EGL_DEPTH_SIZE, 24, EGL_STENCIL_SIZE, 8, EGL_RENDERABLE_TYPE,
                                        EGL_OPENGL_BIT, EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_NONE};
    EGLConfig config = nullptr;
    EGLint configs = 0;
    if (!choose_config(display, config_attributes, &config, 1, &configs) || configs < 1) {
      // Surfaceless configs may not advertise pbuffers; no surface is used anyway.
      const EGLint fallback[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
      if (!choose_config(display, fallback, &config, 1, &configs) || configs < 1) return "no EGL config with OpenGL";
    }
    if (!bind_api(EGL_OPENGL_API)) return "eglBindAPI(EGL_OPENGL_API) failed";
    context = create_context(display, config, EGL_NO_CONTEXT, nullptr);
    if (context == EGL_NO_CONTEXT) return "eglCreateContext failed";
    if (!egl_make_current(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context)) return "eglMakeCurrent failed";
    // Now make EGL visible to libmujoco's lookup of eglGetProcAddress.
    library.reset(dlopen("libEGL.so.1", RTLD_NOW | RTLD_GLOBAL | RTLD_NOLOAD));
    if (!library) return "cannot promote libEGL.so.1 to global (" + DlError() + ")";
    backend = "egl-surfaceless";
    return "";
  }

  void ResetEgl() {
    if (!egl_local) return;
    if (context != EGL_NO_CONTEXT) {
      egl_make_current(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      egl_destroy_context(display, context);
    }
    if (display != EGL_NO_DISPLAY) egl_terminate(display);
    context = EGL_NO_CONTEXT;
    display = EGL_NO_DISPLAY;
    egl_local.reset();
  }

  std::string TryOsmesa(int width, int height) {
    DlHandle lib(dlopen("libOSMesa.so.8", RTLD_NOW | RTLD_GLOBAL));
    if (!lib) lib.reset(dlopen("libOSMesa.so.6", RTLD_NOW | RTLD_GLOBAL));
    if (!lib) return "cannot load libOSMesa.so.8 or .6 (" + DlError() + "; install libosmesa6-dev)";
    auto create = reinterpret_cast<OsmesaCreateContextExtFn>(dlsym(lib.get(), "OSMesaCreateContextExt"));
    auto make_current = reinterpret_cast<OsmesaMakeCurrentFn>(dlsym(lib.get(), "OSMesaMakeCurrent"));
    osmesa_destroy = reinterpret_cast<OsmesaDestroyContextFn>(dlsym(lib.get(), "OSMesaDestroyContext"));
    if (!create || !make_current || !osmesa_destroy) return "libOSMesa lacks OSMesaCreateContextExt/MakeCurrent";
    osmesa = create(kOsmesaRgba, 24, 8, 0, nullptr);
    if (osmesa == nullptr) return "OSMesaCreateContextExt failed";
    osmesa_buffer.assign(4 * static_cast<size_t>(width) * height, 0);
    if (!make_current(osmesa, osmesa_buffer.data(), kGlUnsignedByte, width, height)) return "OSMesaMakeCurrent failed";
    library = std::move(lib);
    backend = "osmesa";
    return "";
  }
};

OffscreenGlContext::OffscreenGlContext(int width, int height) : impl_(std::make_unique<Impl>()) {
  if (width < 1 || height < 1) {
    throw GlUnavailable("offscreen context of " + std::to_string(width) + " x " + std::to_string(height) +
                        " px (allowed: at least 1 x 1)");
  }
  // SHAPEPROBE_GL=osmesa or =egl picks one backend (to test each, or to avoid a broken one).
  const char* forced = std::getenv("SHAPEPROBE_GL");
  const std::string only = forced ? forced : "";
  if (!only.empty() && only != "egl" && only != "osmesa") {
    throw GlUnavailable("SHAPEPROBE_GL=" + only + " (allowed: egl, osmesa, or unset for egl then osmesa)");
  }
  const std::string egl = only == "osmesa" ? "skipped (SHAPEPROBE_GL=osmesa)" : impl_->TryEgl();
  if (egl.empty()) return;
  impl_->ResetEgl();
  const std::string osmesa = only == "egl" ? "skipped (SHAPEPROBE_GL=egl)" : impl_->TryOsmesa(width, height);
  if (osmesa.empty()) return;
  throw GlUnavailable("no headless OpenGL: EGL surfaceless: " + egl + "; OSMesa: " + osmesa);
}

OffscreenGlContext::~OffscreenGlContext() = default;

const std::string& OffscreenGlContext::backend() const { return impl_->backend; }

}  // namespace shapeprobe::sim
