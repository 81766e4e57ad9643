// Time parameterisation of joint-space polylines under per-joint velocity and acceleration limits (issue 6).
//
// Every segment of the polyline is a rest-to-rest minimum-jerk move (Flash and Hogan 1985, "The coordination
// of arm movements", J. Neurosci. 5(7)): q(t) = q0 + s(t/T) (q1 - q0), s(u) = 10u^3 - 15u^4 + 6u^5, with all
// joints on the same s, so the joint-space path is exactly the straight segment (and, for the gantry's linear
// x, y, z joints, the Cartesian segment the core planned: no corner is ever cut). Velocity and acceleration
// are zero at every vertex; position, velocity and acceleration are continuous, jerk is bounded. The peaks
// are |qd| = 15/8 |dq| / T (at u = 1/2) and |qdd| = 10 / sqrt(3) |dq| / T^2 (at u = 1/2 -+ sqrt(3)/6); the
// duration of a segment is the smallest T for which no joint exceeds its limits:
//   T = max_j max(15/8 |dq_j| / v_j, sqrt(10 / sqrt(3) |dq_j| / a_j)).
// Stopping at every vertex buys exact path following and a reference that a discrete-time tracking controller
// follows smoothly (no acceleration steps), at the cost of robot time on polylines of many short segments.
// TimeParameterizeBlended cuts that cost by superposing the segments (the superposition of submovements of
// Flash and Hogan's model): segment i + 1 starts before segment i ends, so the motion passes near a vertex
// without stopping. q(t) = q0 + sum_i s((t - start_i) / T_i) (q_{i+1} - q_i): still C2 and jerk-bounded, each
// segment keeps its own duration, and the overlap of each corner is the largest of a halving sequence (from
// half the shorter segment) for which the sampled reference stays within the limits and within a stated
// distance of the polyline (checked on the corner's window, which no other corner's window meets).
// Controllers know joints, limits and time only: nothing here knows the core or MuJoCo.
#pragma once

#include <vector>

#include <Eigen/Core>

namespace shapeprobe::controllers {

/// Per-joint limits. Units per joint: [m/s], [m/s^2] for prismatic joints, [rad/s], [rad/s^2] for hinges.
struct JointLimits {
  Eigen::VectorXd velocity;      ///< (n) > 0, finite
  Eigen::VectorXd acceleration;  ///< (n) > 0, finite
  int size() const { return static_cast<int>(velocity.size()); }
  /// @throws std::invalid_argument naming the field, the joint index and the allowed range.
  void Validate() const;
};

/// Peak of |s'| T and |s''| T^2 of the minimum-jerk profile s(u).
inline constexpr double kMinimumJerkPeakVelocity = 1.875;                    // 15/8
inline constexpr double kMinimumJerkPeakAcceleration = 5.773502691896258;    // 10/sqrt(3)

/// Reference state of all joints at one time.
struct JointState {
  Eigen::VectorXd q;    ///< position (n) [m | rad]
  Eigen::VectorXd qd;   ///< velocity (n) [m/s | rad/s]
  Eigen::VectorXd qdd;  ///< acceleration (n) [m/s^2 | rad/s^2]
};

/// A piecewise minimum-jerk trajectory through vertices: segment i runs from starts()[i] to times()[i + 1]
/// (at rest at every vertex when each segment starts as the previous one ends).
/// Invariants: vertices().size() == times().size() >= 1 == starts().size() + 1 (starts empty for one vertex);
/// times() non-decreasing, times()[0] == 0; starts() non-decreasing, times()[i] - (times()[i + 1] - starts()[i])
/// / 2 <= starts()[i] <= times()[i + 1] (a segment overlaps its neighbours by at most half of itself, so at most
/// two run at once); Sample(t).q == vertices().back() exactly for t >= duration(), == vertices().front() for
/// t <= 0.
class JointTrajectory {
 public:
  JointTrajectory() = default;
  /// @pre vertices non-empty, all of one size; times non-decreasing from 0, one per vertex. Rest at each vertex.
  JointTrajectory(std::vector<Eigen::VectorXd> vertices, std::vector<double> times);
  /// Segment i starts at starts[i] and ends at times[i + 1]. @pre the invariants above.
  JointTrajectory(std::vector<Eigen::VectorXd> vertices, std::vector<double> times, std::vector<double> starts);

  const std::vector<Eigen::VectorXd>& vertices() const { return vertices_; }
  /// Arrival time at each vertex [s] (the end of the segment that reaches it).
  const std::vector<double>& times() const { return times_; }
  /// Start time of each segment [s].
  const std::vector<double>& starts() const { return starts_; }
  double duration() const { return times_.empty() ? 0.0 : times_.back(); }
  int dof() const { return vertices_.empty() ? 0 : static_cast<int>(vertices_.front().size()); }
  /// Segment i (from vertex i to i+1) that time t [s] falls in (clamped to [0, segments - 1]); 0 for one vertex.
  int SegmentAt(double t) const;
  JointState Sample(double t) const;
  /// Aborts with context when an invariant is broken.
  void CheckInvariants() const;

 private:
  std::vector<Eigen::VectorXd> vertices_;
  std::vector<double> times_;
  std::vector<double> starts_;
};

/// Minimum-jerk time parameterisation of `path` (vertices in joint space) under `limits`.
/// @pre path non-empty, every vertex finite and of size limits.size().
/// @throws std::invalid_argument on invalid limits or a vertex of the wrong size / not finite.
JointTrajectory TimeParameterize(const std::vector<Eigen::VectorXd>& path, const JointLimits& limits);

/// TimeParameterize, then each corner blended (see the header comment) as long as the reference sampled every
/// `check_step` [s] stays within `limits` and within `max_deviation` of the polyline (Euclidean distance in
/// joint space [joint units: m for the gantry's x, y, z]). max_deviation = 0 gives TimeParameterize's result.
/// @pre as TimeParameterize; max_deviation >= 0, check_step > 0.
JointTrajectory TimeParameterizeBlended(const std::vector<Eigen::VectorXd>& path, const JointLimits& limits,
                                        double max_deviation, double check_step);

/// The head re-orientation before a probe: one rest-to-rest segment from `from` to `to` (only the joints that
/// differ move). Same preconditions as TimeParameterize.
JointTrajectory Reorientation(const Eigen::VectorXd& from, const Eigen::VectorXd& to, const JointLimits& limits);

}  // namespace shapeprobe::controllers
