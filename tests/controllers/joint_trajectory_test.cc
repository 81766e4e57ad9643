// Minimum-jerk time parameterisation: limits honoured, endpoints and vertices exact, the path followed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "controllers/joint_trajectory.h"

namespace shapeprobe::controllers {
namespace {

constexpr double kLimitSlack = 1e-9;      // relative slack on sampled peaks vs limits [-]
constexpr double kBindingFraction = 0.99; // the binding limit is reached to this fraction on a fine sampling [-]
constexpr double kSampleStep = 1e-4;      // [s]
constexpr double kPathTolerance = 1e-12;  // distance of a sample from its segment's line [joint units]

JointLimits GantryLimits() {
  JointLimits l;
  l.velocity = (Eigen::VectorXd(5) << 0.5, 0.4, 0.3, 2.0, 3.0).finished();
  l.acceleration = (Eigen::VectorXd(5) << 1.0, 2.0, 0.5, 8.0, 20.0).finished();
  return l;
}

std::vector<Eigen::VectorXd> RandomPath(int vertices, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::VectorXd> path;
  for (int i = 0; i < vertices; ++i) {
    Eigen::VectorXd q(5);
    for (int j = 0; j < 5; ++j) q[j] = u(rng);
    path.push_back(q);
  }
  return path;
}

TEST(JointTrajectory, LimitsHonouredAndOneLimitBindsPerSegment) {
  std::mt19937 rng(7);
  const JointLimits limits = GantryLimits();
  const JointTrajectory traj = TimeParameterize(RandomPath(6, rng), limits);
  traj.CheckInvariants();
  for (size_t i = 0; i + 1 < traj.vertices().size(); ++i) {
    double binding = 0.0;  // largest peak / limit ratio on this segment
    for (double t = traj.times()[i]; t <= traj.times()[i + 1]; t += kSampleStep) {
      const JointState s = traj.Sample(t);
      for (int j = 0; j < 5; ++j) {
        ASSERT_LE(std::abs(s.qd[j]), limits.velocity[j] * (1.0 + kLimitSlack)) << "joint " << j << " t " << t;
        ASSERT_LE(std::abs(s.qdd[j]), limits.acceleration[j] * (1.0 + kLimitSlack)) << "joint " << j << " t " << t;
        binding = std::max({binding, std::abs(s.qd[j]) / limits.velocity[j],
                            std::abs(s.qdd[j]) / limits.acceleration[j]});
      }
    }
    EXPECT_GT(binding, kBindingFraction) << "segment " << i << " is slower than its limits require";
  }
}

TEST(JointTrajectory, EndpointsAndVerticesExactAtRest) {
  std::mt19937 rng(11);
  const std::vector<Eigen::VectorXd> path = RandomPath(5, rng);
  const JointTrajectory traj = TimeParameterize(path, GantryLimits());
  EXPECT_EQ(traj.Sample(0.0).q, path.front());
  EXPECT_EQ(traj.Sample(traj.duration()).q, path.back());
  EXPECT_EQ(traj.Sample(traj.duration() + 1.0).q, path.back());
  for (size_t i = 0; i < path.size(); ++i) {
    const JointState s = traj.Sample(traj.times()[i]);
    EXPECT_EQ(s.q, path[i]) << "vertex " << i;
    EXPECT_EQ(s.qd.norm(), 0.0) << "vertex " << i;
    EXPECT_EQ(s.qdd.norm(), 0.0) << "vertex " << i;
  }
}

TEST(JointTrajectory, SamplesStayOnTheStraightSegments) {
  std::mt19937 rng(3);
  const std::vector<Eigen::VectorXd> path = RandomPath(4, rng);
  const JointTrajectory traj = TimeParameterize(path, GantryLimits());
  for (double t = 0.0; t < traj.duration(); t += 10 * kSampleStep) {
    const int i = traj.SegmentAt(t);
    const Eigen::VectorXd d = path[i + 1] - path[i];
    const Eigen::VectorXd r = traj.Sample(t).q - path[i];
    const double along = r.dot(d) / d.squaredNorm();
    EXPECT_GE(along, -kPathTolerance);
    EXPECT_LE(along, 1.0 + kPathTolerance);
    EXPECT_LE((r - along * d).norm(), kPathTolerance) << "t " << t;
  }
}

TEST(JointTrajectory, DurationFollowsTheClosedForm) {
  JointLimits limits{Eigen::VectorXd::Constant(1, 2.0), Eigen::VectorXd::Constant(1, 4.0)};
  // Long move: velocity-bound, T = 15/8 d / v.
  const JointTrajectory a = TimeParameterize({Eigen::VectorXd::Zero(1), Eigen::VectorXd::Constant(1, 10.0)}, limits);
  EXPECT_DOUBLE_EQ(a.duration(), kMinimumJerkPeakVelocity * 10.0 / 2.0);
  // Short move: acceleration-bound, T = sqrt(10/sqrt(3) d / a).
  const JointTrajectory b = TimeParameterize({Eigen::VectorXd::Zero(1), Eigen::VectorXd::Constant(1, 0.01)}, limits);
  EXPECT_DOUBLE_EQ(b.duration(), std::sqrt(kMinimumJerkPeakAcceleration * 0.01 / 4.0));
  // Zero-length segment: no time, at rest.
  const JointTrajectory c = TimeParameterize({Eigen::VectorXd::Ones(1), Eigen::VectorXd::Ones(1)}, limits);
  EXPECT_EQ(c.duration(), 0.0);
  EXPECT_EQ(c.Sample(0.5).q, Eigen::VectorXd::Ones(1));
}

TEST(JointTrajectory, ReorientationMovesOnlyTheJointsThatDiffer) {
  const Eigen::VectorXd from = (Eigen::VectorXd(5) << 0.1, 0.2, 0.3, 0.0, 0.0).finished();
  Eigen::VectorXd to = from;
  to[3] = 2.5;
  to[4] = -1.0;
  const JointLimits limits = GantryLimits();
  const JointTrajectory traj = Reorientation(from, to, limits);
  EXPECT_DOUBLE_EQ(traj.duration(), std::max({kMinimumJerkPeakVelocity * 2.5 / 2.0,
                                              std::sqrt(kMinimumJerkPeakAcceleration * 2.5 / 8.0),
                                              kMinimumJerkPeakVelocity * 1.0 / 3.0,
                                              std::sqrt(kMinimumJerkPeakAcceleration * 1.0 / 20.0)}));
  for (double t = 0.0; t <= traj.duration(); t += 0.01) {
    const JointState s = traj.Sample(t);
    EXPECT_EQ(s.q.head<3>(), from.head<3>());
    EXPECT_EQ(s.qd.head<3>().norm(), 0.0);
  }
  EXPECT_EQ(traj.Sample(traj.duration()).q, to);
}

// An arc of the kind the core plans along the standoff shell (steps of 0.15 m on a 1.6 m circle), pan and tilt
// fixed: blended, it keeps within the limits and within max_deviation of the polyline, and takes less time.
TEST(JointTrajectory, BlendedCornersKeepLimitsAndDeviationAndSaveTime) {
  constexpr double kRadius = 1.6, kStep = 0.15;  // [m]
  constexpr double kMaxDeviation = 2.5e-4;         // [m] a quarter of a 1 mm head's tracking tolerance
  constexpr double kCheckStep = 5e-4;              // [s] the executor's: a quarter of the 2 ms step
  constexpr double kBlendSlack = 1e-3;             // relative: peaks between the blending's check samples
  constexpr double kRequiredSaving = 0.2;          // the arc takes at least this fraction less time
  std::vector<Eigen::VectorXd> arc;
  for (int i = 0; i <= 12; ++i) {
    const double a = i * kStep / kRadius;
    arc.push_back((Eigen::VectorXd(5) << kRadius * std::cos(a), kRadius * std::sin(a), 0.3, 1.0, -0.5).finished());
  }
  const JointLimits limits{(Eigen::VectorXd(5) << 0.5, 0.5, 0.5, 3.0, 3.0).finished(),
                           (Eigen::VectorXd(5) << 2.0, 2.0, 2.0, 10.0, 10.0).finished()};
  const JointTrajectory rest = TimeParameterize(arc, limits);
  const JointTrajectory blended = TimeParameterizeBlended(arc, limits, kMaxDeviation, kCheckStep);
  blended.CheckInvariants();
  EXPECT_LT(blended.duration(), (1.0 - kRequiredSaving) * rest.duration());
  EXPECT_EQ(blended.Sample(0.0).q, arc.front());
  EXPECT_EQ(blended.Sample(blended.duration()).q, arc.back());
  EXPECT_EQ(blended.Sample(blended.duration()).qd.norm(), 0.0);
  double deviation = 0.0;
  for (double t = 0.0; t <= blended.duration(); t += kSampleStep) {
    const JointState s = blended.Sample(t);
    for (int j = 0; j < 5; ++j) {
      ASSERT_LE(std::abs(s.qd[j]), limits.velocity[j] * (1.0 + kBlendSlack)) << "joint " << j << " t " << t;
      ASSERT_LE(std::abs(s.qdd[j]), limits.acceleration[j] * (1.0 + kBlendSlack)) << "joint " << j << " t " << t;
    }
    EXPECT_EQ(s.q.tail<3>(), arc.front().tail<3>());
    double nearest = INFINITY;
    for (size_t i = 0; i + 1 < arc.size(); ++i) {
      const Eigen::VectorXd d = arc[i + 1] - arc[i];
      const double u = std::clamp((s.q - arc[i]).dot(d) / d.squaredNorm(), 0.0, 1.0);
      nearest = std::min(nearest, (s.q - arc[i] - u * d).norm());
    }
    deviation = std::max(deviation, nearest);
  }
  EXPECT_LE(deviation, kMaxDeviation * (1.0 + kBlendSlack));
  EXPECT_GT(deviation, 0.1 * kMaxDeviation);  // the corners are really cut
  // No deviation allowed: the rest-to-rest trajectory.
  EXPECT_EQ(TimeParameterizeBlended(arc, limits, 0.0, kCheckStep).times(), rest.times());
}

TEST(JointTrajectory, InvalidInputsNameTheField) {
  JointLimits limits = GantryLimits();
  limits.acceleration[4] = 0.0;
  try {
    TimeParameterize({Eigen::VectorXd::Zero(5)}, limits);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("JointLimits.acceleration[4] = 0"), std::string::npos) << e.what();
  }
  EXPECT_THROW(TimeParameterize({Eigen::VectorXd::Zero(4)}, GantryLimits()), std::invalid_argument);
  EXPECT_THROW(TimeParameterize({}, GantryLimits()), std::invalid_argument);
  Eigen::VectorXd bad = Eigen::VectorXd::Zero(5);
  bad[2] = NAN;
  EXPECT_THROW(TimeParameterize({Eigen::VectorXd::Zero(5), bad}, GantryLimits()), std::invalid_argument);
}

}  // namespace
}  // namespace shapeprobe::controllers
