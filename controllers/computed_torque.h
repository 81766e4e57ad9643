// Tracking a joint trajectory with computed torque, and the settle test before a measurement (issue 6).
//
//   tau = M(q) (qdd_ref + Kp (q_ref - q) + Kd (qd_ref - qd)) + bias(q, qd)
// With the model's own M and bias (Coriolis, centrifugal, gravity), the closed loop of every joint is the
// linear error dynamics e'' + Kd e' + Kp e = 0, whatever its inertia: this is what makes one bandwidth work
// across the 10^5 spread between the gantry's carriages and its tilt head (shared/notes/mujoco-2.2.2.md,
// "Dynamics"). Gains are per joint; GainsFromBandwidth gives Kp = wn^2, Kd = 2 zeta wn.
// M and bias come from callbacks, so the controller runs against any plant (tests: a double integrator).
// Tracking error in discrete time: PredictTrackingError simulates a joint's nominal closed loop (semi-implicit
// Euler at the control step, as MuJoCo's Euler integrator) on minimum-jerk moves at the joint's limits, so
// limits the controller cannot follow are refused before anything moves.
#pragma once

#include <functional>

#include <Eigen/Core>

#include "controllers/joint_trajectory.h"

namespace shapeprobe::controllers {

/// Per-joint PD gains of the error dynamics (independent of inertia).
struct TrackingGains {
  Eigen::VectorXd kp;  ///< (n) [1/s^2], > 0
  Eigen::VectorXd kd;  ///< (n) [1/s], > 0
  int size() const { return static_cast<int>(kp.size()); }
  /// @throws std::invalid_argument naming the field, the joint index and the allowed range.
  void Validate() const;
};

/// Kp = wn^2, Kd = 2 zeta wn on all n joints. @pre wn > 0 [rad/s], zeta > 0.
TrackingGains GainsFromBandwidth(int n, double wn, double zeta = 1.0);

/// Joint-space mass matrix (n x n) and bias forces (n) at the plant's state.
using MassMatrixFn = std::function<Eigen::MatrixXd(const Eigen::VectorXd& q)>;
using BiasFn = std::function<Eigen::VectorXd(const Eigen::VectorXd& q, const Eigen::VectorXd& qd)>;

class ComputedTorqueController {
 public:
  /// @throws std::invalid_argument on invalid gains or empty callbacks.
  ComputedTorqueController(TrackingGains gains, MassMatrixFn mass, BiasFn bias);
  /// Joint torques / forces [N m | N] at state (q, qd) following `ref`. @pre sizes match the gains.
  Eigen::VectorXd Torque(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const JointState& ref) const;
  const TrackingGains& gains() const { return gains_; }

 private:
  TrackingGains gains_;
  MassMatrixFn mass_;
  BiasFn bias_;
};

/// At rest at the target: every joint within its position tolerance of the target and below its velocity
/// tolerance. Units per joint as the joint: [m], [m/s] or [rad], [rad/s].
struct SettleCriterion {
  Eigen::VectorXd position;  ///< (n) > 0
  Eigen::VectorXd velocity;  ///< (n) > 0
  /// @throws std::invalid_argument naming the field, the joint index and the allowed range.
  void Validate() const;
  /// Index of the first joint that is not settled, -1 when all are.
  int FirstUnsettled(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const Eigen::VectorXd& target) const;
  bool Settled(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const Eigen::VectorXd& target) const {
    return FirstUnsettled(q, qd, target) < 0;
  }
};

/// Largest |q_ref - q| [m | rad] of one joint under its nominal closed loop (a double integrator, the
/// computed torque law, semi-implicit Euler at step `dt` [s]) over rest-to-rest minimum-jerk moves at its
/// limits: the whole `range` [m | rad], the length at which both limits bind, and shorter ones.
/// @pre velocity, acceleration, kp, kd, dt, range > 0.
double PredictTrackingError(double velocity, double acceleration, double kp, double kd, double dt, double range);

}  // namespace shapeprobe::controllers
