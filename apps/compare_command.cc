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

/// The most points compare samples on the two meshes (the estimate: the two areas / spacing^2) [-]. Each point
/// is a query of an AABB tree: 1.9e7 took 18 s against a 66-triangle mesh, 64 s against the mug's 24544
/// (mug.obj); a --spacing of 1e-9 m asked for 3e19 points (forever), a forgotten --scale for 5.6e8 (hours).
constexpr double kMaxSamplePoints = 2e7;

struct CompareArgs {
  std::string run_dir;
  std::string mesh;
  double scale = 1.0;
  double spacing = 0.0;
};

int Compare(const CompareArgs& args) {
  namespace fs = std::filesystem;
  const std::string reconstruction_file = (fs::path(args.run_dir) / "mesh.off").string();
  TriMesh reconstruction, reference;
  try {
    // Worded as render's (sim::LoadRunDirectory): a folder without mesh.off is not a run directory, not a
    // file that cannot be opened.
    std::error_code ec;
    if (!fs::exists(args.run_dir, ec)) throw std::runtime_error(args.run_dir + ": no such run directory");
    if (!fs::is_directory(args.run_dir, ec))
      throw std::runtime_error(args.run_dir + ": not a directory (expected a run directory from `shapeprobe run`)");
    if (!fs::exists(reconstruction_file, ec)) {
      const bool some = fs::exists(fs::path(args.run_dir) / "trajectory.jsonl", ec) ||
                        fs::exists(fs::path(args.run_dir) / "samples.xyz", ec);
      throw std::runtime_error(
          reconstruction_file + ": missing; " +
          (some ? "the run directory is incomplete (the run stopped before writing it)"
                : "this is not a run directory (expected mesh.off, samples.xyz, trajectory.jsonl, metrics.json)"));
    }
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
  const bool mismatch = rec_extent > 10.0 * ref_extent || ref_extent > 10.0 * rec_extent;
  const std::string extents = "the reconstruction spans " + Short(rec_extent) + " m, the reference " +
                              Short(ref_extent) + " m (scale " + Short(args.scale) + ")";
  const double total_area = area(reconstruction) + area(reference);
  const double points = total_area / (spacing * spacing);
  if (!(points <= kMaxSamplePoints)) {
    // The spacing at which the estimate meets the cap, rounded up to two significant digits.
    const double fit = std::sqrt(total_area / kMaxSamplePoints);
    const double unit = std::pow(10.0, std::floor(std::log10(fit)) - 1.0);
    const std::string given = args.spacing > 0.0 ? "--spacing " + Short(args.spacing)
                                                 : "--spacing (default: the reference's diagonal / 1000 = " +
                                                       Short(spacing) + " m)";
    const std::string scale = mismatch ? ", or check --scale: " + extents : "";
    std::fprintf(stderr,
                 "shapeprobe compare: %s: about %s points to sample, more than the %s allowed: give --spacing %s "
                 "or more%s\n",
                 given.c_str(), Short(points).c_str(), Short(kMaxSamplePoints).c_str(),
                 Short(std::ceil(fit / unit) * unit).c_str(), scale.c_str());
    return kExitInvalidInput;
  }
  if (mismatch) std::fprintf(stderr, "shapeprobe compare: warning: %s: is --scale right?\n", extents.c_str());
  std::fprintf(stderr, "shapeprobe compare: sampling about %s points %s m apart\n", Short(points).c_str(),
               Short(spacing).c_str());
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
                      "Sampling spacing on both meshes [m]; default: the reference's bounding-box diagonal / 1000. "
                      "At most " + Short(kMaxSamplePoints) + " points (the two areas / spacing^2): a finer one is "
                      "refused")
           ->check(positive);
       return [args] { return Compare(*args); };
     }});

}  // namespace
}  // namespace shapeprobe::apps
