// Small geometric types shared by the core and the worlds: points, the region Omega of assumption A2,
// and the standoff shell the device travels on outside Omega.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <span>
#include <string>
#include <vector>

namespace shapeprobe {

using Vec3 = Eigen::Vector3d;
using Polyline = std::vector<Vec3>;

/// Omega of assumption A2: a closed convex compact region (ball or axis-aligned box) whose interior contains
/// the surface S. Everything outside Omega is free space.
struct Omega {
  enum class Kind { kBall, kBox };
  Kind kind = Kind::kBall;
  Vec3 center = Vec3::Zero();       ///< ball centre or box centre [m]
  double radius = 1.0;              ///< ball radius [m], kBall only
  Vec3 half_extent = Vec3::Ones();  ///< box half sizes [m], kBox only

  /// True when p is in the closed region.
  bool Contains(const Vec3& p) const;
  /// Distance from p to Omega's boundary, negative inside [m].
  double SignedDistance(const Vec3& p) const;
  /// Parameter interval [*t_in, *t_out] of the line o + t*d (d need not be unit) inside Omega.
  /// @returns false when the line misses Omega (or only touches it).
  bool ClipLine(const Vec3& o, const Vec3& d, double* t_in, double* t_out) const;
  /// Radius of the smallest ball centred at `center` that contains Omega [m].
  double CircumRadius() const;
  /// Omega grown by `margin` [m] on every side (same kind).
  Omega Inflated(double margin) const;
  /// The point where the ray from `center` along `dir` (non-zero) leaves Omega.
  Vec3 BoundaryPoint(const Vec3& dir) const;
  /// "ball(c=(0,0,0), r=2)" and the like, for messages.
  std::string Describe() const;
};

/// A free path between two points a and b that lie outside the interior of `omega`: radially out from
/// omega.center to the standoff shell (the boundary of omega inflated by `standoff`), along the central
/// projection of the great-circle arc onto the shell, radially in to b. Every point of the path is outside
/// the interior of omega (convexity: moving away from the centre never re-enters a convex set).
/// Consecutive polyline points are at most `max_step` apart on the shell [m].
/// @pre standoff > 0, max_step > 0, a and b not in omega's interior.
Polyline ShellPath(const Omega& omega, double standoff, const Vec3& a, const Vec3& b, double max_step);

/// `n` >= 1 unit directions spread evenly over the sphere (a Fibonacci spiral), the same on every call.
std::vector<Vec3> FibonacciDirections(int n);

/// Length of a polyline [m].
double PathLength(std::span<const Vec3> path);

/// The part of `path` executed by a move that stopped at `reached`: the vertices before the segment nearest
/// to `reached`, then `reached`. @pre path.size() >= 2.
Polyline ExecutedPrefix(const Polyline& path, const Vec3& reached);

}  // namespace shapeprobe
