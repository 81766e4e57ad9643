// Topology measures of core/mesh.h on small meshes whose answers are known by construction.
#include "core/mesh.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace shapeprobe {
namespace {

constexpr double kVolumeTol = 1e-12;  // [m^3], exact arithmetic up to rounding on unit-sized meshes

TriMesh Tetrahedron(const Vec3& offset = Vec3::Zero()) {
  TriMesh m;
  m.vertices = {Vec3(0, 0, 0) + offset, Vec3(1, 0, 0) + offset, Vec3(0, 1, 0) + offset, Vec3(0, 0, 1) + offset};
  // Outward (counter-clockwise seen from outside).
  m.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return m;
}

TriMesh Octahedron() {
  TriMesh m;
  m.vertices = {Vec3(1, 0, 0), Vec3(-1, 0, 0), Vec3(0, 1, 0), Vec3(0, -1, 0), Vec3(0, 0, 1), Vec3(0, 0, -1)};
  // Top fan around +z then bottom fan around -z, outward.
  m.triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  return m;
}

/// Torus of radii R, r sampled on an n x m grid of (major, minor) angles, outward.
TriMesh Torus(int n, int m, double R = 1.0, double r = 0.4) {
  TriMesh mesh;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m; ++j) {
      const double u = 2 * std::numbers::pi * i / n;
      const double v = 2 * std::numbers::pi * j / m;
      mesh.vertices.emplace_back((R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u),
                                 r * std::sin(v));
    }
  }
  auto id = [&](int i, int j) { return ((i + n) % n) * m + (j + m) % m; };
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m; ++j) {
      mesh.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      mesh.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  }
  return mesh;
}

TEST(MeshTopology, TetrahedronIsClosedGenusZero) {
  const MeshTopology t = AnalyzeTopology(Tetrahedron());
  EXPECT_EQ(t.vertices, 4);
  EXPECT_EQ(t.edges, 6);
  EXPECT_EQ(t.faces, 4);
  EXPECT_EQ(t.components, 1);
  EXPECT_EQ(t.boundary_edges, 0);
  EXPECT_EQ(t.nonmanifold_edges, 0);
  EXPECT_EQ(t.nonmanifold_vertices, 0);
  EXPECT_EQ(t.inconsistent_edges, 0);
  EXPECT_EQ(t.degenerate_faces, 0);
  ASSERT_EQ(t.genus.size(), 1u);
  EXPECT_EQ(t.genus[0], 0);
  EXPECT_TRUE(t.closed_manifold());
  EXPECT_TRUE(t.consistently_oriented());
  EXPECT_NE(t.Describe().find("V=4 E=6 F=4"), std::string::npos) << t.Describe();
}

TEST(MeshTopology, SignedVolumeOfTetrahedronAndItsFlip) {
  TriMesh m = Tetrahedron(Vec3(5, -3, 2));
  EXPECT_NEAR(SignedVolume(m), 1.0 / 6.0, kVolumeTol);
  for (auto& t : m.triangles) std::swap(t[1], t[2]);
  EXPECT_NEAR(SignedVolume(m), -1.0 / 6.0, kVolumeTol);
}

TEST(MeshTopology, SignedVolumeOfOctahedron) {
  // |x|+|y|+|z| <= 1 has volume 4/3.
  EXPECT_NEAR(SignedVolume(Octahedron()), 4.0 / 3.0, kVolumeTol);
  EXPECT_TRUE(AnalyzeTopology(Octahedron()).consistently_oriented());
}

TEST(MeshTopology, OctahedronWithOneFlippedFaceIsInconsistent) {
  TriMesh m = Octahedron();
  std::swap(m.triangles[3][0], m.triangles[3][1]);
  const MeshTopology t = AnalyzeTopology(m);
  // The flipped face disagrees with each of its three neighbours.
  EXPECT_EQ(t.inconsistent_edges, 3);
  EXPECT_FALSE(t.consistently_oriented());
  EXPECT_TRUE(t.closed_manifold());  // orientation is not part of being a closed manifold
  EXPECT_EQ(t.genus, std::vector<int>{0});
}

TEST(MeshTopology, ProceduralTorusHasGenusOne) {
  const TriMesh m = Torus(48, 24);
  const MeshTopology t = AnalyzeTopology(m);
  EXPECT_EQ(t.vertices, 48 * 24);
  EXPECT_EQ(t.edges, 3 * 48 * 24);
  EXPECT_EQ(t.faces, 2 * 48 * 24);
  EXPECT_TRUE(t.closed_manifold()) << t.Describe();
  EXPECT_TRUE(t.consistently_oriented()) << t.Describe();
  EXPECT_EQ(t.genus, std::vector<int>{1});
  // Outward: positive volume, close to 2 pi^2 R r^2 for a fine grid.
  const double exact = 2 * std::numbers::pi * std::numbers::pi * 1.0 * 0.4 * 0.4;
  constexpr double kInscribedVolumeRelTol = 0.02;  // the inscribed grid loses ~1.4% at 48 x 24
  EXPECT_GT(SignedVolume(m), 0.0);
  EXPECT_NEAR(SignedVolume(m), exact, kInscribedVolumeRelTol * exact);
}

// Tetrahedron() and a second one, {0, 4, 5, 6}: the first reflected through the origin (which reverses the
// orientation, so the faces are reversed to stay outward). Vertex 0 is common to both; faces 4-7 are the second's.
TriMesh TwoTetrahedraSharingAVertex() {
  TriMesh m = Tetrahedron();
  m.vertices.push_back(Vec3(-1, 0, 0));
  m.vertices.push_back(Vec3(0, -1, 0));
  m.vertices.push_back(Vec3(0, 0, -1));
  m.triangles.push_back({0, 4, 5});
  m.triangles.push_back({0, 6, 4});
  m.triangles.push_back({0, 5, 6});
  m.triangles.push_back({4, 6, 5});
  return m;
}

TEST(MeshTopology, TwoTetrahedraSharingAVertexAreTwoComponentsAndAPinch) {
  // Components are counted through shared edges, so a common vertex does not join them.
  const TriMesh m = TwoTetrahedraSharingAVertex();
  const MeshTopology t = AnalyzeTopology(m);
  EXPECT_EQ(t.vertices, 7);
  EXPECT_EQ(t.edges, 12);
  EXPECT_EQ(t.faces, 8);
  EXPECT_EQ(t.components, 2);
  EXPECT_EQ(t.nonmanifold_vertices, 1);
  EXPECT_EQ(t.nonmanifold_edges, 0);
  EXPECT_EQ(t.boundary_edges, 0);
  EXPECT_FALSE(t.closed_manifold());
  EXPECT_EQ(t.genus, (std::vector<int>{0, 0}));
  const std::vector<TriMesh> parts = SplitComponents(m);
  ASSERT_EQ(parts.size(), 2u);
  for (const TriMesh& part : parts) {
    EXPECT_EQ(part.vertices.size(), 4u);
    EXPECT_EQ(part.triangles.size(), 4u);
    EXPECT_TRUE(AnalyzeTopology(part).closed_manifold());
    EXPECT_NEAR(SignedVolume(part), 1.0 / 6.0, kVolumeTol);
  }
}

TEST(MeshTopology, OpenMeshHasBoundaryEdgesAndDiskGenus) {
  TriMesh m = Tetrahedron();
  m.triangles.pop_back();  // remove face {1,2,3}: a disk bounded by the triangle 1-2-3
  const MeshTopology t = AnalyzeTopology(m);
  EXPECT_EQ(t.boundary_edges, 3);
  EXPECT_EQ(t.nonmanifold_vertices, 0);  // boundary vertices have a single fan
  EXPECT_FALSE(t.closed_manifold());
  EXPECT_TRUE(t.consistently_oriented());
  EXPECT_EQ(t.genus, std::vector<int>{0});  // chi = 1 = 2 - 2g - b with b = 1
}

TEST(MeshTopology, ThreeFacesOnOneEdgeIsNonManifold) {
  TriMesh m;
  m.vertices = {Vec3(0, 0, 0), Vec3(0, 0, 1), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(-1, -1, 0)};
  m.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  const MeshTopology t = AnalyzeTopology(m);
  EXPECT_EQ(t.edges, 7);
  EXPECT_EQ(t.nonmanifold_edges, 1);
  EXPECT_EQ(t.boundary_edges, 6);
  EXPECT_EQ(t.components, 1);
  EXPECT_FALSE(t.closed_manifold());
}

TEST(MeshTopology, DegenerateFaceIsCountedAndBreaksClosedness) {
  TriMesh m = Tetrahedron();
  m.triangles.push_back({0, 0, 1});
  const MeshTopology t = AnalyzeTopology(m);
  EXPECT_EQ(t.degenerate_faces, 1);
  EXPECT_EQ(t.faces, 5);
  EXPECT_EQ(t.nonmanifold_edges, 0);  // degenerate faces stay out of incidence counts
  EXPECT_FALSE(t.closed_manifold());
}

TEST(MeshTopology, UnreferencedVerticesAreNotCounted) {
  TriMesh m = Tetrahedron();
  m.vertices.push_back(Vec3(9, 9, 9));
  EXPECT_EQ(AnalyzeTopology(m).vertices, 4);
}

TEST(MeshTopology, OutOfRangeIndexThrows) {
  TriMesh m = Tetrahedron();
  m.triangles.push_back({0, 1, 7});
  EXPECT_THROW(AnalyzeTopology(m), std::invalid_argument);
  EXPECT_THROW(SignedVolume(m), std::invalid_argument);
}

TEST(MeshTopology, EmptyMeshIsNotClosed) {
  const MeshTopology t = AnalyzeTopology(TriMesh{});
  EXPECT_EQ(t.faces, 0);
  EXPECT_EQ(t.components, 0);
  EXPECT_FALSE(t.closed_manifold());
  EXPECT_EQ(SignedVolume(TriMesh{}), 0.0);
}

// DefectFaces names the faces AnalyzeTopology counts against closedness, so the prober can refine them.
TEST(MeshDefects, AClosedMeshHasNone) {
  EXPECT_TRUE(DefectFaces(Tetrahedron()).empty());
  EXPECT_TRUE(DefectFaces(Octahedron()).empty());
  EXPECT_TRUE(DefectFaces(Torus(12, 8)).empty());
  EXPECT_TRUE(DefectFaces(TriMesh{}).empty());
}

TEST(MeshDefects, BoundaryEdgesNameTheirFaces) {
  TriMesh m = Tetrahedron();
  m.triangles.pop_back();  // the disk bounded by 1-2-3: each face left has one boundary edge
  EXPECT_EQ(DefectFaces(m), (std::vector<int>{0, 1, 2}));
  TriMesh o = Octahedron();
  o.triangles.erase(o.triangles.begin() + 5);  // {1, 2, 5}: its three neighbours, across 1-2, 2-5, 5-1
  EXPECT_EQ(DefectFaces(o), (std::vector<int>{1, 4, 5}));
}

TEST(MeshDefects, ANonManifoldEdgeNamesEveryFaceOnIt) {
  TriMesh m = Tetrahedron();
  m.vertices.push_back(Vec3(-1, -1, 0));
  m.triangles.push_back({0, 4, 1});  // a third face on edge 0-1, whose own other edges are boundary
  EXPECT_EQ(DefectFaces(m), (std::vector<int>{0, 1, 4}));
}

TEST(MeshDefects, APinchedVertexNamesEveryFaceAtIt) {
  // Every face but 3 and 7 (vertices {1, 2, 3} and {4, 6, 5}), the two away from the shared vertex.
  EXPECT_EQ(DefectFaces(TwoTetrahedraSharingAVertex()), (std::vector<int>{0, 1, 2, 4, 5, 6}));
}

TEST(MeshDefects, ADegenerateFaceIsNamed) {
  TriMesh m = Tetrahedron();
  m.triangles.push_back({0, 0, 1});
  EXPECT_EQ(DefectFaces(m), std::vector<int>{4});
}

}  // namespace
}  // namespace shapeprobe
