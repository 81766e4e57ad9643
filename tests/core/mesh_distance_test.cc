// Hausdorff distances between meshes (core/mesh_distance.h) against closed forms.
#include "core/mesh_distance.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

namespace shapeprobe {
namespace {

// The axis-aligned box [lo, hi]^3 as 12 outward triangles.
TriMesh Box(double lo, double hi) {
  TriMesh m;
  for (int i = 0; i < 8; ++i) m.vertices.emplace_back(i & 1 ? hi : lo, i & 2 ? hi : lo, i & 4 ? hi : lo);
  m.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                 {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return m;
}

TEST(MeshDistance, NestedBoxesGiveTheClosedForms) {
  const TriMesh inner = Box(0.0, 1.0), outer = Box(-0.1, 1.1);
  const HausdorffReport h = Hausdorff(inner, outer, 0.01);
  // Every point of the inner box is 0.1 from the outer one's nearest face; the outer corners are
  // 0.1 * sqrt(3) from the inner corners.
  EXPECT_NEAR(h.forward, 0.1, 1e-12);
  EXPECT_NEAR(h.backward, 0.1 * std::sqrt(3.0), 1e-12);
  EXPECT_DOUBLE_EQ(h.two_sided(), h.backward);
  EXPECT_EQ(DirectedHausdorff(inner, inner, 0.05), 0.0);
}

TEST(MeshDistance, PointsInsideTrianglesCount) {
  // A flat square vs the same square with its centre lifted by 0.2: the largest gap is at the centre, which
  // no vertex of the flat square sees; sampling inside the triangles finds it (to spacing / 2).
  TriMesh flat, tent;
  flat.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  flat.triangles = {{0, 1, 2}, {0, 2, 3}};
  tent.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.5, 0.5, 0.2}};
  tent.triangles = {{0, 1, 4}, {1, 2, 4}, {2, 3, 4}, {3, 0, 4}};
  const double from_tent = DirectedHausdorff(tent, flat, 0.01);
  EXPECT_NEAR(from_tent, 0.2, 1e-12);  // the apex is a vertex
  const double from_flat = DirectedHausdorff(flat, tent, 0.01);
  // The flat centre's distance to the tent's faces: 0.2 * 0.5 / sqrt(0.5^2 + 0.2^2).
  const double exact = 0.2 * 0.5 / std::sqrt(0.25 + 0.04);
  EXPECT_LE(from_flat, exact + 1e-12);
  EXPECT_GE(from_flat, exact - 0.01);
}

TEST(MeshDistance, BadInputIsRejected) {
  EXPECT_THROW(DirectedHausdorff(TriMesh{}, Box(0, 1), 0.1), std::invalid_argument);
  EXPECT_THROW(DirectedHausdorff(Box(0, 1), Box(0, 1), 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace shapeprobe
