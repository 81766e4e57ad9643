// Exact point-to-surface distances for the head's clearance. MuJoCo 2.2.2 reports a gap for near-contacts
// within a geom margin, but for mesh and ellipsoid pairs (MPR) that gap is wrong away from the line of
// centres (it even reports penetration at a positive gap), so the device measures clearance here and uses
// MuJoCo only to find the candidates within the margin and to decide contact (margin 0).
#pragma once

#include "core/geometry.h"

namespace shapeprobe::sim {

/// Distance from p to the triangle (a, b, c) [m] (closest point by Voronoi regions of the triangle).
double PointTriangleDistance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

/// Signed distance from p to the ellipsoid with semi-axes `axes` (> 0) centred at the origin, aligned with
/// the axes [m]: exact (bisection on the Lagrange parameter to machine precision) outside; inside, the
/// first-order estimate f / |grad f| (negative), which is all contact decisions need.
double PointEllipsoidDistance(const Vec3& p, const Vec3& axes);

/// Signed distance from p to the capsule of `radius` around the segment [-half_length, half_length] on z [m].
double PointCapsuleDistance(const Vec3& p, double radius, double half_length);

}  // namespace shapeprobe::sim
