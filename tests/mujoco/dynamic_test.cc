// Dynamic mode (issue 6): the reference scenarios executed with motors and computed torque in MuJoCo's
// dynamics give the same probe results as kinematic mode, with zero contacts and the executed motion within a
// quarter of the head radius of the planned path; limits the controller cannot follow stop the run with a
// device fault before anything moves; robot time is reported as a metric.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>

#include "core/mesh.h"
#include "core/prober.h"
#include "sim/implicit_shape.h"
#include "sim/mujoco/dynamic_executor.h"
#include "sim/mujoco/mujoco_device.h"
#include "sim/scenario.h"
#include "support/surface_sampling.h"
#include "tests/mujoco/mujoco_fixture.h"

namespace shapeprobe::sim {
namespace {

using testing::MujocoTest;

constexpr double kHeadRadius = 0.01;                 // [m]
constexpr double kDeviationBound = 0.25 * kHeadRadius;  // [m] issue 6: executed vs planned path
// [m] a dynamic sample vs the kinematic one: the settle tolerances (1e-6 m, 1e-6 rad over < 4 m of beam).
constexpr double kSameSampleTolerance = 1e-5;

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

// A non-degenerate primitive: the settled poses differ from the kinematic ones by at most the settle
// tolerances, which changes no decision of the core: same samples (to that), same mesh, same probes.
TEST_F(MujocoTest, DynamicEllipsoidGivesTheKinematicRun) {
  const Scenario s = Load("ellipsoid", {"epsilon=0.3"});
  const std::vector<double> size = {1.0, 0.6, 0.4};  // scenarios/ellipsoid.yaml's semi-axes [m]
  const Both b = RunBothModes(AsMujoco(s, "kinematic", "ellipsoid", size), AsMujoco(s, "dynamic", "ellipsoid", size));
  ASSERT_EQ(b.dynamic.result.samples.size(), b.kinematic.result.samples.size());
  EXPECT_LE(b.worst_sample, kSameSampleTolerance);
  EXPECT_EQ(b.dynamic.result.mesh.triangles, b.kinematic.result.mesh.triangles);
  EXPECT_EQ(b.dynamic.result.costs.probes, b.kinematic.result.costs.probes);
  EXPECT_NEAR(b.dynamic.result.costs.displacement_total, b.kinematic.result.costs.displacement_total,
              kSameSampleTolerance);
}

// The sphere is degenerate (all samples cospherical): rays that differ in the last bits flip the core's
// choices (tests/mujoco/end_to_end_test.cc, SpherePrimitiveGivesAnEquivalentMesh), and a settled pose is
// 1e-7 m from the commanded one. The runs must agree while they ask the same questions and end in faithful
// meshes of the same topology.
TEST_F(MujocoTest, DynamicSphereGivesAnEquivalentRun) {
  constexpr double kSampleCountSpread = 0.1;  // relative difference of N allowed between the two runs
  constexpr int kSameInitialization = 4;      // the initial samples are the same questions in both modes
  const Scenario s = Load("sphere", {"epsilon=0.3"});
  const Both b = RunBothModes(AsMujoco(s, "kinematic", "sphere", {1.0}), AsMujoco(s, "dynamic", "sphere", {1.0}));
  for (int i = 0; i < kSameInitialization; ++i) {
    EXPECT_LE((b.dynamic.result.samples.at(i) - b.kinematic.result.samples.at(i)).norm(), kSameSampleTolerance);
  }
  const MeshTopology k = AnalyzeTopology(b.kinematic.result.mesh), d = AnalyzeTopology(b.dynamic.result.mesh);
  EXPECT_TRUE(d.closed_manifold()) << d.Describe();
  EXPECT_EQ(d.genus, k.genus);
  EXPECT_NEAR(static_cast<double>(b.dynamic.result.samples.size()),
              static_cast<double>(b.kinematic.result.samples.size()),
              kSampleCountSpread * b.kinematic.result.samples.size());
  const auto unit_sphere = ImplicitShape::Compile(s.world.shape);
  EXPECT_LE(test::HausdorffMeshToSurface(b.dynamic.result.mesh, *unit_sphere), s.probe.epsilon);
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

TEST_F(MujocoTest, KinematicModeReportsNoRobotTime) {
  const DeviceRun run = RunMujoco(AsMujoco(Load("sphere", {"epsilon=0.3"}), "kinematic", "sphere", {1.0}));
  for (const auto& [key, value] : run.metrics) EXPECT_NE(key, "mujoco.robot_time_s");
}

}  // namespace
}  // namespace shapeprobe::sim
