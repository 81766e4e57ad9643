// Ground truth for tests of the core on the analytic world: dense point samples of S = {f = 0} and the
// distances that the "Must show" checks of issue 3 measure (two-sided Hausdorff distance between the output
// mesh and S, and the epsilon of the epsilon-sample E, Section 1.2 of the paper).
//
// Every distance to S here is a foot-point distance (sim::ImplicitShape::FootPoint seeded at the query
// point): exact for query points nearer to S than its reach, which is where the tests query. Distances to
// a mesh or a point set are exact (brute force over a uniform grid of cells).
#pragma once

#include <cstdint>
#include <vector>

#include "core/geometry.h"
#include "core/mesh.h"
#include "sim/implicit_shape.h"

namespace shapeprobe::test {

/// About `n` points on S inside `omega`, roughly uniform over the area, deterministic in `seed`.
/// Construction: the sign changes of f on the edges of a grid (cell size chosen from a coarse pass so that
/// about 1.3 n crossings appear, origin jittered by `seed`), each root refined to ~1e-13; then random points
/// of Omega projected onto S fill the gaps the grid left (thin parts, components between grid lines); then
/// all gap points and a seeded random subset of the grid points, n in all when there are more. Every point has
/// |f| / |grad f| <= 1e-10.
/// @pre n > 0. @throws std::invalid_argument when n <= 0 or no point of S is found in omega.
std::vector<Vec3> SampleSurface(const sim::ImplicitShape& shape, const Omega& omega, int n, uint64_t seed);

/// dist(p, S) by a foot point seeded at p [m]; +infinity when the projection fails.
double DistanceToSurface(const sim::ImplicitShape& shape, const Vec3& p);

/// max over points of the mesh of dist(point, S) [m], measured on a barycentric grid with `samples_per_edge`
/// intervals per triangle edge (vertices, edge points and interior points). @pre samples_per_edge >= 1.
double HausdorffMeshToSurface(const TriMesh& mesh, const sim::ImplicitShape& shape, int samples_per_edge = 4);

/// max over `surface_samples` of the distance to the closest point of the mesh's triangles [m].
/// A uniform grid over the triangles makes 10k samples x 2k triangles take milliseconds.
/// @pre the mesh has at least one triangle.
double HausdorffSurfaceToMesh(const std::vector<Vec3>& surface_samples, const TriMesh& mesh);

/// max over `surface_samples` of the distance to the nearest point of `points` [m]: E is an e-sample of S
/// for e >= this, when the samples are dense. @pre points is not empty.
double MaxDistanceToSampleSet(const std::vector<Vec3>& surface_samples, const std::vector<Vec3>& points);

/// Distance from p to a triangle (core/mesh.h), used by the Hausdorff measures.
using shapeprobe::PointTriangleDistance;

}  // namespace shapeprobe::test
