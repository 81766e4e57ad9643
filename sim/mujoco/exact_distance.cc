#include "sim/mujoco/exact_distance.h"

#include <algorithm>
#include <cmath>

namespace shapeprobe::sim {
namespace {
constexpr int kBisectionIterations = 200;  // halves [0, t_hi] to below the spacing of doubles
}  // namespace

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
