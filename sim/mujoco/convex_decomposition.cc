#include "sim/mujoco/convex_decomposition.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace shapeprobe::sim {
namespace {

// A triangle whose height is below this fraction of its longest edge is a sliver: its points are within
// that fraction of the edge, which its neighbours share, and qhull rejects a piece made of it alone
// (measured: a 1 m triangle 1e-15 m high). Vertices are float in MuJoCo anyway (relative 6e-8).
constexpr double kSliverFraction = 1e-9;
// Normals that cancel to below this fraction of their summed lengths have no mean direction.
constexpr double kCancelledNormalFraction = 1e-9;

struct TriangleInfo {
  Vec3 centroid;
  Vec3 unit_normal;
  Vec3 area_normal;  // (b - a) x (c - a)
};

struct PatchShape {
  Vec3 normal = Vec3::UnitZ();
  double width = 0.0;
  bool normals_agree = false;
};

PatchShape Shape(const TriMesh& mesh, const std::vector<TriangleInfo>& info, const std::vector<int>& ids,
                 double cos_max_angle) {
  PatchShape shape;
  Vec3 sum = Vec3::Zero();
  double length_sum = 0.0;
  for (int t : ids) {
    sum += info[t].area_normal;
    length_sum += info[t].area_normal.norm();
  }
  if (sum.norm() <= kCancelledNormalFraction * length_sum) return shape;
  shape.normal = sum.normalized();
  shape.normals_agree = true;
  for (int t : ids) {
    if (info[t].unit_normal.dot(shape.normal) < cos_max_angle) shape.normals_agree = false;
  }
  double lo = INFINITY, hi = -INFINITY;
  for (int t : ids) {
    for (int k : mesh.triangles[t]) {
      double h = mesh.vertices[k].dot(shape.normal);
      lo = std::min(lo, h);
      hi = std::max(hi, h);
    }
  }
  shape.width = hi - lo;
  return shape;
}

ConvexPiece MakePiece(const TriMesh& mesh, std::vector<int> ids, const PatchShape& shape, double flat_depth) {
  ConvexPiece piece;
  piece.normal = shape.normal;
  std::sort(ids.begin(), ids.end());
  piece.triangles = ids;
  for (int t : ids) {
    for (int k : mesh.triangles[t]) piece.vertices.push_back(mesh.vertices[k]);
  }
  auto less = [](const Vec3& a, const Vec3& b) {
    return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
  };
  std::sort(piece.vertices.begin(), piece.vertices.end(), less);
  piece.vertices.erase(std::unique(piece.vertices.begin(), piece.vertices.end()), piece.vertices.end());
  if (shape.width < flat_depth) {
    const size_t n = piece.vertices.size();
    for (size_t i = 0; i < n; ++i) piece.vertices.push_back(piece.vertices[i] - flat_depth * shape.normal);
  }
  double lo = INFINITY, hi = -INFINITY;
  for (const Vec3& v : piece.vertices) {
    lo = std::min(lo, v.dot(shape.normal));
    hi = std::max(hi, v.dot(shape.normal));
  }
  piece.slab_width = hi - lo;
  return piece;
}

}  // namespace

void DecompositionOptions::Validate() const {
  auto fail = [](const std::string& field, double value, const std::string& allowed) {
    std::ostringstream msg;
    msg << "DecompositionOptions." << field << " = " << value << " (allowed: " << allowed << ")";
    throw std::invalid_argument(msg.str());
  };
  if (!(tolerance > 0.0) || !std::isfinite(tolerance)) fail("tolerance", tolerance, "> 0 [m]");
  if (!(max_normal_angle > 0.0 && max_normal_angle < std::numbers::pi / 2)) {
    fail("max_normal_angle", max_normal_angle, "(0, pi/2) [rad]");
  }
  if (!(flat_depth >= 0.0) || !std::isfinite(flat_depth)) fail("flat_depth", flat_depth, ">= 0 [m]");
}

Decomposition DecomposeSurface(const TriMesh& mesh, const DecompositionOptions& options) {
  options.Validate();
  if (mesh.triangles.empty()) throw std::invalid_argument("DecomposeSurface: the mesh has no triangles");
  const double flat_depth = options.flat_depth > 0.0 ? options.flat_depth : options.tolerance / 4.0;
  const double cos_max_angle = std::cos(options.max_normal_angle);

  Decomposition out;
  std::vector<TriangleInfo> info(mesh.triangles.size());
  std::vector<int> all;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Vec3& a = mesh.vertices[mesh.triangles[t][0]];
    const Vec3& b = mesh.vertices[mesh.triangles[t][1]];
    const Vec3& c = mesh.vertices[mesh.triangles[t][2]];
    info[t].centroid = (a + b + c) / 3.0;
    info[t].area_normal = (b - a).cross(c - a);
    const double area2 = info[t].area_normal.norm();
    const double longest2 = std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    if (area2 <= kSliverFraction * longest2) {  // height = area2 / longest <= kSliverFraction * longest
      ++out.dropped_triangles;
      continue;
    }
    info[t].unit_normal = info[t].area_normal / area2;
    all.push_back(static_cast<int>(t));
  }
  if (all.empty()) {
    throw std::invalid_argument("DecomposeSurface: every triangle of the mesh is degenerate (zero area or a sliver)");
  }

  std::vector<std::vector<int>> stack;
  stack.push_back(std::move(all));
  while (!stack.empty()) {
    std::vector<int> ids = std::move(stack.back());
    stack.pop_back();
    PatchShape shape = Shape(mesh, info, ids, cos_max_angle);
    const bool flat = shape.normals_agree && shape.width <= options.tolerance;
    if (flat || ids.size() == 1) {
      if (ids.size() == 1) {  // a single triangle is flat whatever the tolerance
        shape.normal = info[ids[0]].unit_normal;
        shape.width = 0.0;
      }
      out.pieces.push_back(MakePiece(mesh, std::move(ids), shape, flat_depth));
      out.max_slab_width = std::max(out.max_slab_width, out.pieces.back().slab_width);
      continue;
    }
    Vec3 lo = info[ids[0]].centroid, hi = lo;
    for (int t : ids) {
      lo = lo.cwiseMin(info[t].centroid);
      hi = hi.cwiseMax(info[t].centroid);
    }
    int axis = 0;
    (hi - lo).maxCoeff(&axis);
    const auto middle = ids.begin() + static_cast<std::ptrdiff_t>(ids.size() / 2);
    std::nth_element(ids.begin(), middle, ids.end(), [&](int a, int b) {
      const double ca = info[a].centroid[axis], cb = info[b].centroid[axis];
      return ca < cb || (ca == cb && a < b);
    });
    stack.emplace_back(ids.begin(), middle);
    stack.emplace_back(middle, ids.end());
  }
  // Depth-first order depends only on the input: deterministic. Sort by first triangle for a stable listing.
  std::sort(out.pieces.begin(), out.pieces.end(),
            [](const ConvexPiece& a, const ConvexPiece& b) { return a.triangles.front() < b.triangles.front(); });
  return out;
}

}  // namespace shapeprobe::sim
