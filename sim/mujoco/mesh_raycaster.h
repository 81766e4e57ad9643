// Ray casting against a triangle mesh in double precision: the ground truth that MuJoCo's rangefinder
// (float mesh vertices) is checked against. A bounding-volume hierarchy (median splits of triangle
// centroids) keeps a cast logarithmic; Moller-Trumbore per triangle. Both sides of a triangle count.
#pragma once

#include <array>
#include <optional>
#include <vector>

#include "core/geometry.h"
#include "core/mesh.h"

namespace shapeprobe::sim {

class MeshRaycaster {
 public:
  /// @pre every triangle index is < mesh.vertices.size().
  explicit MeshRaycaster(TriMesh mesh);

  /// Smallest t in [0, t_max] with origin + t * dir on a triangle, or nullopt. dir need not be unit
  /// (t is then in units of |dir|).
  std::optional<double> Cast(const Vec3& origin, const Vec3& dir, double t_max) const;

  const TriMesh& mesh() const { return mesh_; }

 private:
  struct Node {
    Vec3 lo, hi;     // bounding box of the triangles below
    int first = 0;   // leaf: first index into order_
    int count = 0;   // leaf: number of triangles (> 0); inner: 0
    int left = -1;   // inner: children
    int right = -1;
  };
  int Build(int begin, int end, int depth);  // returns the node index of order_[begin, end)

  TriMesh mesh_;
  std::vector<int> order_;   // triangle ids, grouped by leaf
  std::vector<Node> nodes_;  // nodes_[0] is the root
};

}  // namespace shapeprobe::sim
