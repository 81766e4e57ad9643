#include "core/geometry.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace shapeprobe {

bool Omega::Contains(const Vec3& p) const { return SignedDistance(p) <= 0.0; }

double Omega::SignedDistance(const Vec3& p) const {
  if (kind == Kind::kBall) return (p - center).norm() - radius;
  const Vec3 q = (p - center).cwiseAbs() - half_extent;
  const double outside = q.cwiseMax(0.0).norm();
  const double inside = std::min(q.maxCoeff(), 0.0);
  return outside + inside;
}

bool Omega::ClipLine(const Vec3& o, const Vec3& d, double* t_in, double* t_out) const {
  if (kind == Kind::kBall) {
    // |o + t d - c|^2 = r^2
    const Vec3 oc = o - center;
    const double a = d.squaredNorm();
    if (a == 0.0) return false;
    const double b = oc.dot(d);
    const double c = oc.squaredNorm() - radius * radius;
    // b^2 - a c from the line's offset to the centre: for an origin far away (a far circumcentre), b^2 and
    // a c nearly cancel and the root lost ~1e-8 m at 1.4e4 m (an edge's entry point off Omega's boundary).
    const Vec3 offset = oc - (b / a) * d;
    const double disc = a * (radius * radius - offset.squaredNorm());
    if (disc <= 0.0) return false;
    const double s = std::sqrt(disc);
    // Numerically stable roots.
    const double q = b >= 0 ? -(b + s) : -(b - s);
    double t0 = q / a;
    double t1 = q != 0.0 ? c / q : -t0;
    if (t0 > t1) std::swap(t0, t1);
    *t_in = t0;
    *t_out = t1;
    return t1 > t0;
  }
  double lo = -HUGE_VAL, hi = HUGE_VAL;
  for (int k = 0; k < 3; ++k) {
    const double mn = center[k] - half_extent[k];
    const double mx = center[k] + half_extent[k];
    if (d[k] == 0.0) {
      if (o[k] < mn || o[k] > mx) return false;
      continue;
    }
    double a = (mn - o[k]) / d[k];
    double b = (mx - o[k]) / d[k];
    if (a > b) std::swap(a, b);
    lo = std::max(lo, a);
    hi = std::min(hi, b);
  }
  *t_in = lo;
  *t_out = hi;
  return hi > lo;
}

double Omega::CircumRadius() const { return kind == Kind::kBall ? radius : half_extent.norm(); }

Omega Omega::Inflated(double margin) const {
  Omega out = *this;
  if (kind == Kind::kBall) {
    out.radius += margin;
  } else {
    out.half_extent.array() += margin;
  }
  return out;
}

Vec3 Omega::BoundaryPoint(const Vec3& dir) const {
  double t_in = 0, t_out = 0;
  const bool ok = ClipLine(center, dir, &t_in, &t_out);
  if (!ok) throw std::invalid_argument("Omega::BoundaryPoint: zero direction");
  return center + t_out * dir;
}

std::string Omega::Describe() const {
  std::ostringstream out;
  out.precision(6);
  if (kind == Kind::kBall) {
    out << "ball(center=(" << center.x() << "," << center.y() << "," << center.z() << "), radius=" << radius
        << ")";
  } else {
    const Vec3 lo = center - half_extent, hi = center + half_extent;
    out << "box(min=(" << lo.x() << "," << lo.y() << "," << lo.z() << "), max=(" << hi.x() << "," << hi.y()
        << "," << hi.z() << "))";
  }
  return out.str();
}

namespace {

// Unit vector orthogonal to u (|u| = 1), chosen deterministically.
Vec3 AnyOrthogonal(const Vec3& u) {
  const Vec3 axis = std::abs(u.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  return u.cross(axis).normalized();
}

}  // namespace

Polyline ShellPath(const Omega& omega, double standoff, const Vec3& a, const Vec3& b, double max_step) {
  if (!(standoff > 0.0) || !(max_step > 0.0)) {
    throw std::invalid_argument("ShellPath: standoff and max_step must be > 0");
  }
  const Omega shell = omega.Inflated(standoff);
  Polyline path{a};
  const Vec3 ua = (a - omega.center).normalized();
  const Vec3 ub = (b - omega.center).normalized();
  const double cos_angle = std::clamp(ua.dot(ub), -1.0, 1.0);
  const double angle = std::acos(cos_angle);
  // Chords between consecutive shell points must stay outside Omega: on a ball of radius R+s a chord of
  // angle step da dips by (R+s)(1-cos(da/2)); keep it under s/2. On a box keep the chord under s/2 too.
  const double r_shell = shell.CircumRadius();
  const double max_da_sagitta = 2.0 * std::acos(std::max(0.0, 1.0 - 0.5 * standoff / r_shell));
  const double max_da_step = max_step / r_shell;
  const double max_da_box = 0.5 * standoff / r_shell;
  double da = std::min(max_da_sagitta, max_da_step);
  if (omega.kind == Omega::Kind::kBox) da = std::min(da, max_da_box);
  const int steps = std::max(1, static_cast<int>(std::ceil(angle / da)));
  // Rotation plane: ua and the component of ub orthogonal to it (or any orthogonal for antipodes).
  Vec3 w = ub - cos_angle * ua;
  w = w.norm() > 1e-12 ? w.normalized() : AnyOrthogonal(ua);
  auto on_shell = [&](const Vec3& u) { return shell.BoundaryPoint(u); };
  auto push = [&](const Vec3& p) {
    if ((p - path.back()).norm() > 0.0) path.push_back(p);
  };
  // A straight segment that does not enter Omega's interior is free and shortest.
  double t_in = 0, t_out = 0;
  constexpr double kTouch = 1e-9;  // a segment that only grazes the boundary of Omega is outside it
  if (!omega.ClipLine(a, b - a, &t_in, &t_out) || t_out <= kTouch || t_in >= 1.0 - kTouch) {
    push(b);
    return path;
  }
  // Radially out (or in) from a to the shell, along the shell, radially to b.
  push(on_shell(ua));
  if (angle > 0.0) {
    for (int k = 1; k <= steps; ++k) {
      const double t = angle * k / steps;
      push(on_shell(std::cos(t) * ua + std::sin(t) * w));
    }
  }
  push(b);
  return path;
}

std::vector<Vec3> FibonacciDirections(int n) {
  std::vector<Vec3> dirs;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = n == 1 ? 1.0 : 1.0 - 2.0 * (i + 0.5) / n;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    dirs.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
  return dirs;
}

double PathLength(std::span<const Vec3> path) {
  double length = 0.0;
  for (size_t k = 1; k < path.size(); ++k) length += (path[k] - path[k - 1]).norm();
  return length;
}

Polyline ExecutedPrefix(const Polyline& path, const Vec3& reached) {
  size_t best = 0;
  double best_distance = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i + 1 < path.size(); ++i) {
    const Vec3 ab = path[i + 1] - path[i];
    const double len2 = ab.squaredNorm();
    const double t = len2 > 0.0 ? std::clamp((reached - path[i]).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const double d = (path[i] + t * ab - reached).norm();
    if (d < best_distance) {
      best_distance = d;
      best = i;
    }
  }
  Polyline prefix(path.begin(), path.begin() + static_cast<std::ptrdiff_t>(best + 1));
  if (prefix.back() != reached) prefix.push_back(reached);
  return prefix;
}

}  // namespace shapeprobe
