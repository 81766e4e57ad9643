#include "sim/mujoco/mesh_raycaster.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace shapeprobe::sim {
namespace {

constexpr int kLeafSize = 4;
constexpr int kMaxDepth = 48;

// Slab test: does the ray enter the box [lo, hi] within [0, t_max]?
bool HitsBox(const Vec3& lo, const Vec3& hi, const Vec3& o, const Vec3& inv, double t_max) {
  double t0 = 0.0, t1 = t_max;
  for (int a = 0; a < 3; ++a) {
    double ta = (lo[a] - o[a]) * inv[a];
    double tb = (hi[a] - o[a]) * inv[a];
    if (std::isnan(ta) || std::isnan(tb)) {  // dir[a] == 0 and o on the slab's boundary plane
      if (o[a] < lo[a] || o[a] > hi[a]) return false;
      continue;
    }
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}

// Moller-Trumbore, both faces. Returns t or a negative value.
double HitTriangle(const Vec3& o, const Vec3& d, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 e1 = b - a, e2 = c - a;
  const Vec3 p = d.cross(e2);
  const double det = e1.dot(p);
  if (det == 0.0) return -1.0;
  const double inv = 1.0 / det;
  const Vec3 s = o - a;
  const double u = s.dot(p) * inv;
  if (u < 0.0 || u > 1.0) return -1.0;
  const Vec3 q = s.cross(e1);
  const double v = d.dot(q) * inv;
  if (v < 0.0 || u + v > 1.0) return -1.0;
  return e2.dot(q) * inv;
}

}  // namespace

MeshRaycaster::MeshRaycaster(TriMesh mesh) : mesh_(std::move(mesh)) {
  if (mesh_.triangles.empty()) throw std::invalid_argument("MeshRaycaster: the mesh has no triangles");
  order_.resize(mesh_.triangles.size());
  for (size_t i = 0; i < order_.size(); ++i) order_[i] = static_cast<int>(i);
  nodes_.reserve(4 * order_.size() / kLeafSize + 2);
  Build(0, static_cast<int>(order_.size()), 0);
}

int MeshRaycaster::Build(int begin, int end, int depth) {
  const int index = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  Vec3 lo = Vec3::Constant(INFINITY), hi = Vec3::Constant(-INFINITY);
  Vec3 clo = lo, chi = hi;
  auto centroid = [&](int t) {
    const auto& tri = mesh_.triangles[t];
    return Vec3((mesh_.vertices[tri[0]] + mesh_.vertices[tri[1]] + mesh_.vertices[tri[2]]) / 3.0);
  };
  for (int i = begin; i < end; ++i) {
    for (int k : mesh_.triangles[order_[i]]) {
      lo = lo.cwiseMin(mesh_.vertices[k]);
      hi = hi.cwiseMax(mesh_.vertices[k]);
    }
    const Vec3 c = centroid(order_[i]);
    clo = clo.cwiseMin(c);
    chi = chi.cwiseMax(c);
  }
  nodes_[index].lo = lo;
  nodes_[index].hi = hi;
  if (end - begin <= kLeafSize || depth >= kMaxDepth) {
    nodes_[index].first = begin;
    nodes_[index].count = end - begin;
    return index;
  }
  int axis = 0;
  (chi - clo).maxCoeff(&axis);
  const int mid = (begin + end) / 2;
  std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                   [&](int a, int b) { return centroid(a)[axis] < centroid(b)[axis]; });
  const int left = Build(begin, mid, depth + 1);
  const int right = Build(mid, end, depth + 1);
  nodes_[index].left = left;
  nodes_[index].right = right;
  return index;
}

std::optional<double> MeshRaycaster::Cast(const Vec3& origin, const Vec3& dir, double t_max) const {
  const Vec3 inv(1.0 / dir.x(), 1.0 / dir.y(), 1.0 / dir.z());
  double best = t_max;
  bool found = false;
  int stack[2 * kMaxDepth + 8];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    if (!HitsBox(node.lo, node.hi, origin, inv, best)) continue;
    if (node.count > 0) {
      for (int i = node.first; i < node.first + node.count; ++i) {
        const auto& tri = mesh_.triangles[order_[i]];
        const double t = HitTriangle(origin, dir, mesh_.vertices[tri[0]], mesh_.vertices[tri[1]],
                                     mesh_.vertices[tri[2]]);
        if (t >= 0.0 && t <= best) {
          best = t;
          found = true;
        }
      }
    } else {
      stack[top++] = node.right;
      stack[top++] = node.left;
    }
  }
  if (!found) return std::nullopt;
  return best;
}

}  // namespace shapeprobe::sim
