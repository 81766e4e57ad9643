// Dynamic mode (issue 6): the reference scenarios executed with motors and computed torque in MuJoCo's
// dynamics give the same probe results as kinematic mode, with zero contacts and the executed motion within a
// quarter of the head radius of the planned path; limits the controller cannot follow stop the run with a
// device fault before anything moves; robot time is reported as a metric.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

#include "core/mesh.h"
#include "core/prober.h"
#include "sim/mujoco/dynamic_executor.h"
#include "sim/mujoco/mujoco_device.h"
#include "sim/scenario.h"
#include "tests/mujoco/mujoco_fixture.h"

namespace shapeprobe::sim {
namespace {

using testing::MujocoTest;

constexpr double kHeadRadius = 0.01;                 // [m]
constexpr double kDeviationBound = 0.25 * kHeadRadius;  // [m] issue 6: executed vs planned path

Scenario Load(const std::string& name, std::vector<std::string> overrides = {}) {
  return LoadScenario(std::string(SHAPEPROBE_SOURCE_DIR) + "/scenarios/" + name + ".yaml", overrides);
}

Scenario AsMujoco(Scenario s, const std::string& mode, const std::string& type, std::vector<double> size) {
  s.world.type = WorldSpec::Type::kMujoco;
  MujocoObjectSpec o;
  o.name = "object";
  o.type = type;
  o.size = std::move(size);
  s.world.mujoco.objects = {o};
  s.world.mujoco.mode = mode;
  s.device.head_radius = kHeadRadius;
  return s;
}

struct DeviceRun {
  ProbeResult result;
  MujocoDeviceStats stats;
  DynamicStats dynamic;
  std::vector<std::pair<std::string, double>> metrics;
  double seconds = 0.0;
};

DeviceRun RunMujoco(const Scenario& s) {
  DeviceRun run;
  const auto start = std::chrono::steady_clock::now();
  std::unique_ptr<ProbeDevice> device = MakeMujocoDevice(s);
  run.result = Probe(*device, s.probe);
  run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  auto* mj = dynamic_cast<MujocoDevice*>(device.get());
  run.stats = mj->stats();
  if (mj->dynamic() != nullptr) run.dynamic = mj->dynamic()->stats();
  run.metrics = mj->Metrics();
  return run;
}

double Metric(const DeviceRun& run, const std::string& name) {
  for (const auto& [key, value] : run.metrics)
    if (key == name) return value;
  ADD_FAILURE() << "no metric " << name;
  return NAN;
}

struct Both {
  DeviceRun kinematic, dynamic;
  double worst_sample = 0.0;  // [m] largest difference of corresponding samples
};

// Runs `s` in both modes; checks what holds in every dynamic run: converged, zero contacts, the executed
// path within a quarter of the head radius of the planned one, hits verified, robot time reported.
Both RunBothModes(const Scenario& kinematic_scenario, const Scenario& dynamic_scenario) {
  // [m] a hit read at the settled pose vs ground truth along the commanded ray: the settle tolerances.
  constexpr double kSettledHitTolerance = 1e-6;
  Both b{RunMujoco(kinematic_scenario), RunMujoco(dynamic_scenario)};
  const DeviceRun& dynamic = b.dynamic;
  EXPECT_EQ(b.kinematic.result.status, RunStatus::kConverged) << b.kinematic.result.message;
  EXPECT_EQ(dynamic.result.status, RunStatus::kConverged) << dynamic.result.message;
  EXPECT_EQ(dynamic.stats.contacts, 0);
  EXPECT_GT(dynamic.stats.min_clearance, 0.0);
  EXPECT_EQ(dynamic.stats.verified_hits, dynamic.stats.hits);
  EXPECT_LE(dynamic.stats.max_hit_disagreement, kSettledHitTolerance);
  EXPECT_LT(dynamic.dynamic.path_deviation_max, kDeviationBound);
  EXPECT_GT(dynamic.dynamic.path_deviation_max, 0.0);  // the dynamics are really simulated
  EXPECT_GT(dynamic.dynamic.robot_time_s, 0.0);
  EXPECT_EQ(Metric(dynamic, "mujoco.robot_time_s"), dynamic.dynamic.robot_time_s);
  const size_t n = std::min(dynamic.result.samples.size(), b.kinematic.result.samples.size());
  for (size_t i = 0; i < n; ++i) {
    b.worst_sample = std::max(b.worst_sample, (dynamic.result.samples[i] - b.kinematic.result.samples[i]).norm());
  }
  std::printf("[ dynamic  ] %s: robot time %.2f s, wall time %.2f s (kinematic %.2f s), real-time factor %.1f, "
              "steps %lld, tracking error max %.3g m rms %.3g m, angle error max %.3g rad, path deviation max "
              "%.3g m, settle %.2f s, samples %zu (kinematic %zu), max sample difference %.3g m\n",
              kinematic_scenario.name.c_str(), dynamic.dynamic.robot_time_s, dynamic.seconds, b.kinematic.seconds,
              dynamic.dynamic.robot_time_s / dynamic.seconds, static_cast<long long>(dynamic.dynamic.steps),
              dynamic.dynamic.tracking_error_max, dynamic.dynamic.tracking_error_rms(),
              dynamic.dynamic.angle_tracking_error_max, dynamic.dynamic.path_deviation_max,
              dynamic.dynamic.settle_time_s, dynamic.result.samples.size(), b.kinematic.result.samples.size(),
              b.worst_sample);
  return b;
}

// A non-degenerate primitive: readings attributed to the commanded rays once the head settled within the
// settle tolerances of them: the same samples, mesh, probes and displacement as kinematic mode, bitwise.
TEST_F(MujocoTest, DynamicEllipsoidGivesTheKinematicRun) {
  const Scenario s = Load("ellipsoid", {"epsilon=0.3"});
  const std::vector<double> size = {1.0, 0.6, 0.4};  // scenarios/ellipsoid.yaml's semi-axes [m]
  const Both b = RunBothModes(AsMujoco(s, "kinematic", "ellipsoid", size), AsMujoco(s, "dynamic", "ellipsoid", size));
  ASSERT_EQ(b.dynamic.result.samples.size(), b.kinematic.result.samples.size());
  EXPECT_EQ(b.worst_sample, 0.0);
  EXPECT_EQ(b.dynamic.result.mesh.triangles, b.kinematic.result.mesh.triangles);
  EXPECT_EQ(b.dynamic.result.costs.probes, b.kinematic.result.costs.probes);
  EXPECT_EQ(b.dynamic.result.costs.displacement_total, b.kinematic.result.costs.displacement_total);
}

// The sphere is degenerate (all samples cospherical): rays that differ in the last bits flip the core's exact
// predicates (tests/mujoco/end_to_end_test.cc, SpherePrimitiveGivesAnEquivalentMesh). A reading taken on the
// settled pose (up to 1.7e-6 m and 1.4e-6 rad off the commanded ray) gave 94 samples against kinematic mode's
// 98; attributed to the commanded ray (DynamicExecutor::ReadAtCommandedPose) it gives the same run, bitwise.
TEST_F(MujocoTest, DynamicSphereGivesTheKinematicRun) {
  const Scenario s = Load("sphere", {"epsilon=0.3"});
  const Both b = RunBothModes(AsMujoco(s, "kinematic", "sphere", {1.0}), AsMujoco(s, "dynamic", "sphere", {1.0}));
  ASSERT_EQ(b.dynamic.result.samples.size(), b.kinematic.result.samples.size());
  EXPECT_EQ(b.worst_sample, 0.0);
  EXPECT_EQ(b.dynamic.result.mesh.triangles, b.kinematic.result.mesh.triangles);
  EXPECT_EQ(b.dynamic.result.costs.probes, b.kinematic.result.costs.probes);
  EXPECT_EQ(b.dynamic.result.costs.displacement_total, b.kinematic.result.costs.displacement_total);
  // The physical beam was really elsewhere, within the settle tolerances (DynamicOptions defaults).
  const DynamicOptions defaults;
  EXPECT_GT(b.dynamic.dynamic.read_origin_error_max, 0.0);
  EXPECT_LE(b.dynamic.dynamic.read_origin_error_max, std::sqrt(3.0) * defaults.settle_position);
  EXPECT_LE(b.dynamic.dynamic.read_angle_error_max, std::sqrt(2.0) * defaults.settle_angle);
}

// A 1 mm head (scenarios/mujoco_torus.yaml, the bench scenarios): the default tracking tolerance is a quarter of
// the head radius and the default bandwidth is raised until the predicted error meets it; a long diagonal move at
// the velocity and acceleration limits (x, y, z lag at once) then stays within it.
constexpr double kSmallHead = 0.001;  // [m]

SceneSpec SmallHeadScene() {
  SceneSpec spec;
  spec.name = "small_head";
  spec.gantry.omega.radius = 0.5;
  spec.gantry.standoff = 0.1;
  spec.gantry.head_radius = kSmallHead;
  spec.actuators = true;
  SceneObject o;
  o.name = "ball";
  o.kind = SceneObject::Kind::kSphere;
  o.size = {0.05};
  o.pos = Vec3(0.3, -0.3, 0.0);  // [m] 0.42 m from the diagonal the tours below run on
  spec.objects.push_back(o);
  return spec;
}

// Moves along the cube diagonal, clear of the ball: every segment moves x, y and z by the same amount, once
// by the length at which the velocity and acceleration limits bind together (the largest lag of the
// minimum-jerk profile, controllers::PredictTrackingError) and once far enough for the velocity limit to bind.
Polyline DiagonalTour(const MujocoWorld& world, const DynamicOptions& o) {
  const double v = o.limits.velocity[0], a = o.limits.acceleration[0];  // x, y, z share them
  const double both = controllers::kMinimumJerkPeakAcceleration * v * v /
                      (controllers::kMinimumJerkPeakVelocity * controllers::kMinimumJerkPeakVelocity * a);
  const double c = 0.3;  // [m] per axis from the centre: inside the workspace (Omega radius 0.5 + 0.1)
  const Vec3 start = world.layout().center + Vec3::Constant(c);
  return {start, start - Vec3::Constant(both), start - Vec3::Constant(2.0 * c), start};
}

TEST_F(MujocoTest, SmallHeadDefaultsMeetTheirOwnTrackingTolerance) {
  MujocoWorld world(SmallHeadScene());
  DynamicExecutor exec(&world, DynamicOptions{});
  EXPECT_EQ(exec.infeasible(), "");
  EXPECT_EQ(exec.tracking_tolerance(), 0.25 * kSmallHead);
  EXPECT_GT(exec.bandwidth_hz(), 8.0);  // the 8 Hz loop does not meet 0.25 mm with margin at these limits
  const Polyline tour = DiagonalTour(world, exec.options());
  world.SetOrigin(tour.front());
  world.UpdateKinematics();
  exec.Reset();
  const ExecutionReport run = exec.Move(tour);
  ASSERT_TRUE(run.ok) << run.fault;
  EXPECT_LE(exec.stats().tracking_error_max, exec.tracking_tolerance());
  EXPECT_LE(exec.stats().path_deviation_max, 0.25 * kSmallHead);
  EXPECT_GT(exec.stats().tracking_error_max, 0.0);
}

// The x, y, z errors add up on a diagonal move: a tolerance that each joint's prediction meets alone but their
// norm does not is refused before motion, and rightly so: the same loop, executed anyway, faults mid-move.
TEST_F(MujocoTest, SmallHeadTrackingCheckCombinesTheGantryAxes) {
  MujocoWorld world(SmallHeadScene());
  DynamicOptions o;
  o.bandwidth_hz = 8.0;
  o.tracking_tolerance = 0.125 * kSmallHead;  // the old default (an eighth)
  DynamicExecutor exec(&world, o);
  EXPECT_NE(exec.infeasible().find("over x, y, z"), std::string::npos) << exec.infeasible();
  const Polyline tour = DiagonalTour(world, exec.options());
  world.SetOrigin(tour.front());
  world.UpdateKinematics();
  exec.Reset();
  const ExecutionReport run = exec.Move(tour);
  EXPECT_FALSE(run.ok);
  EXPECT_NE(run.fault.find("above the tracking tolerance"), std::string::npos) << run.fault;
}

TEST_F(MujocoTest, ImpossibleLimitsAreADeviceFaultNamingTheJointBeforeAnyMotion) {
  Scenario s = AsMujoco(Load("sphere", {"epsilon=0.3"}), "dynamic", "sphere", {1.0});
  s.world.mujoco.velocity_limits = {0.5, 0.5, 0.5, 3.0, 1e3};
  s.world.mujoco.acceleration_limits = {2.0, 2.0, 2.0, 10.0, 1e6};
  const DeviceRun run = RunMujoco(s);
  EXPECT_EQ(run.result.status, RunStatus::kDeviceFault);
  EXPECT_NE(run.result.message.find("joint tilt"), std::string::npos) << run.result.message;
  EXPECT_NE(run.result.message.find("tracking tolerance"), std::string::npos) << run.result.message;
  EXPECT_EQ(run.stats.contacts, 0);
  EXPECT_EQ(run.dynamic.steps, 0);  // stopped before anything moved
  EXPECT_EQ(run.dynamic.robot_time_s, 0.0);
}

// Dynamic mode's guard looks ahead: a move toward the object executes only up to the last pose outside the
// guard, reports a guarded stop and never touches; the robot ends settled there.
TEST_F(MujocoTest, DynamicGuardStopsAMoveBeforeContact) {
  const Scenario s = AsMujoco(Load("sphere", {"epsilon=0.3"}), "dynamic", "sphere", {1.0});
  std::unique_ptr<ProbeDevice> device = MakeMujocoDevice(s);
  auto* mj = dynamic_cast<MujocoDevice*>(device.get());
  const Vec3 start(1.3, 0.0, 0.0);
  device->Reset(start);
  const MoveReport report = device->Move({start, Vec3(1.0 + 0.25 * kHeadRadius, 0.0, 0.0)});
  EXPECT_FALSE(report.ok);
  EXPECT_TRUE(report.blocked) << report.message;
  EXPECT_EQ(mj->stats().contacts, 0);
  EXPECT_EQ(mj->stats().guarded_stops, 1);
  EXPECT_GT(mj->stats().min_clearance, 0.0);
  // Stopped outside the guard (gap >= guard = half the head radius), on the planned segment.
  const double gap = device->position().norm() - 1.0 - kHeadRadius;
  EXPECT_GE(gap, 0.5 * kHeadRadius - 1e-9);
  EXPECT_LT(device->position().x(), start.x());
  EXPECT_GT(mj->dynamic()->stats().robot_time_s, 0.0);
}

TEST_F(MujocoTest, KinematicModeReportsNoRobotTime) {
  const DeviceRun run = RunMujoco(AsMujoco(Load("sphere", {"epsilon=0.3"}), "kinematic", "sphere", {1.0}));
  for (const auto& [key, value] : run.metrics) EXPECT_NE(key, "mujoco.robot_time_s");
}

}  // namespace
}  // namespace shapeprobe::sim
