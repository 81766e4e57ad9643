// Computed torque on a plant known only through callbacks: a double integrator per joint with masses that
// differ by 10^5 (the gantry's spread) and gravity on one joint, integrated like MuJoCo's Euler.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <vector>

#include "controllers/computed_torque.h"
#include "controllers/joint_trajectory.h"

namespace shapeprobe::controllers {
namespace {

constexpr double kDt = 0.002;                    // control and integration step [s] (the gantry's timestep)
constexpr double kBandwidth = 2.0 * M_PI * 8.0;  // wn [rad/s]
constexpr double kTrackingTolerance = 2e-4;      // [m | rad] max |q_ref - q| during the move
constexpr double kSettlePosition = 1e-7;         // [m | rad]
constexpr double kSettleVelocity = 1e-6;         // [m/s | rad/s]
constexpr double kMaxSettleTime = 1.0;           // [s] after the reference stops
constexpr double kGravity = 9.81;                // [m/s^2]

struct Plant {
  Eigen::VectorXd mass;  // (n) [kg | kg m^2]
  int gravity_joint = 2;
  Eigen::MatrixXd M() const { return mass.asDiagonal(); }
  Eigen::VectorXd Bias() const {
    Eigen::VectorXd b = Eigen::VectorXd::Zero(mass.size());
    b[gravity_joint] = mass[gravity_joint] * kGravity;  // holding against gravity needs +m g
    return b;
  }
};

struct Tracked {
  double max_error = 0.0;
  double settle_time = INFINITY;
  Eigen::VectorXd q;
};

Tracked Simulate(const Plant& plant, const JointTrajectory& traj, const TrackingGains& gains,
                 const SettleCriterion& settle) {
  ComputedTorqueController controller(
      gains, [&](const Eigen::VectorXd&) { return plant.M(); },
      [&](const Eigen::VectorXd&, const Eigen::VectorXd&) { return plant.Bias(); });
  Tracked out;
  Eigen::VectorXd q = traj.vertices().front(), qd = Eigen::VectorXd::Zero(q.size());
  for (int64_t k = 0;; ++k) {
    const double t = static_cast<double>(k) * kDt;
    if (t > traj.duration() + kMaxSettleTime) break;
    const JointState ref = traj.Sample(t);
    out.max_error = std::max(out.max_error, (ref.q - q).cwiseAbs().maxCoeff());
    if (t >= traj.duration() && settle.Settled(q, qd, traj.vertices().back())) {
      out.settle_time = t - traj.duration();
      break;
    }
    const Eigen::VectorXd tau = controller.Torque(q, qd, ref);
    const Eigen::VectorXd qdd = plant.mass.cwiseInverse().asDiagonal() * (tau - plant.Bias());  // the plant
    qd += kDt * qdd;  // semi-implicit Euler, as MuJoCo
    q += kDt * qd;
  }
  out.q = q;
  return out;
}

JointLimits Limits() {
  return {(Eigen::VectorXd(5) << 0.5, 0.5, 0.5, 3.0, 3.0).finished(),
          (Eigen::VectorXd(5) << 2.0, 2.0, 2.0, 10.0, 10.0).finished()};
}

SettleCriterion Settle() {
  return {Eigen::VectorXd::Constant(5, kSettlePosition), Eigen::VectorXd::Constant(5, kSettleVelocity)};
}

TEST(ComputedTorque, DoubleIntegratorTracksAcrossTheInertiaSpread) {
  const Plant plant{(Eigen::VectorXd(5) << 40.0, 15.0, 5.0, 1e-3, 4e-4).finished()};
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::VectorXd> path;
  for (int i = 0; i < 5; ++i) {
    Eigen::VectorXd q(5);
    for (int j = 0; j < 5; ++j) q[j] = u(rng);
    path.push_back(q);
  }
  const JointTrajectory traj = TimeParameterize(path, Limits());
  const Tracked run = Simulate(plant, traj, GainsFromBandwidth(5, kBandwidth), Settle());
  EXPECT_LT(run.max_error, kTrackingTolerance);
  EXPECT_LT(run.settle_time, kMaxSettleTime);
  EXPECT_LE((run.q - path.back()).cwiseAbs().maxCoeff(), kSettlePosition);
}

TEST(ComputedTorque, PredictionBoundsTheSimulatedError) {
  // The prediction is the same loop on one joint: the full-range move of the simulation must not exceed it.
  const Plant plant{(Eigen::VectorXd(5) << 40.0, 15.0, 5.0, 1e-3, 4e-4).finished()};
  const JointLimits limits = Limits();
  const TrackingGains gains = GainsFromBandwidth(5, kBandwidth);
  const double range = 2.0;
  const JointTrajectory traj =
      TimeParameterize({Eigen::VectorXd::Constant(5, -1.0), Eigen::VectorXd::Constant(5, 1.0)}, limits);
  const Tracked run = Simulate(plant, traj, gains, Settle());
  double predicted = 0.0;
  for (int j = 0; j < 5; ++j) {
    predicted = std::max(predicted, PredictTrackingError(limits.velocity[j], limits.acceleration[j], gains.kp[j],
                                                         gains.kd[j], kDt, range));
  }
  EXPECT_GT(run.max_error, 0.0);
  EXPECT_LE(run.max_error, predicted * (1.0 + 1e-9));
}

TEST(ComputedTorque, PredictionGrowsWithTheAccelerationLimit) {
  const TrackingGains g = GainsFromBandwidth(1, kBandwidth);
  const double moderate = PredictTrackingError(3.0, 10.0, g.kp[0], g.kd[0], kDt, M_PI);
  // Velocity no longer binding, acceleration far beyond what a 2 ms loop can follow.
  const double extreme = PredictTrackingError(1e3, 1e6, g.kp[0], g.kd[0], kDt, M_PI);
  EXPECT_LT(moderate, kTrackingTolerance * 10);
  EXPECT_GT(moderate, 0.0);
  EXPECT_GT(extreme, 100 * moderate);
}

TEST(ComputedTorque, WithoutBiasCompensationGravityPullsTheColumnDown) {
  // The bias term matters: a controller fed a zero bias leaves a steady-state error g / Kp on the z joint.
  const Plant plant{(Eigen::VectorXd(5) << 40.0, 15.0, 5.0, 1e-3, 4e-4).finished()};
  const TrackingGains gains = GainsFromBandwidth(5, kBandwidth);
  ComputedTorqueController wrong(
      gains, [&](const Eigen::VectorXd&) { return plant.M(); },
      [&](const Eigen::VectorXd&, const Eigen::VectorXd&) { return Eigen::VectorXd::Zero(5).eval(); });
  Eigen::VectorXd q = Eigen::VectorXd::Zero(5), qd = Eigen::VectorXd::Zero(5);
  const JointState hold{q, qd, qd};
  for (int k = 0; k < 2000; ++k) {
    const Eigen::VectorXd qdd = plant.mass.cwiseInverse().asDiagonal() * (wrong.Torque(q, qd, hold) - plant.Bias());
    qd += kDt * qdd;
    q += kDt * qd;
  }
  EXPECT_NEAR(q[2], -kGravity / gains.kp[2], 1e-6);
}

TEST(ComputedTorque, SettleCriterionNamesTheFirstUnsettledJoint) {
  const SettleCriterion s = Settle();
  const Eigen::VectorXd target = Eigen::VectorXd::Zero(5);
  Eigen::VectorXd q = target, qd = Eigen::VectorXd::Zero(5);
  EXPECT_EQ(s.FirstUnsettled(q, qd, target), -1);
  q[3] = 2 * kSettlePosition;
  EXPECT_EQ(s.FirstUnsettled(q, qd, target), 3);
  q[3] = 0.0;
  qd[1] = 2 * kSettleVelocity;
  EXPECT_EQ(s.FirstUnsettled(q, qd, target), 1);
  q[0] = NAN;
  EXPECT_EQ(s.FirstUnsettled(q, qd, target), 0);
}

TEST(ComputedTorque, InvalidGainsNameTheField) {
  TrackingGains g = GainsFromBandwidth(5, kBandwidth);
  g.kd[2] = -1.0;
  try {
    g.Validate();
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("TrackingGains.kd[2] = -1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(GainsFromBandwidth(5, 0.0), std::invalid_argument);
  EXPECT_THROW(ComputedTorqueController(GainsFromBandwidth(5, kBandwidth), nullptr, nullptr), std::invalid_argument);
}

}  // namespace
}  // namespace shapeprobe::controllers
