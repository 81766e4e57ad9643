// An implicit surface S = {f = 0} (f < 0 inside the object O, f > 0 outside) compiled from a ShapeSpec:
// the formulas of its leaves are parsed once by muparser into bytecode, the tree (union = min,
// intersection = max, smooth union = -k log sum exp(-f_i / k)) is evaluated in C++.
//
// The analytic world (sim/analytic_device.h) and the test helpers (tests/support/surface_sampling.h) are its
// users; they need millions of evaluations, so Value() is allocation-free and binds x, y, z by pointer.
// Not thread-safe: an instance owns mutable evaluators (one thread per instance; Compile() another one).
#pragma once

#include <cstdint>
#include <memory>

#include "core/geometry.h"
#include "sim/shape_spec.h"

namespace shapeprobe::sim {

class ImplicitShape {
 public:
  /// Compiles `spec` (recursively). Parameters become muparser constants; the variables are x, y, z [m].
  /// @throws std::invalid_argument whose message starts with the node's `where` ("file:line:col") and says
  ///         what is wrong: muparser's message (unknown variable, syntax error, ...) with the expression, a
  ///         parameter named x, y or z or defined twice, a non-finite parameter, k <= 0 for a smooth union,
  ///         a combination without children, or a leaf with children.
  /// `own_bytecode` false: muparser evaluates every formula (the reference for benchmarks and tests).
  static std::shared_ptr<const ImplicitShape> Compile(const ShapeSpec& spec, bool own_bytecode = true);

  ImplicitShape(const ImplicitShape&) = delete;
  ImplicitShape& operator=(const ImplicitShape&) = delete;
  ~ImplicitShape();

  /// f(p): < 0 inside, 0 on S, > 0 outside. Not a distance in general (e.g. the quartic torus).
  double Value(const Vec3& p) const;

  /// out[i] = Value(p[i]) for i < n, bitwise, kBatch points at a time: each formula token is dispatched once
  /// for all of them (the analytic device's marches along rays and moves; `shapeprobe_bench --formulas`: the
  /// chair's formula ~6x faster per point than muparser, the torus's ~3x).
  void Values(const Vec3* p, int n, double* out) const;
  static constexpr int kBatch = 16;

  /// True when every formula runs from its own copy of muparser's bytecode (Values' fast path; a formula
  /// with if-then-else, assignments or string functions is evaluated by muparser, point by point).
  bool RunsOwnBytecode() const;

  /// An enclosure [*lo, *hi] of every value Value() gives in the box [box_lo, box_hi] (interval arithmetic on
  /// the formulas' bytecode, widened beyond rounding), for certifying that f keeps its sign there. False when
  /// a formula is not bounded (functions but sqrt, comparisons, non-integer powers, muparser's own) or a
  /// square root's argument may be negative in the box.
  bool Bound(const Vec3& box_lo, const Vec3& box_hi, double* lo, double* hi) const;
  /// Whether Bound can bound the formulas at all (decided at compile time): false means it refuses every box.
  bool Boundable() const;

  /// grad f(p) by fourth-order central differences with step kGradientStep * (1 + |p|_inf) [m] (about the
  /// fifth root of the machine epsilon, which balances truncation and rounding for unit-sized shapes; exact
  /// to rounding for polynomials of degree <= 4): 12 evaluations of f.
  Vec3 Gradient(const Vec3& p) const;

  /// Newton steps along the gradient, x <- x - f(x) grad f(x) / |grad f(x)|^2, from `start` until the step
  /// is below kSurfaceTolerance * (1 + |x|). The result is a point of S near `start`, not the closest one.
  /// @returns false (and leaves *on_surface unchanged) when the gradient vanishes, the iteration does not
  ///          converge in `max_iterations`, or it produces a non-finite value.
  bool ProjectToSurface(const Vec3& start, Vec3* on_surface, int max_iterations = 60) const;

  /// A locally closest point of S to `p` (a foot point: p - q parallel to the normal at q), found from the
  /// projection of `seed` by alternating tangential moves towards p and re-projections. It is the closest
  /// point of S when p is nearer to S than the reach and the seed is in the right part of S.
  /// @returns false when no point of S was found; otherwise *foot is on S (even when the foot-point
  ///          iteration stopped before convergence, so |p - *foot| is always an upper bound of dist(p, S)).
  bool FootPoint(const Vec3& p, const Vec3& seed, Vec3* foot) const;

  /// Number of calls to Value() since construction (Gradient counts 12), for cost measurements.
  uint64_t evaluations() const { return evaluations_; }

  static constexpr double kGradientStep = 1e-3;        ///< relative step of Gradient() [-]
  static constexpr double kNewtonStep = 6e-6;          ///< relative step of the Newton gradient [-]
  static constexpr double kSurfaceTolerance = 1e-13;   ///< relative Newton step at convergence [-]
  static constexpr double kFootTolerance = 1e-10;      ///< relative tangential residual of a foot point [-]

 private:
  struct Impl;
  explicit ImplicitShape(std::unique_ptr<Impl> impl);
  /// Second-order central differences (6 evaluations), for the Newton steps of ProjectToSurface.
  Vec3 NewtonGradient(const Vec3& p) const;

  std::unique_ptr<Impl> impl_;
  mutable uint64_t evaluations_ = 0;
};

}  // namespace shapeprobe::sim
