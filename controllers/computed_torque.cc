#include "controllers/computed_torque.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <stdexcept>
#include <string>

namespace shapeprobe::controllers {
namespace {

void CheckPositive(const Eigen::VectorXd& v, const char* type, const char* field, const char* unit) {
  for (int j = 0; j < v.size(); ++j) {
    if (!(v[j] > 0.0) || !std::isfinite(v[j])) {
      std::ostringstream msg;
      msg << type << "." << field << "[" << j << "] = " << v[j] << " (allowed: > 0 " << unit << ", finite)";
      throw std::invalid_argument(msg.str());
    }
  }
}

// Settling after the reference stops, in the prediction: this many closed-loop time constants 1 / wn.
constexpr double kPredictionSettleTimeConstants = 10.0;

}  // namespace

void TrackingGains::Validate() const {
  if (kp.size() == 0 || kp.size() != kd.size()) {
    throw std::invalid_argument("TrackingGains: " + std::to_string(kp.size()) + " kp and " + std::to_string(kd.size()) +
                                " kd values (allowed: the same number, at least one)");
  }
  CheckPositive(kp, "TrackingGains", "kp", "[1/s^2]");
  CheckPositive(kd, "TrackingGains", "kd", "[1/s]");
}

TrackingGains GainsFromBandwidth(int n, double wn, double zeta) {
  if (n < 1) throw std::invalid_argument("GainsFromBandwidth: n = " + std::to_string(n) + " (allowed: >= 1)");
  if (!(wn > 0.0) || !std::isfinite(wn)) {
    throw std::invalid_argument("GainsFromBandwidth: wn = " + std::to_string(wn) + " (allowed: > 0 [rad/s])");
  }
  if (!(zeta > 0.0) || !std::isfinite(zeta)) {
    throw std::invalid_argument("GainsFromBandwidth: zeta = " + std::to_string(zeta) + " (allowed: > 0)");
  }
  return {Eigen::VectorXd::Constant(n, wn * wn), Eigen::VectorXd::Constant(n, 2.0 * zeta * wn)};
}

ComputedTorqueController::ComputedTorqueController(TrackingGains gains, MassMatrixFn mass, BiasFn bias)
    : gains_(std::move(gains)), mass_(std::move(mass)), bias_(std::move(bias)) {
  gains_.Validate();
  if (!mass_ || !bias_) throw std::invalid_argument("ComputedTorqueController: empty mass or bias callback");
}

Eigen::VectorXd ComputedTorqueController::Torque(const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                                 const JointState& ref) const {
  const int n = gains_.size();
  if (q.size() != n || qd.size() != n || ref.q.size() != n || ref.qd.size() != n || ref.qdd.size() != n) {
    throw std::invalid_argument("ComputedTorqueController::Torque: state or reference size differs from the " +
                                std::to_string(n) + " joints of the gains");
  }
  const Eigen::VectorXd a =
      ref.qdd + gains_.kp.cwiseProduct(ref.q - q) + gains_.kd.cwiseProduct(ref.qd - qd);
  const Eigen::MatrixXd M = mass_(q);
  const Eigen::VectorXd bias = bias_(q, qd);
  if (M.rows() != n || M.cols() != n || bias.size() != n) {
    throw std::invalid_argument("ComputedTorqueController: the mass or bias callback returned the wrong size");
  }
  return M * a + bias;
}

void SettleCriterion::Validate() const {
  if (position.size() == 0 || position.size() != velocity.size()) {
    throw std::invalid_argument("SettleCriterion: " + std::to_string(position.size()) + " position and " +
                                std::to_string(velocity.size()) +
                                " velocity tolerances (allowed: the same number, at least one)");
  }
  CheckPositive(position, "SettleCriterion", "position", "[m | rad]");
  CheckPositive(velocity, "SettleCriterion", "velocity", "[m/s | rad/s]");
}

int SettleCriterion::FirstUnsettled(const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                    const Eigen::VectorXd& target) const {
  for (int j = 0; j < position.size(); ++j) {
    if (!(std::abs(q[j] - target[j]) <= position[j]) || !(std::abs(qd[j]) <= velocity[j])) return j;
  }
  return -1;
}

double PredictTrackingError(double velocity, double acceleration, double kp, double kd, double dt, double range) {
  for (double v : {velocity, acceleration, kp, kd, dt, range}) {
    if (!(v > 0.0) || !std::isfinite(v)) {
      throw std::invalid_argument("PredictTrackingError: every argument must be > 0 and finite, got " +
                                  std::to_string(v));
    }
  }
  JointLimits limits{Eigen::VectorXd::Constant(1, velocity), Eigen::VectorXd::Constant(1, acceleration)};
  // Length at which 15/8 d / v == sqrt(10/sqrt(3) d / a): shorter moves are acceleration-bound.
  const double both = kMinimumJerkPeakAcceleration * velocity * velocity /
                      (kMinimumJerkPeakVelocity * kMinimumJerkPeakVelocity * acceleration);
  const double settle = kPredictionSettleTimeConstants / std::sqrt(kp);
  double worst = 0.0;
  for (double length : {range, std::min(both, range), 0.1 * std::min(both, range), 0.01 * range}) {
    const JointTrajectory traj =
        TimeParameterize({Eigen::VectorXd::Zero(1), Eigen::VectorXd::Constant(1, length)}, limits);
    double q = 0.0, qd = 0.0;
    const double end = traj.duration() + settle;
    for (int64_t k = 0; static_cast<double>(k) * dt < end; ++k) {
      const JointState ref = traj.Sample(static_cast<double>(k) * dt);
      worst = std::max(worst, std::abs(ref.q[0] - q));
      const double qdd = ref.qdd[0] + kp * (ref.q[0] - q) + kd * (ref.qd[0] - qd);
      qd += dt * qdd;
      q += dt * qd;
      if (!std::isfinite(q)) return INFINITY;
    }
  }
  return worst;
}

}  // namespace shapeprobe::controllers
