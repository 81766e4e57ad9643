// Tessellation of an implicit surface S = {f = 0} (f < 0 inside) with CGAL's surface mesher, the Delaunay
// refinement of Boissonnat and Oudot ("Provably good sampling and meshing of surfaces", 2005), which the
// probing algorithm of the paper mirrors with a probe device instead of an intersection oracle.
//
// Two users: the MuJoCo world (analytic shapes into OBJ/STL meshes at a chosen resolution) and the bench
// (the peer mesher beside the prober, with angle bound 0 and radius bound epsilon).
//
// Every component is meshed: CGAL's own initial points come from random rays out of the bounding sphere's
// centre and miss components that those rays do not cross (and need f(centre) < 0, false for a torus).
// Instead, rays are marched from every seed to the first sign change of f, and those surface points are
// inserted before refinement.
#pragma once

#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/mesh.h"

namespace shapeprobe::sim {

/// The mesh would hold more than TessellateOptions::max_triangles: about triangles() of them (estimated() from
/// a coarse mesh's area, else counted) on area() m^2; finest_radius_bound() is about the finest bound within
/// the limit (rounded up to two digits).
class TessellationTooFine : public std::invalid_argument {
 public:
  TessellationTooFine(const std::string& what, double triangles, bool estimated, double area, double finest)
      : std::invalid_argument(what), triangles_(triangles), estimated_(estimated), area_(area), finest_(finest) {}
  double triangles() const { return triangles_; }
  bool estimated() const { return estimated_; }
  double area() const { return area_; }
  double finest_radius_bound() const { return finest_; }

 private:
  double triangles_;
  bool estimated_;
  double area_;
  double finest_;
};

/// f(p) < 0 inside the object, > 0 outside, = 0 on S.
using ImplicitFunction = std::function<double(const Vec3&)>;

struct TessellateOptions {
  Vec3 bounding_center = Vec3::Zero();  ///< centre of a ball containing S [m]
  double bounding_radius = 2.0;         ///< its radius [m], > 0; S must lie strictly inside
  double radius_bound = 0.1;            ///< upper bound on the radius of surface Delaunay balls [m], > 0
  double distance_bound = 0.1;          ///< upper bound on facet-centre to S distance [m], > 0
  double angle_bound_deg = 30.0;        ///< lower bound on facet angles [deg], in [0, 30]; 0: none
  /// Bisection on Voronoi edges stops below relative_error * bounding_radius [-], in (0, 1e-2].
  double relative_error = 1e-7;
  /// Seed rays per seed point, spread evenly over the sphere of directions, >= 1.
  int rays_per_seed = 26;
  /// March step of the seed rays, as a fraction of min(radius_bound, bounding_radius) [-], in (0, 1].
  /// A component thinner than the step along every seed ray can be missed.
  double march_step_fraction = 0.25;
  /// CGAL's own random initial points, added to the seeded ones; 0 (default) avoids its reliance on
  /// f(bounding_center) < 0.
  int cgal_initial_points = 0;
  /// At most this many triangles [-], 0: no limit. A mesh that would exceed it is refused before the fine
  /// refinement runs, from the area of a coarse one (about 0.72 radius_bound^2 per triangle), and after it
  /// from its count (MuJoCo's STL reader takes at most 200000 faces; at radius 0.0001 on a 0.5 m sphere the
  /// mesher ran past 17 GB).
  int64_t max_triangles = 0;

  /// @throws std::invalid_argument naming the field and its allowed range.
  void Validate() const;
};

struct TessellateResult {
  TriMesh mesh;                 ///< closed, manifold, each component oriented outward (normals towards f > 0)
  int64_t seed_points = 0;      ///< surface points inserted before refinement
  int64_t triangulation_vertices = 0;  ///< vertices of CGAL's 3D Delaunay triangulation at the end
  int components = 0;           ///< connected components of `mesh`
  int flipped_components = 0;   ///< components whose CGAL orientation was reversed to point outward
  double time_s = 0.0;          ///< wall time of the whole call [s]
};

/// Meshes S with CGAL::make_surface_mesh (Manifold_tag) from seeds on every component.
/// @pre every seed has f(seed) <= 0 (inside or on S) and lies in the bounding ball.
/// @throws std::invalid_argument on invalid options or seeds, naming the offending value;
/// TessellationTooFine when the mesh would exceed max_triangles.
TessellateResult TessellateImplicit(const ImplicitFunction& f, const std::vector<Vec3>& seeds_inside_or_on,
                                    const TessellateOptions& options);

/// Convenience form: the options above from positional bounds; returns the mesh only.
TriMesh TessellateImplicit(const ImplicitFunction& f, const std::vector<Vec3>& seeds_inside_or_on,
                           const Vec3& bounding_center, double bounding_radius, double radius_bound,
                           double distance_bound, double angle_bound_deg = 30.0);

}  // namespace shapeprobe::sim
