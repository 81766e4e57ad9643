// `shapeprobe compare RUN_DIR --mesh FILE [--scale S] [--spacing M]`: how far a run's reconstruction
// (RUN_DIR/mesh.off) is from a reference surface given as a mesh (e.g. the MuJoCo mesh object it probed), as
// the two directed Hausdorff distances.
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <memory>
#include <string>

#include "apps/cli_common.h"
#include "apps/command_registry.h"
#include "apps/exit_codes.h"
#include "core/mesh_distance.h"
#include "sim/mesh_io.h"

namespace shapeprobe::apps {
namespace {

struct CompareArgs {
  std::string run_dir;
  std::string mesh;
  double scale = 1.0;
  double spacing = 0.0;
};

int Compare(const CompareArgs& args) {
  const std::string reconstruction_file = (std::filesystem::path(args.run_dir) / "mesh.off").string();
  TriMesh reconstruction, reference;
  try {
    if (!std::filesystem::is_directory(args.run_dir))
      throw std::runtime_error(args.run_dir + ": not a run directory (missing)");
    reconstruction = sim::ReadMesh(reconstruction_file);
    reference = sim::ReadMesh(args.mesh);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shapeprobe: invalid input: %s\n", e.what());
    return kExitInvalidInput;
  }
  for (Vec3& v : reference.vertices) v *= args.scale;
  if (reconstruction.triangles.empty() || reference.triangles.empty()) {
    std::fprintf(stderr, "shapeprobe: invalid input: %s has no triangle\n",
                 reconstruction.triangles.empty() ? reconstruction_file.c_str() : args.mesh.c_str());
    return kExitInvalidInput;
  }
  const auto extent = [](const TriMesh& m) {  // the bounding box's diagonal [m]
    Vec3 a = m.vertices.front(), b = a;
    for (const Vec3& v : m.vertices) a = a.cwiseMin(v), b = b.cwiseMax(v);
    return (b - a).norm();
  };
  const double rec_extent = extent(reconstruction), ref_extent = extent(reference);
  const double spacing = args.spacing > 0.0 ? args.spacing : ref_extent / 1000.0;
  // Say what the sampling costs before it runs, and when the two extents disagree (a --scale forgotten made
  // the mug's check sample a reconstruction 100 times the reference's size for hours, without a word).
  const auto area = [](const TriMesh& m) {
    double sum = 0.0;
    for (const auto& t : m.triangles)
      sum += 0.5 * (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]).norm();
    return sum;
  };
  if (rec_extent > 10.0 * ref_extent || ref_extent > 10.0 * rec_extent)
    std::fprintf(stderr,
                 "shapeprobe compare: warning: the reconstruction spans %s m, the reference %s m (scale %s): is "
                 "--scale right?\n",
                 Short(rec_extent).c_str(), Short(ref_extent).c_str(), Short(args.scale).c_str());
  const double points = (area(reconstruction) + area(reference)) / (spacing * spacing);
  std::fprintf(stderr, "shapeprobe compare: sampling about %s points %s m apart%s\n", Short(points).c_str(),
               Short(spacing).c_str(), points > 2e7 ? " (a while: --spacing coarsens)" : "");
  const HausdorffReport h = Hausdorff(reconstruction, reference, spacing);
  std::printf("reconstruction %s: %zu vertices, %zu triangles\n", reconstruction_file.c_str(),
              reconstruction.vertices.size(), reconstruction.triangles.size());
  std::printf("reference      %s (scale %s): %zu vertices, %zu triangles\n", args.mesh.c_str(),
              Short(args.scale).c_str(), reference.vertices.size(), reference.triangles.size());
  std::printf("Hausdorff      reconstruction -> reference %s m, reference -> reconstruction %s m, two-sided %s m "
              "(sampled at %s m: each within %s m of the true value)\n",
              Short(h.forward).c_str(), Short(h.backward).c_str(), Short(h.two_sided()).c_str(),
              Short(spacing).c_str(), Short(0.5 * spacing).c_str());
  return kExitConverged;
}

const bool kRegistered = RegisterCommand(
    {"compare", "Hausdorff distances between a run's reconstruction and a reference mesh", 25, [](CLI::App& sub) {
       auto args = std::make_shared<CompareArgs>();
       sub.add_option("RUN_DIR", args->run_dir, "Run directory (its mesh.off is compared)")->required();
       sub.add_option("--mesh", args->mesh, "Reference mesh (.obj, .stl, .off, .ply)")->required();
       // CLI11's PositiveNumber names its range with a 300-digit upper bound.
       const auto positive = CLI::Validator(
           [](std::string& text) -> std::string {
             try {
               size_t used = 0;
               const double v = std::stod(text, &used);
               if (used == text.size() && v > 0.0 && std::isfinite(v)) return "";
             } catch (const std::exception&) {
             }
             return text + " is not a number > 0";
           },
           "NUMBER > 0");
       sub.add_option("--scale", args->scale, "Factor applied to the reference's coordinates (e.g. 0.01 for cm)")
           ->check(positive);
       sub.add_option("--spacing", args->spacing,
                      "Sampling spacing on both meshes [m]; default: the reference's bounding-box diagonal / 1000")
           ->check(positive);
       return [args] { return Compare(*args); };
     }});

}  // namespace
}  // namespace shapeprobe::apps
