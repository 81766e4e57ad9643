// CGAL surface mesher wrapper: closed, manifold, outward meshes with the right genus, every component
// meshed, vertices on S, the radius bound met.
#include "sim/tessellate.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "core/mesh.h"

namespace shapeprobe::sim {
namespace {

constexpr double kOnSurfaceTol = 1e-6;  // [m] distance of a vertex to S (bisection stops at 2e-7 here)
constexpr double kPi = std::numbers::pi;

double Sphere(const Vec3& p) { return p.squaredNorm() - 1.0; }

constexpr double kTorusR = 1.0;
constexpr double kTorusr = 0.4;
double Torus(const Vec3& p) {
  const double s = p.squaredNorm() + kTorusR * kTorusR - kTorusr * kTorusr;
  return s * s - 4 * kTorusR * kTorusR * (p.x() * p.x() + p.y() * p.y());
}
double TorusDistance(const Vec3& p) {
  return std::abs(std::hypot(std::hypot(p.x(), p.y()) - kTorusR, p.z()) - kTorusr);
}

// Two spheres of radius 0.5 centred at (+-0.8, 0, 0) (DESIGN's two_spheres).
double TwoSpheres(const Vec3& p) {
  return ((p - Vec3(0.8, 0, 0)).squaredNorm() - 0.25) * ((p - Vec3(-0.8, 0, 0)).squaredNorm() - 0.25);
}

double Circumradius(const TriMesh& m, const std::array<int, 3>& t) {
  const Vec3& a = m.vertices[t[0]];
  const Vec3& b = m.vertices[t[1]];
  const Vec3& c = m.vertices[t[2]];
  return (a - b).norm() * (b - c).norm() * (c - a).norm() / (2.0 * (b - a).cross(c - a).norm());
}

TessellateOptions Options(double radius_bound, double bounding_radius = 2.0) {
  TessellateOptions o;
  o.bounding_radius = bounding_radius;
  o.radius_bound = radius_bound;
  o.distance_bound = radius_bound;
  return o;
}

TEST(TessellateImplicit, SphereIsClosedGenusZeroOutwardOnSurface) {
  const TessellateOptions options = Options(0.1);
  const TessellateResult r = TessellateImplicit(Sphere, {Vec3::Zero()}, options);
  const MeshTopology t = AnalyzeTopology(r.mesh);
  EXPECT_TRUE(t.closed_manifold()) << t.Describe();
  EXPECT_TRUE(t.consistently_oriented()) << t.Describe();
  EXPECT_EQ(t.genus, std::vector<int>{0});
  EXPECT_EQ(r.components, 1);
  EXPECT_GT(r.seed_points, 0);
  for (const Vec3& p : r.mesh.vertices) EXPECT_NEAR(p.norm(), 1.0, kOnSurfaceTol);
  // Inscribed polyhedron: volume a little below 4/3 pi, positive when outward.
  const double exact = 4.0 / 3.0 * kPi;
  constexpr double kInscribedVolumeRelTol = 0.05;  // facets of circumradius <= 0.1 on the unit sphere
  EXPECT_GT(SignedVolume(r.mesh), (1 - kInscribedVolumeRelTol) * exact);
  EXPECT_LT(SignedVolume(r.mesh), exact);
  for (const auto& tri : r.mesh.triangles) {
    // A facet's circumradius is at most the radius of its surface Delaunay ball.
    EXPECT_LE(Circumradius(r.mesh, tri), options.radius_bound);
  }
}

TEST(TessellateImplicit, TorusIsClosedGenusOneOnSurface) {
  // The bounding centre (origin) is outside the torus: only the seeded initial points make this work.
  const TessellateResult r = TessellateImplicit(Torus, {Vec3(1, 0, 0)}, Options(0.08));
  const MeshTopology t = AnalyzeTopology(r.mesh);
  EXPECT_TRUE(t.closed_manifold()) << t.Describe();
  EXPECT_TRUE(t.consistently_oriented()) << t.Describe();
  EXPECT_EQ(t.genus, std::vector<int>{1}) << t.Describe();
  for (const Vec3& p : r.mesh.vertices) EXPECT_LT(TorusDistance(p), kOnSurfaceTol);
  const double exact = 2 * kPi * kPi * kTorusR * kTorusr * kTorusr;
  constexpr double kInscribedVolumeRelTol = 0.1;  // radius bound 0.08 against minor radius 0.4
  EXPECT_GT(SignedVolume(r.mesh), (1 - kInscribedVolumeRelTol) * exact);
  EXPECT_LT(SignedVolume(r.mesh), exact);
}

// The mesher keeps its bad facets and vertices in ordered sets of handles: by address, the mesh depended on
// where the heap put the triangulation (a different MuJoCo world, costs and mesh on every run). The same
// call with the heap laid out differently (blocks held and freed between the calls) gives the same mesh,
// bitwise.
TEST(TessellateImplicit, SameMeshWhereverTheHeapPutsIt) {
  const TessellateResult first = TessellateImplicit(Torus, {Vec3(1, 0, 0)}, Options(0.08));
  for (int round = 0; round < 3; ++round) {
    std::vector<std::unique_ptr<char[]>> held;
    for (int k = 0; k < 2000; ++k) {
      held.push_back(std::make_unique<char[]>(static_cast<size_t>(16 + (k * 7919 + round * 104729) % 3000)));
      if (k % 3 == 0) held[static_cast<size_t>(k / 2)].reset();
    }
    const TessellateResult again = TessellateImplicit(Torus, {Vec3(1, 0, 0)}, Options(0.08));
    ASSERT_EQ(again.mesh.vertices.size(), first.mesh.vertices.size()) << "round " << round;
    ASSERT_EQ(again.mesh.triangles, first.mesh.triangles) << "round " << round;
    for (size_t i = 0; i < first.mesh.vertices.size(); ++i)
      ASSERT_EQ(again.mesh.vertices[i], first.mesh.vertices[i]) << "vertex " << i << ", round " << round;
  }
}

TEST(TessellateImplicit, TanglecubeHasGenusFive) {
  // DESIGN's tanglecube: one component of genus 5; the bounding centre (origin) is outside the object.
  auto tanglecube = [](const Vec3& p) {
    const double x2 = p.x() * p.x(), y2 = p.y() * p.y(), z2 = p.z() * p.z();
    return x2 * x2 - 5 * x2 + y2 * y2 - 5 * y2 + z2 * z2 - 5 * z2 + 11.8;
  };
  const TessellateResult r = TessellateImplicit(tanglecube, {Vec3(1.58, 1.58, 1.58)}, Options(0.1, 4.0));
  const MeshTopology t = AnalyzeTopology(r.mesh);
  EXPECT_TRUE(t.closed_manifold()) << t.Describe();
  EXPECT_TRUE(t.consistently_oriented()) << t.Describe();
  EXPECT_EQ(t.genus, std::vector<int>{5}) << t.Describe();
  EXPECT_GT(SignedVolume(r.mesh), 0.0);
}

TEST(TessellateImplicit, EveryComponentIsMeshedAndOutward) {
  const TessellateResult r =
      TessellateImplicit(TwoSpheres, {Vec3(0.8, 0, 0), Vec3(-0.8, 0, 0)}, Options(0.08));
  const MeshTopology t = AnalyzeTopology(r.mesh);
  EXPECT_TRUE(t.closed_manifold()) << t.Describe();
  EXPECT_EQ(t.components, 2);
  EXPECT_EQ(r.components, 2);
  EXPECT_EQ(t.genus, (std::vector<int>{0, 0}));
  for (const TriMesh& part : SplitComponents(r.mesh)) {
    EXPECT_GT(SignedVolume(part), 0.0);
    for (const Vec3& p : part.vertices) {
      EXPECT_NEAR(std::min((p - Vec3(0.8, 0, 0)).norm(), (p + Vec3(0.8, 0, 0)).norm()), 0.5, kOnSurfaceTol);
    }
  }
}

TEST(TessellateImplicit, CavityBoundaryIsOrientedTowardsTheCavity) {
  // A shell 0.5 <= |p| <= 1: the inner sphere is a component whose outward normal points to the centre.
  auto shell = [](const Vec3& p) { return (p.squaredNorm() - 1.0) * (p.squaredNorm() - 0.25); };
  const TessellateResult r = TessellateImplicit(shell, {Vec3(0.75, 0, 0)}, Options(0.08));
  const std::vector<TriMesh> parts = SplitComponents(r.mesh);
  ASSERT_EQ(parts.size(), 2u);
  int inner = 0;
  for (const TriMesh& part : parts) {
    const bool is_inner = part.vertices[0].norm() < 0.75;
    inner += is_inner;
    EXPECT_EQ(SignedVolume(part) < 0.0, is_inner);
  }
  EXPECT_EQ(inner, 1);
  EXPECT_GT(SignedVolume(r.mesh), 0.0);  // total: the shell's volume
}

TEST(TessellateImplicit, PositionalFormMatchesOptions) {
  const TriMesh m = TessellateImplicit(Sphere, {Vec3::Zero()}, Vec3::Zero(), 2.0, 0.2, 0.2);
  EXPECT_TRUE(AnalyzeTopology(m).closed_manifold());
  // A finer radius bound gives more vertices.
  const TriMesh fine = TessellateImplicit(Sphere, {Vec3::Zero()}, Vec3::Zero(), 2.0, 0.1, 0.1);
  EXPECT_GT(fine.vertices.size(), 2 * m.vertices.size());
}

TEST(TessellateImplicit, BadInputThrows) {
  EXPECT_THROW(TessellateImplicit(Sphere, {Vec3(3, 0, 0)}, Options(0.1)), std::invalid_argument);   // outside ball
  EXPECT_THROW(TessellateImplicit(Sphere, {Vec3(1.5, 0, 0)}, Options(0.1)), std::invalid_argument); // f > 0
  EXPECT_THROW(TessellateImplicit(Sphere, {}, Options(0.1)), std::invalid_argument);
  // A surface that its bounding sphere cuts: CGAL's mesher refined it without end; now an error naming a point.
  try {
    TessellateImplicit(Sphere, {Vec3::Zero()}, Options(0.1, 0.9));
    ADD_FAILURE() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("reaches the bounding sphere"), std::string::npos) << e.what();
  }
  TessellateOptions bad = Options(0.1);
  bad.radius_bound = 0.0;
  try {
    TessellateImplicit(Sphere, {Vec3::Zero()}, bad);
    ADD_FAILURE() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("radius_bound"), std::string::npos) << e.what();
  }
}

// A radius bound too fine for max_triangles is refused from a coarse mesh's area before the refinement (at
// 0.0001 on a 0.5 m sphere the mesher had passed 17 GB), or from the count after it; the bound it suggests fits.
TEST(TessellateImplicit, AMeshBeyondMaxTrianglesIsRefusedWithTheBoundThatFits) {
  TessellateOptions o = Options(0.0005);  // unit sphere: about 4 pi / (0.72 r^2) = 7e7 triangles
  o.max_triangles = 2000;
  try {
    TessellateImplicit(Sphere, {Vec3::Zero()}, o);
    ADD_FAILURE() << "expected TessellationTooFine";
  } catch (const TessellationTooFine& e) {
    EXPECT_TRUE(e.estimated());
    EXPECT_NEAR(e.area(), 4.0 * kPi, 0.05 * 4.0 * kPi);
    EXPECT_GT(e.triangles(), 5e7);
    EXPECT_NE(std::string(e.what()).find("more than the 2000 allowed"), std::string::npos) << e.what();
    o.radius_bound = o.distance_bound = e.finest_radius_bound();
    const size_t n = TessellateImplicit(Sphere, {Vec3::Zero()}, o).mesh.triangles.size();
    EXPECT_LE(n, 2000u);
    EXPECT_GT(n, 1000u) << "the suggested bound is about the finest within the limit";
  }
  // No coarse pass at a bound as coarse as it (a tenth of the bounding ball's diameter): the count decides.
  TessellateOptions coarse = Options(0.3);
  coarse.max_triangles = 50;
  try {
    TessellateImplicit(Sphere, {Vec3::Zero()}, coarse);
    ADD_FAILURE() << "expected TessellationTooFine";
  } catch (const TessellationTooFine& e) {
    EXPECT_FALSE(e.estimated());
    EXPECT_GT(e.triangles(), 50.0);
  }
  coarse.max_triangles = 0;  // no limit
  EXPECT_GT(TessellateImplicit(Sphere, {Vec3::Zero()}, coarse).mesh.triangles.size(), 50u);
}

}  // namespace
}  // namespace shapeprobe::sim
