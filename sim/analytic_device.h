// The exact analytic world: a probe device whose object is an ImplicitShape. Rays return the first crossing
// of S (refined to ~1e-12 relative); moves are checked against S for a point probe and for a spherical head.
//
// Neither check can be exact for an arbitrary formula; both are exact under the scale assumption that the
// scenario declares (A3 of the paper: epsilon_S <= rch(S)): along any line, f has no structure (an extra
// local minimum, a crossing) at a scale below feature_size / 4. The argument is written next to the code in
// analytic_device.cc. A violation of a move is an expected outcome (MoveReport), never an exception.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "core/probe_device.h"
#include "sim/implicit_shape.h"

namespace shapeprobe::sim {

struct AnalyticDeviceOptions {
  double max_range = 10.0;    ///< largest ray distance [m], > 0
  double head_radius = 0.0;   ///< radius of the moving head [m], >= 0; 0: a point probe
  /// Proximity guard of a head [m], >= 0: a move stops, free, where the head would come within this gap of
  /// S, and reports MoveReport::blocked (the prober turns back). 0: no guard (such a move is a contact).
  double guard = 0.0;
  /// The scale at which no crossing may be skipped [m], > 0: the scenario's epsilon_S. Rays and segments
  /// are marched with step feature_size / 8.
  double feature_size = 0.1;
  /// Optional region whose interior contains S (assumption A2: the scenario's Omega). Rays and segments are
  /// marched only where they meet it, which makes misses cheap; if f <= 0 where a line enters it (the promise
  /// is broken), that line is marched in full. Empty: march to max_range.
  std::optional<Omega> object_bound;

  /// @throws std::invalid_argument naming the field, its value and the allowed range.
  void Validate() const;
};

/// What the device has done since construction or ResetStatistics().
struct AnalyticDeviceStats {
  int64_t moves = 0;          ///< Move() calls that reached the device
  int64_t segments = 0;       ///< polyline segments executed (the one that stopped included)
  double length = 0.0;        ///< executed path length [m] (up to the stop point of a failed move)
  /// Smallest distance estimate from the laser origin to S seen along executed paths [m] (for a point probe:
  /// at each segment's point of smallest f, |f| / |grad f|, refined to the foot-point distance below half the
  /// feature size; for a head: the distance estimate at every sample its steps check, which for a shape with
  /// interval bounds is only within kHeadMeasured head radii of S (infinity when no move came that near);
  /// outside object_bound the distance to the bound stands in, a lower bound).
  double min_clearance = std::numeric_limits<double>::infinity();
  int64_t contacts = 0;       ///< moves stopped by contact with S (or by a head closer than head_radius)
  int64_t guarded_stops = 0;  ///< moves the guard stopped before a contact
  int64_t casts = 0;          ///< rays cast
  int64_t faulty_casts = 0;   ///< rays cast from inside or on S (reported as a hit at distance 0)
  int64_t head_stretches_certified = 0;  ///< stretches of a head's moves certified free by interval bounds
};

struct Scenario;
/// The options every tool uses for a scenario's analytic world: max_range the scenario's or the standoff
/// shell's diameter, the scenario's head with a guard of half its radius (issue 5), feature_size epsilon_s,
/// object_bound Omega (A2: S lies inside Omega, so rays are marched only there).
AnalyticDeviceOptions AnalyticOptionsFor(const Scenario& scenario);

class AnalyticDevice : public ProbeDevice {
 public:
  /// @pre shape != nullptr. @throws std::invalid_argument on a null shape or invalid options.
  AnalyticDevice(std::shared_ptr<const ImplicitShape> shape, const AnalyticDeviceOptions& options);

  const ImplicitShape& shape() const { return *shape_; }
  const AnalyticDeviceOptions& options() const { return options_; }
  const AnalyticDeviceStats& stats() const { return stats_; }
  void ResetStatistics() { stats_ = AnalyticDeviceStats{}; }

  /// True when the closed segment [a, b] meets the closed object (f <= 0 somewhere on it): a crossing or a
  /// touch anywhere, not only the first one. Independent of the head radius.
  bool SegmentCrossesSurface(const Vec3& a, const Vec3& b) const;

  /// Estimate of the distance from p to S, negative inside O [m]: the nearest of the foot points (see
  /// ImplicitShape::FootPoint) seeded by the gradient projection of p and by the first hits of 14 rays from
  /// p (axes and diagonals). Every foot point is on S, so |result| is an upper bound of dist(p, S); it is the
  /// distance when one seed lies in the part of S closest to p. +infinity when no seed finds S within
  /// max_range.
  double DistanceEstimate(const Vec3& p) const;

  /// Step of the marches along rays and segments [m]: feature_size / 8.
  double march_step() const { return march_step_; }

  /// Relative accuracy of reported hit distances (bracket width / (1 + distance)) [-].
  static constexpr double kHitTolerance = 1e-14;
  /// A head whose distance estimate to S is below head_radius * (1 + this) counts as touching [-].
  static constexpr double kHeadClearanceTolerance = 1e-6;
  /// A head's move is halved until a stretch is certified free or no longer than this many head radii, which
  /// the distance steps then check (HeadContact) [-].
  static constexpr double kHeadStepStretch = 2.0;
  /// Within this many head radii of S a head's moves are checked by distance steps, which measure the
  /// clearance (min_clearance); farther, by interval bounds where the shape has them (HeadContact) [-].
  static constexpr double kHeadMeasured = 2.5;

 protected:
  MoveReport DoMove(const Polyline& path, Vec3* reached) override;
  RayHit DoCast(const Vec3& origin, const Vec3& dir) override;
  double DoMaxRange() const override { return options_.max_range; }
  double DoHeadRadius() const override { return options_.head_radius; }
  /// "analytic.contacts", "analytic.min_clearance", "analytic.casts", "analytic.faulty_casts",
  /// "analytic.motion_length".
  std::vector<std::pair<std::string, double>> DoReport() const override;

 private:
  /// First crossing of {sign * f <= 0} along o + t u, t in [0, t_max]; see the .cc for the argument.
  struct Crossing {
    double t_free = 0.0;     ///< last parameter known with sign * f > 0
    double t_contact = 0.0;  ///< first parameter known with sign * f <= 0; t_contact - t_free is usually tiny
                             ///< (not always: the bracket may converge from one side)
    double distance = 0.0;   ///< the end of [t_free, t_contact] with the smaller |f|: the reported hit
  };
  std::optional<Crossing> FirstCrossing(const Vec3& o, const Vec3& u, double t_max, double sign,
                                        double* t_lowest = nullptr) const;
  /// sign * f > 0 on the piece [t0, t1] of the line o + t u, certified by ImplicitShape::Bound.
  bool KeepsSign(const Vec3& o, const Vec3& u, double t0, double t1, double sign) const;
  /// DistanceEstimate with the ray seeds limited to `range` [m] (+-infinity when nothing is found).
  double DistanceWithin(const Vec3& p, double range) const;
  /// Head check of segment [a, a + length * u]: the last safe parameter before the head comes within
  /// head_radius of S, or nullopt when the whole segment is safe. Updates min_clearance.
  std::optional<double> HeadContact(const Vec3& a, const Vec3& u, double length);

  std::shared_ptr<const ImplicitShape> shape_;
  AnalyticDeviceOptions options_;
  std::vector<std::pair<double, double>> head_stretches_;  // HeadContact's stretches left (storage reused)
  double march_step_ = 0.0;
  AnalyticDeviceStats stats_;
};

}  // namespace shapeprobe::sim
