#include "sim/mujoco/convex_decomposition.h"

#include <gtest/gtest.h>

#include <random>

#include "sim/mujoco/mesh_raycaster.h"
#include "tests/mujoco/mujoco_fixture.h"

namespace shapeprobe::sim {
namespace {

using testing::TorusMesh;

constexpr double kGeometryTolerance = 1e-12;  // [m]

TEST(ConvexDecomposition, PiecesCoverEveryTriangleOnceWithinTheTolerance) {
  const TriMesh torus = TorusMesh(1.0, 0.4, 64, 32);
  DecompositionOptions options;
  options.tolerance = 0.01;
  const Decomposition d = DecomposeSurface(torus, options);
  ASSERT_GT(d.pieces.size(), 8u);
  EXPECT_EQ(d.dropped_triangles, 0);
  std::vector<int> covered(torus.triangles.size(), 0);
  for (const ConvexPiece& piece : d.pieces) {
    EXPECT_GE(piece.vertices.size(), 4u);
    EXPECT_LE(piece.slab_width, options.tolerance + kGeometryTolerance);
    EXPECT_NEAR(piece.normal.norm(), 1.0, kGeometryTolerance);
    for (int t : piece.triangles) {
      ++covered[t];
      // Every vertex of a covered triangle is a vertex of its piece: the hull contains the triangle.
      for (int k : torus.triangles[t]) {
        bool found = false;
        for (const Vec3& v : piece.vertices) found = found || v == torus.vertices[k];
        EXPECT_TRUE(found);
      }
    }
  }
  for (size_t t = 0; t < covered.size(); ++t) EXPECT_EQ(covered[t], 1) << "triangle " << t;
  EXPECT_LE(d.max_slab_width, options.tolerance + kGeometryTolerance);
}

TEST(ConvexDecomposition, FlatPatchesGetInwardDepth) {
  TriMesh square;
  square.vertices = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(1, 1, 0), Vec3(0, 1, 0)};
  square.triangles = {{0, 1, 2}, {0, 2, 3}};  // normal +z
  DecompositionOptions options;
  options.tolerance = 0.04;
  const Decomposition d = DecomposeSurface(square, options);
  ASSERT_EQ(d.pieces.size(), 1u);
  const ConvexPiece& piece = d.pieces[0];
  EXPECT_EQ(piece.vertices.size(), 8u);
  EXPECT_NEAR(piece.slab_width, 0.01, kGeometryTolerance);  // tolerance / 4
  for (const Vec3& v : piece.vertices) EXPECT_LE(v.z(), kGeometryTolerance) << "depth must go inward (-z)";
}

TEST(ConvexDecomposition, IsDeterministic) {
  const TriMesh torus = TorusMesh(1.0, 0.3, 40, 20);
  DecompositionOptions options;
  options.tolerance = 0.02;
  const Decomposition a = DecomposeSurface(torus, options);
  const Decomposition b = DecomposeSurface(torus, options);
  ASSERT_EQ(a.pieces.size(), b.pieces.size());
  for (size_t i = 0; i < a.pieces.size(); ++i) EXPECT_EQ(a.pieces[i].triangles, b.pieces[i].triangles);
}

TEST(ConvexDecomposition, RejectsBadOptions) {
  DecompositionOptions options;
  options.tolerance = 0.0;
  EXPECT_THROW(DecomposeSurface(TorusMesh(1, 0.3, 8, 4), options), std::invalid_argument);
  options.tolerance = 0.1;
  options.max_normal_angle = 2.0;
  EXPECT_THROW(DecomposeSurface(TorusMesh(1, 0.3, 8, 4), options), std::invalid_argument);
}

TEST(MeshRaycaster, MatchesBruteForce) {
  constexpr double kDistanceTolerance = 1e-12;  // [m] same arithmetic, different traversal order
  const TriMesh torus = TorusMesh(1.0, 0.4, 30, 15);
  const MeshRaycaster caster(torus);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int hits = 0;
  for (int i = 0; i < 500; ++i) {
    const Vec3 o(2.0 * u(rng), 2.0 * u(rng), 2.0 * u(rng));
    Vec3 d(u(rng), u(rng), u(rng));
    d.normalize();
    double best = INFINITY;
    for (const auto& tri : torus.triangles) {
      // Brute force: the plane hit, then inside-triangle by barycentric signs.
      const Vec3 &a = torus.vertices[tri[0]], &b = torus.vertices[tri[1]], &c = torus.vertices[tri[2]];
      const Vec3 n = (b - a).cross(c - a);
      const double denom = n.dot(d);
      if (denom == 0.0) continue;
      const double t = n.dot(a - o) / denom;
      if (t < 0.0) continue;
      const Vec3 p = o + t * d;
      if (n.dot((b - a).cross(p - a)) >= 0 && n.dot((c - b).cross(p - b)) >= 0 && n.dot((a - c).cross(p - c)) >= 0) {
        best = std::min(best, t);
      }
    }
    const auto got = caster.Cast(o, d, INFINITY);
    ASSERT_EQ(got.has_value(), std::isfinite(best)) << "ray " << i;
    if (got) {
      ++hits;
      EXPECT_NEAR(*got, best, kDistanceTolerance * (1.0 + best));
    }
  }
  EXPECT_GT(hits, 50);  // the torus covers a sizeable part of the rays' directions
}

}  // namespace
}  // namespace shapeprobe::sim
