#include "sim/mujoco/exact_distance.h"

#include <algorithm>
#include <cmath>

namespace shapeprobe::sim {
namespace {
constexpr int kBisectionIterations = 200;  // halves [0, t_hi] to below the spacing of doubles
}  // namespace

double PointTriangleDistance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  // Closest point on a triangle (Ericson, Real-Time Collision Detection, 5.1.5).
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return ap.norm();
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return bp.norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return (p - (a + d1 / (d1 - d3) * ab)).norm();
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return cp.norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return (p - (a + d2 / (d2 - d6) * ac)).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    return (p - (b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b))).norm();
  }
  const double denom = 1.0 / (va + vb + vc);
  return (p - (a + ab * (vb * denom) + ac * (vc * denom))).norm();
}

double PointEllipsoidDistance(const Vec3& p, const Vec3& axes) {
  const Vec3 e2 = axes.cwiseProduct(axes);
  const double f = p.cwiseQuotient(axes).squaredNorm() - 1.0;
  if (f <= 0.0) {
    const double g = 2.0 * p.cwiseQuotient(e2).norm();
    return g > 0.0 ? f / g : -axes.minCoeff();
  }
  // Closest point x_i = e_i^2 p_i / (e_i^2 + t) with F(t) = sum (e_i p_i / (e_i^2 + t))^2 - 1 = 0, t > 0;
  // F decreases on t >= 0, F(0) = f > 0 and F(|e . p|) <= 0.
  auto F = [&](double t) {
    double s = 0.0;
    for (int i = 0; i < 3; ++i) s += std::pow(axes[i] * p[i] / (e2[i] + t), 2);
    return s - 1.0;
  };
  double lo = 0.0, hi = axes.cwiseProduct(p).norm();
  for (int it = 0; it < kBisectionIterations && hi - lo > 0.0; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    (F(mid) > 0.0 ? lo : hi) = mid;
  }
  const double t = 0.5 * (lo + hi);
  Vec3 x;
  for (int i = 0; i < 3; ++i) x[i] = e2[i] * p[i] / (e2[i] + t);
  return (p - x).norm();
}

double PointCapsuleDistance(const Vec3& p, double radius, double half_length) {
  const Vec3 axis_point(0.0, 0.0, std::clamp(p.z(), -half_length, half_length));
  return (p - axis_point).norm() - radius;
}

}  // namespace shapeprobe::sim
