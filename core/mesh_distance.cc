#include "core/mesh_distance.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace shapeprobe {

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Triangle = K::Triangle_3;
using Iterator = std::vector<Triangle>::const_iterator;
using Primitive = CGAL::AABB_triangle_primitive<K, Iterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<K, Primitive>>;

K::Point_3 P(const Vec3& v) { return K::Point_3(v.x(), v.y(), v.z()); }

void RequireTriangles(const TriMesh& mesh, const char* which) {
  if (mesh.triangles.empty()) throw std::invalid_argument(std::string("Hausdorff: the ") + which + " mesh has no triangle");
}

}  // namespace

double DirectedHausdorff(const TriMesh& from, const TriMesh& to, double spacing) {
  RequireTriangles(from, "first");
  RequireTriangles(to, "second");
  if (!(spacing > 0.0) || !std::isfinite(spacing)) throw std::invalid_argument("Hausdorff: spacing must be > 0");
  std::vector<Triangle> triangles;
  triangles.reserve(to.triangles.size());
  for (const auto& t : to.triangles)
    triangles.emplace_back(P(to.vertices[t[0]]), P(to.vertices[t[1]]), P(to.vertices[t[2]]));
  Tree tree(triangles.begin(), triangles.end());
  tree.accelerate_distance_queries();
  double worst = 0.0;
  auto visit = [&](const Vec3& p) { worst = std::max(worst, std::sqrt(tree.squared_distance(P(p)))); };
  for (const auto& t : from.triangles) {
    const Vec3 &a = from.vertices[t[0]], &b = from.vertices[t[1]], &c = from.vertices[t[2]];
    const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    // Barycentric grid with n steps per edge: neighbouring points are at most longest / n apart.
    const int n = std::max(1, static_cast<int>(std::ceil(longest / spacing)));
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        const double u = static_cast<double>(i) / n, v = static_cast<double>(j) / n;
        visit(a + u * (b - a) + v * (c - a));
      }
  }
  return worst;
}

HausdorffReport Hausdorff(const TriMesh& reconstruction, const TriMesh& reference, double spacing) {
  return {DirectedHausdorff(reconstruction, reference, spacing), DirectedHausdorff(reference, reconstruction, spacing)};
}

}  // namespace shapeprobe
