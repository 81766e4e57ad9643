// Collision geometry for non-convex triangle meshes: a cover of the surface by thin convex pieces.
//
// MuJoCo collides a mesh geom as its convex hull (shared/notes/mujoco-2.2.2.md, "Collisions"), so a head in
// the hole of a torus would touch the torus' hull. We split the surface instead into patches that are flat
// to within `tolerance` (a kd split of the triangle centroids, at the median of the longest axis, until
// every patch has its vertices within a slab of that width around its mean plane and its normals within
// `max_normal_angle` of the mean normal) and give MuJoCo each patch's vertices as one vertex-only mesh
// geom, which MuJoCo collides as the patch's convex hull.
//
// Guarantees: every triangle lies in the hull of its patch, so the union of the pieces contains the surface
// and a head that touches the surface touches a piece (no missed contact). A piece lies within a slab of
// width `Piece::slab_width` around its patch, so a piece reports contact at most that far from the surface
// along the patch normal (false contacts only within `Decomposition::max_slab_width`).
// Patches of exactly coplanar triangles (which qhull rejects as flat) get inward copies of their vertices
// at depth `flat_depth` along the mean normal; for an outward-oriented mesh this stays inside the object.
#pragma once

#include <vector>

#include "core/geometry.h"
#include "core/mesh.h"

namespace shapeprobe::sim {

struct DecompositionOptions {
  double tolerance = 0.002;        ///< largest slab width of a patch [m], > 0
  double max_normal_angle = 1.0;   ///< largest angle of a triangle normal to the patch normal [rad], (0, pi/2)
  double flat_depth = 0.0;         ///< depth of inward copies for flat patches [m]; 0: tolerance / 4
  /// @throws std::invalid_argument naming the field and its allowed range.
  void Validate() const;
};

/// One convex piece: its hull is what collides. Invariant: vertices.size() >= 4, not coplanar.
struct ConvexPiece {
  std::vector<Vec3> vertices;    ///< [m], world frame
  std::vector<int> triangles;    ///< indices of the mesh triangles it covers
  double slab_width = 0.0;       ///< width of the slab along `normal` that holds the piece [m]
  Vec3 normal = Vec3::UnitZ();   ///< area-weighted mean normal of its triangles (unit)
};

struct Decomposition {
  std::vector<ConvexPiece> pieces;
  double max_slab_width = 0.0;  ///< [m]
  int dropped_triangles = 0;    ///< slivers: height < 1e-9 of the longest edge (their neighbours cover them)
};

/// Covers `mesh` by convex pieces as described above. Deterministic.
/// @throws std::invalid_argument when options are invalid or the mesh has no triangles.
Decomposition DecomposeSurface(const TriMesh& mesh, const DecompositionOptions& options);

}  // namespace shapeprobe::sim
