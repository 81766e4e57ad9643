// Exact point-to-surface distances for the head's clearance. MuJoCo 2.2.2 reports a gap for near-contacts
// within a geom margin, but for mesh and ellipsoid pairs (MPR) that gap is wrong away from the line of
// centres (it even reports penetration at a positive gap), so the device measures clearance here and uses
// MuJoCo only to find the candidates within the margin and to decide contact (margin 0).
#pragma once

#include "core/geometry.h"
#include "core/mesh.h"  // PointTriangleDistance

namespace shapeprobe::sim {

/// Signed distance from p to the ellipsoid with semi-axes `axes` (> 0) centred at the origin, aligned with
/// the axes [m]: exact (bisection on the Lagrange parameter to machine precision) outside; inside, the
/// first-order estimate f / |grad f| (negative), which is all contact decisions need.
double PointEllipsoidDistance(const Vec3& p, const Vec3& axes);

/// Signed distance from p to the capsule of `radius` around the segment [-half_length, half_length] on z [m].
double PointCapsuleDistance(const Vec3& p, double radius, double half_length);

}  // namespace shapeprobe::sim
