// Distances between triangle meshes: how far a reconstruction is from a reference surface given as a
// mesh (a MuJoCo mesh object, a scanned part), in both directions.
#pragma once

#include "core/mesh.h"

namespace shapeprobe {

/// One-sided Hausdorff distance from `from` to `to` [m], measured: the largest distance to `to` over the
/// vertices of `from` and points spread over its triangles at most `spacing` apart (so the true value exceeds
/// the result by at most spacing / 2). Nearest-triangle queries use an AABB tree.
/// @throws std::invalid_argument when either mesh has no triangle or spacing is not > 0.
double DirectedHausdorff(const TriMesh& from, const TriMesh& to, double spacing);

struct HausdorffReport {
  double forward = 0.0;   ///< reconstruction -> reference [m]
  double backward = 0.0;  ///< reference -> reconstruction [m]
  double two_sided() const { return forward > backward ? forward : backward; }
};

/// Both directed distances between `reconstruction` and `reference`, at `spacing` [m].
HausdorffReport Hausdorff(const TriMesh& reconstruction, const TriMesh& reference, double spacing);

}  // namespace shapeprobe
