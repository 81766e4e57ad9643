#include "sim/tessellate.h"

#include <CGAL/Complex_2_in_triangulation_3.h>
#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Delaunay_triangulation_cell_base_with_circumcenter_3.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Implicit_surface_3.h>
#include <CGAL/Robust_circumcenter_traits_3.h>
#include <CGAL/Surface_mesh_cell_base_3.h>
#include <CGAL/Surface_mesh_default_criteria_3.h>
#include <CGAL/Surface_mesh_vertex_base_3.h>
#include <CGAL/make_surface_mesh.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace shapeprobe::sim {
namespace {

/// A vertex or cell base with a creation stamp (CGAL's Has_timestamp, as Mesh_3's bases have): handles of
/// its Compact_container then compare and hash by creation order instead of by address. The surface
/// mesher orders its bad facets and vertices in std::sets of handles; by address, its mesh changed from run
/// to run with the heap's randomized placement (the reference torus at 5 mm: a different tessellation
/// every run, so the MuJoCo world, its costs and its mesh differed too).
template <class Base>
class TimeStamped : public Base {
 public:
  using Has_timestamp = CGAL::Tag_true;
  template <class Tds2>
  struct Rebind_TDS {
    using Other = TimeStamped<typename Base::template Rebind_TDS<Tds2>::Other>;
  };
  using Base::Base;
  std::size_t time_stamp() const { return time_stamp_; }
  void set_time_stamp(std::size_t stamp) { time_stamp_ = stamp; }

 private:
  std::size_t time_stamp_ = std::size_t(-1);
};

// CGAL::Surface_mesh_default_triangulation_3 with time-stamped vertices and cells.
using K = CGAL::Robust_circumcenter_traits_3<CGAL::Exact_predicates_inexact_constructions_kernel>;
using Vb = TimeStamped<CGAL::Surface_mesh_vertex_base_3<K>>;
using Cb = TimeStamped<CGAL::Delaunay_triangulation_cell_base_with_circumcenter_3<K, CGAL::Surface_mesh_cell_base_3<K>>>;
using Tr = CGAL::Delaunay_triangulation_3<K, CGAL::Triangulation_data_structure_3<Vb, Cb>>;
using C2t3 = CGAL::Complex_2_in_triangulation_3<Tr>;
using GT = Tr::Geom_traits;
using Point3 = GT::Point_3;
using FT = GT::FT;

/// The function object CGAL's oracle calls; holds the caller's function by reference.
struct CgalFunction {
  const ImplicitFunction* f;
  FT operator()(const Point3& p) const { return (*f)(Vec3(p.x(), p.y(), p.z())); }
};

std::string Str(const Vec3& p) {
  std::ostringstream out;
  out.precision(17);
  out << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return out.str();
}

// Points of the bounding sphere at which f must be > 0 (TessellateImplicit's check).
constexpr int kBoundaryChecks = 4000;

std::vector<Vec3> SphereDirections(int n) { return FibonacciDirections(n); }

/// First point where f changes sign from <= 0 to > 0 along seed + t dir, t in (0, t_max], bisected to
/// `tol` [m]; false when f stays <= 0 over the marched range.
bool MarchToSurface(const ImplicitFunction& f, const Vec3& seed, const Vec3& dir, double t_max, double step,
                    double tol, Vec3* hit) {
  double t_in = 0.0;
  for (double t = step;; t += step) {
    const double t_clamped = std::min(t, t_max);
    if (f(seed + t_clamped * dir) > 0.0) {
      double lo = t_in, hi = t_clamped;
      while (hi - lo > tol) {
        const double mid = 0.5 * (lo + hi);
        (f(seed + mid * dir) > 0.0 ? hi : lo) = mid;
      }
      *hit = seed + 0.5 * (lo + hi) * dir;
      return true;
    }
    t_in = t_clamped;
    if (t_clamped >= t_max) return false;
  }
}

uint64_t EdgeKey(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<uint64_t>(a) << 32) | static_cast<uint32_t>(b);
}

/// Makes every component consistently oriented (breadth-first over shared edges of a manifold mesh), then
/// points each component outward by a vote of the facets: the normal n points outward when
/// f(c + h n) > f(c - h n) at the facet centre c. A vote (not the sign of the volume) also orients the
/// boundary of a cavity correctly. Returns the number of components flipped by the vote.
int OrientOutward(const ImplicitFunction& f, TriMesh* mesh) {
  const int nf = static_cast<int>(mesh->triangles.size());
  std::unordered_map<uint64_t, std::vector<int>> edge_faces;
  for (int i = 0; i < nf; ++i) {
    const auto& t = mesh->triangles[i];
    for (int k = 0; k < 3; ++k) edge_faces[EdgeKey(t[k], t[(k + 1) % 3])].push_back(i);
  }
  auto traverses = [&](int face, int a, int b) {
    const auto& t = mesh->triangles[face];
    for (int k = 0; k < 3; ++k) {
      if (t[k] == a && t[(k + 1) % 3] == b) return true;
    }
    return false;
  };
  std::vector<int> component(nf, -1);
  int flipped = 0;
  for (int start = 0; start < nf; ++start) {
    if (component[start] >= 0) continue;
    std::vector<int> members{start};
    component[start] = start;
    for (size_t q = 0; q < members.size(); ++q) {
      const auto t = mesh->triangles[members[q]];
      for (int k = 0; k < 3; ++k) {
        const int a = t[k], b = t[(k + 1) % 3];
        for (int g : edge_faces[EdgeKey(a, b)]) {
          if (component[g] >= 0) continue;
          // A consistent neighbour traverses the shared edge from b to a.
          if (traverses(g, a, b)) std::swap(mesh->triangles[g][1], mesh->triangles[g][2]);
          component[g] = start;
          members.push_back(g);
        }
      }
    }
    int64_t vote = 0;
    for (int i : members) {
      const auto& t = mesh->triangles[i];
      const Vec3& p0 = mesh->vertices[t[0]];
      const Vec3& p1 = mesh->vertices[t[1]];
      const Vec3& p2 = mesh->vertices[t[2]];
      const Vec3 n = (p1 - p0).cross(p2 - p0);
      const double twice_area = n.norm();
      if (twice_area == 0.0) continue;
      const Vec3 c = (p0 + p1 + p2) / 3.0;
      // A tenth of the facet size: within the facet's tangent neighbourhood, beyond rounding of f.
      const double h = 0.1 * std::sqrt(twice_area);
      const Vec3 u = n / twice_area;
      const double fp = f(c + h * u), fm = f(c - h * u);
      vote += fp > fm ? 1 : (fp < fm ? -1 : 0);
    }
    if (vote < 0) {
      ++flipped;
      for (int i : members) std::swap(mesh->triangles[i][1], mesh->triangles[i][2]);
    }
  }
  return flipped;
}

}  // namespace

void TessellateOptions::Validate() const {
  auto fail = [](const std::string& field, double value, const std::string& allowed) {
    std::ostringstream out;
    out << "TessellateOptions." << field << " = " << value << " (allowed: " << allowed << ")";
    throw std::invalid_argument(out.str());
  };
  if (!(bounding_radius > 0.0) || !std::isfinite(bounding_radius)) fail("bounding_radius", bounding_radius, "> 0");
  if (!bounding_center.allFinite()) fail("bounding_center", bounding_center.norm(), "finite");
  if (!(radius_bound > 0.0)) fail("radius_bound", radius_bound, "> 0");
  if (!(distance_bound > 0.0)) fail("distance_bound", distance_bound, "> 0");
  if (!(angle_bound_deg >= 0.0 && angle_bound_deg <= 30.0)) fail("angle_bound_deg", angle_bound_deg, "[0, 30]");
  if (!(relative_error > 0.0 && relative_error <= 1e-2)) fail("relative_error", relative_error, "(0, 1e-2]");
  if (rays_per_seed < 1) fail("rays_per_seed", rays_per_seed, ">= 1");
  if (!(march_step_fraction > 0.0 && march_step_fraction <= 1.0)) {
    fail("march_step_fraction", march_step_fraction, "(0, 1]");
  }
  if (cgal_initial_points < 0) fail("cgal_initial_points", cgal_initial_points, ">= 0");
  if (max_triangles < 0) fail("max_triangles", static_cast<double>(max_triangles), ">= 0 (0: no limit)");
}

namespace {

// Triangles of CGAL's surface mesh per unit area at radius bound r: 1 / (kAreaPerTriangle r^2). Measured on
// the MuJoCo torus (R 0.1, r 0.04) at 0.02 / 0.01 / 0.005 / 0.0025: 0.739 / 0.729 / 0.719 / 0.717.
constexpr double kAreaPerTriangle = 0.72;
// The coarse mesh that measures the area: this many radius bounds across the bounding ball.
constexpr double kCoarseDivisions = 20.0;
constexpr int64_t kCoarseLeast = 200;  // triangles the coarse mesh has at least (unless as fine as the bound)

double MeshArea(const TriMesh& mesh) {
  double area = 0.0;
  for (const auto& t : mesh.triangles)
    area += 0.5 * (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm();
  return area;
}

[[noreturn]] void TooFine(const TessellateOptions& o, double area, double triangles, bool estimated) {
  // 10 % below the limit: the area per triangle varies by a few percent (the bound then fits).
  double finest = std::sqrt(area / (kAreaPerTriangle * 0.9 * static_cast<double>(o.max_triangles)));
  const double unit = std::pow(10.0, std::floor(std::log10(finest)) - 1.0);  // two significant digits, up
  finest = std::ceil(finest / unit) * unit;
  std::ostringstream out;
  out << "radius bound " << o.radius_bound << " m gives " << (estimated ? "about " : "") << std::llround(triangles)
      << " triangles (surface area " << std::setprecision(3) << area << " m^2), more than the " << o.max_triangles
      << " allowed; radius bound >= " << finest << " m fits";
  throw TessellationTooFine(out.str(), triangles, estimated, area, finest);
}

}  // namespace

TessellateResult TessellateImplicit(const ImplicitFunction& f, const std::vector<Vec3>& seeds_inside_or_on,
                                    const TessellateOptions& options) {
  options.Validate();
  if (!f) throw std::invalid_argument("TessellateImplicit: empty function");
  if (seeds_inside_or_on.empty()) throw std::invalid_argument("TessellateImplicit: no seeds (need one per component)");
  const auto start = std::chrono::steady_clock::now();
  for (size_t i = 0; i < seeds_inside_or_on.size(); ++i) {
    const Vec3& s = seeds_inside_or_on[i];
    if (!((s - options.bounding_center).norm() < options.bounding_radius)) {
      throw std::invalid_argument("TessellateImplicit: seed " + std::to_string(i) + " " + Str(s) +
                                  " is not inside the bounding ball");
    }
    const double value = f(s);
    if (!(value <= 0.0)) {
      std::ostringstream out;
      out << "TessellateImplicit: seed " << i << " " << Str(s) << " has f = " << value
          << " (must be <= 0: inside or on the surface)";
      throw std::invalid_argument(out.str());
    }
  }

  // CGAL's mesher cannot close a surface that its bounding sphere cuts (it refined without end): the object
  // must lie strictly inside the sphere, f > 0 on it, as far as 4000 points of it tell.
  for (const Vec3& d : SphereDirections(kBoundaryChecks)) {
    const Vec3 q = options.bounding_center + options.bounding_radius * d;
    const double value = f(q);
    if (std::isnan(value)) {
      std::ostringstream out;
      out << "TessellateImplicit: the function is not a number (NaN) at " << Str(q) << " on the bounding sphere";
      throw std::invalid_argument(out.str());
    }
    if (!(value > 0.0)) {
      std::ostringstream out;
      out << "TessellateImplicit: the surface reaches the bounding sphere (centre " << Str(options.bounding_center)
          << ", radius " << options.bounding_radius << ") at " << Str(q) << ", f = " << value
          << " (the object must lie strictly inside it)";
      throw std::invalid_argument(out.str());
    }
  }

  // The fine mesh's size from the area of a coarse one: a bound too fine for max_triangles is refused before
  // the long refinement (and the memory it would take).
  // The coarse mesh is refined (its bound halved) until it has kCoarseLeast triangles: an object small in its
  // bounding ball had a few, and an area too small to refuse anything.
  double coarse = 2.0 * options.bounding_radius / kCoarseDivisions;
  if (options.max_triangles > 0 && options.radius_bound < coarse) {
    TessellateOptions o = options;
    o.max_triangles = 0;
    double area = 0.0;
    for (;;) {
      o.radius_bound = coarse;
      o.distance_bound = std::max(options.distance_bound, coarse);
      const TriMesh mesh = TessellateImplicit(f, seeds_inside_or_on, o).mesh;
      area = MeshArea(mesh);
      if (static_cast<int64_t>(mesh.triangles.size()) >= kCoarseLeast || 0.5 * coarse <= options.radius_bound) break;
      coarse *= 0.5;
    }
    const double estimate = area / (kAreaPerTriangle * options.radius_bound * options.radius_bound);
    if (estimate > static_cast<double>(options.max_triangles)) TooFine(options, area, estimate, true);
  }

  Tr tr;
  C2t3 c2t3(tr);
  TessellateResult result;
  const double tol = options.relative_error * options.bounding_radius;
  const double step = options.march_step_fraction * std::min(options.radius_bound, options.bounding_radius);
  const std::vector<Vec3> dirs = SphereDirections(options.rays_per_seed);
  for (size_t i = 0; i < seeds_inside_or_on.size(); ++i) {
    const Vec3& s = seeds_inside_or_on[i];
    int found = 0;
    for (const Vec3& d : dirs) {
      // Distance along d to the bounding sphere: |s + t d - c| = R.
      const Vec3 sc = s - options.bounding_center;
      const double b = sc.dot(d);
      const double t_max = -b + std::sqrt(b * b - sc.squaredNorm() + options.bounding_radius * options.bounding_radius);
      Vec3 hit;
      if (MarchToSurface(f, s, d, t_max, step, tol, &hit)) {
        tr.insert(Point3(hit.x(), hit.y(), hit.z()));
        ++found;
      }
    }
    if (found == 0) {
      throw std::invalid_argument("TessellateImplicit: no ray from seed " + std::to_string(i) + " " + Str(s) +
                                  " reaches the surface inside the bounding ball (is S inside it?)");
    }
    result.seed_points += found;
  }

  const CGAL::Implicit_surface_3<GT, CgalFunction> surface(
      CgalFunction{&f},
      GT::Sphere_3(Point3(options.bounding_center.x(), options.bounding_center.y(), options.bounding_center.z()),
                   options.bounding_radius * options.bounding_radius),
      options.relative_error);
  const CGAL::Surface_mesh_default_criteria_3<Tr> criteria(options.angle_bound_deg, options.radius_bound,
                                                           options.distance_bound);
  CGAL::make_surface_mesh(c2t3, surface, criteria, CGAL::Manifold_tag(), options.cgal_initial_points);

  std::unordered_map<Tr::Vertex_handle, int> index;
  for (auto it = c2t3.facets_begin(); it != c2t3.facets_end(); ++it) {
    const Tr::Cell_handle cell = it->first;
    const int i = it->second;
    std::array<int, 3> tri;
    for (int k = 0; k < 3; ++k) {
      const Tr::Vertex_handle v = cell->vertex(Tr::vertex_triple_index(i, k));
      auto [pos, inserted] = index.emplace(v, static_cast<int>(result.mesh.vertices.size()));
      if (inserted) {
        const Point3& p = v->point();
        result.mesh.vertices.emplace_back(p.x(), p.y(), p.z());
      }
      tri[k] = pos->second;
    }
    result.mesh.triangles.push_back(tri);
  }
  if (options.max_triangles > 0 && static_cast<int64_t>(result.mesh.triangles.size()) > options.max_triangles)
    TooFine(options, MeshArea(result.mesh), static_cast<double>(result.mesh.triangles.size()), false);
  result.triangulation_vertices = static_cast<int64_t>(tr.number_of_vertices());
  result.flipped_components = OrientOutward(f, &result.mesh);
  result.components = static_cast<int>(SplitComponents(result.mesh).size());
  result.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

TriMesh TessellateImplicit(const ImplicitFunction& f, const std::vector<Vec3>& seeds_inside_or_on,
                           const Vec3& bounding_center, double bounding_radius, double radius_bound,
                           double distance_bound, double angle_bound_deg) {
  TessellateOptions options;
  options.bounding_center = bounding_center;
  options.bounding_radius = bounding_radius;
  options.radius_bound = radius_bound;
  options.distance_bound = distance_bound;
  options.angle_bound_deg = angle_bound_deg;
  return TessellateImplicit(f, seeds_inside_or_on, options).mesh;
}

}  // namespace shapeprobe::sim
