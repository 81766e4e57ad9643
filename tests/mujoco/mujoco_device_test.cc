#include "sim/mujoco/mujoco_device.h"

#include <gtest/gtest.h>

#include <chrono>
#include <numbers>

#include "sim/mesh_io.h"
#include "tests/mujoco/mujoco_fixture.h"

namespace shapeprobe::sim {
namespace {

using testing::MujocoTest;
using testing::TempPath;
using testing::TorusMesh;

constexpr double kHitTolerance = 1e-9;           // [m] primitive hits vs analytic
constexpr double kMeshHitTolerance = 1e-5;       // [m] float mesh vertices vs the double file (notes: ~3e-6)

Scenario BaseScenario(double omega_radius, double standoff, double head_radius) {
  Scenario s;
  s.name = "test";
  s.world.type = WorldSpec::Type::kMujoco;
  s.device.head_radius = head_radius;
  s.probe.omega.kind = Omega::Kind::kBall;
  s.probe.omega.radius = omega_radius;
  s.probe.standoff = standoff;
  s.probe.interior_points.push_back({"o", Vec3::Zero()});
  return s;
}

MujocoObjectSpec Primitive(const std::string& type, std::vector<double> size, const Vec3& pos = Vec3::Zero()) {
  MujocoObjectSpec o;
  o.name = type;
  o.type = type;
  o.size = std::move(size);
  o.pos = pos;
  return o;
}

MujocoDevice& AsMujoco(ProbeDevice& d) { return dynamic_cast<MujocoDevice&>(d); }

TEST_F(MujocoTest, CastsAtASpherePrimitiveMatchTheAnalyticHit) {
  Scenario s = BaseScenario(1.0, 0.2, 0.02);
  const Vec3 center(0.05, 0.0, -0.1);
  s.world.mujoco.objects.push_back(Primitive("sphere", {0.6}, center));
  auto device = MakeMujocoDevice(s);
  const Vec3 start(1.2, 0.0, 0.0);
  device->Reset(start);
  for (const Vec3& target : {center, Vec3(0.3, 0.2, 0.1), Vec3(0.1, -0.4, 0.3)}) {
    const Vec3 d = (target - start).normalized();
    const RayHit hit = device->Cast(d);
    ASSERT_TRUE(hit.hit);
    const Vec3 oc = start - center;
    const double b = oc.dot(d), c = oc.squaredNorm() - 0.36;
    EXPECT_NEAR(hit.distance, -b - std::sqrt(b * b - c), kHitTolerance);
    EXPECT_LT((hit.point - (start + hit.distance * d)).norm(), 1e-15);
  }
  EXPECT_FALSE(device->Cast(Vec3::UnitX()).hit);  // away from the sphere
  const MujocoDeviceStats& st = AsMujoco(*device).stats();
  EXPECT_EQ(st.casts, 4);
  EXPECT_EQ(st.hits, 3);
  EXPECT_EQ(st.verified_hits, 3);
  EXPECT_LT(st.max_hit_disagreement, kHitTolerance);
}

TEST_F(MujocoTest, ACastAtTheGantryIsNeverASurfaceHit) {
  Scenario s = BaseScenario(1.0, 0.2, 0.02);
  s.world.mujoco.objects.push_back(Primitive("sphere", {0.3}));
  auto device = MakeMujocoDevice(s);
  device->Reset(Vec3(0.4, 0.4, 1.1));
  const RayHit up = device->Cast(Vec3::UnitZ());  // at the yoke and the column
  EXPECT_FALSE(up.hit);
  const MujocoDeviceStats& st = AsMujoco(*device).stats();
  EXPECT_EQ(st.self_occlusions, 1);
  EXPECT_EQ(st.hits, 0);
}

TEST_F(MujocoTest, AMoveIntoTheObjectStopsWithAContactFault) {
  Scenario s = BaseScenario(1.0, 0.2, 0.02);
  s.world.mujoco.objects.push_back(Primitive("sphere", {0.5}));
  s.world.mujoco.guard = 0.0;  // no proximity guard: the move runs on to the contact
  auto device = MakeMujocoDevice(s);
  device->Reset(Vec3(1.2, 0.0, 0.0));
  const MoveReport report = device->Move({Vec3(1.2, 0.0, 0.0), Vec3(0.0, 0.0, 0.0)});
  EXPECT_FALSE(report.ok);
  EXPECT_FALSE(report.blocked);
  EXPECT_NE(report.message.find("contact"), std::string::npos) << report.message;
  EXPECT_NE(report.message.find("'sphere'"), std::string::npos) << report.message;
  // Stopped at the first pose in contact: within one step inside the contact distance 0.5 + 0.02.
  const double step = AsMujoco(*device).step();
  EXPECT_LE(device->position().x(), 0.52 + 1e-12);
  EXPECT_GT(device->position().x(), 0.52 - step - 1e-12);
  const MujocoDeviceStats& st = AsMujoco(*device).stats();
  EXPECT_EQ(st.contacts, 1);
  EXPECT_LE(st.min_clearance, 1e-12);  // this path's first contact pose is exactly tangent
}

// With the default guard (one pose step) the same move stops, free, before the head comes within the guard.
TEST_F(MujocoTest, TheGuardStopsAMoveBeforeContact) {
  Scenario s = BaseScenario(1.0, 0.2, 0.02);
  s.world.mujoco.objects.push_back(Primitive("sphere", {0.5}));
  auto device = MakeMujocoDevice(s);
  device->Reset(Vec3(1.2, 0.0, 0.0));
  const MoveReport report = device->Move({Vec3(1.2, 0.0, 0.0), Vec3(0.0, 0.0, 0.0)});
  EXPECT_FALSE(report.ok);
  EXPECT_TRUE(report.blocked) << report.message;
  const double step = AsMujoco(*device).step();
  // The last checked pose, outside the guard; the next one would have had a gap below it. Poses advance by
  // the measured gap minus the guard (at least one step), so the last one is within the clearance range.
  EXPECT_GE(device->position().x(), 0.52 + step - 1e-9);
  EXPECT_LE(device->position().x(), 0.52 + AsMujoco(*device).stats().clearance_range + 1e-12);
  const MujocoDeviceStats& st = AsMujoco(*device).stats();
  EXPECT_EQ(st.contacts, 0);
  EXPECT_EQ(st.guarded_stops, 1);
  // The executed motion kept the guard; the rejected pose, never executed, is not reported.
  EXPECT_GE(st.min_clearance, step);
  // A guard below the pose step could let a pose between two checks touch: refused.
  s.world.mujoco.guard = 0.5 * step;
  EXPECT_THROW(MakeMujocoDevice(s), std::invalid_argument);
}

TEST_F(MujocoTest, AFreeMoveReportsClearanceAndLength) {
  Scenario s = BaseScenario(1.0, 0.2, 0.02);
  s.world.mujoco.objects.push_back(Primitive("ellipsoid", {1.0, 0.6, 0.4}));
  auto device = MakeMujocoDevice(s);
  device->Reset(Vec3(1.2, 0.0, 0.0));
  // Down to 0.05 from the ellipsoid's tip (gap 0.05 - head 0.02 = 0.03) and back out.
  const MoveReport report = device->Move({Vec3(1.2, 0.0, 0.0), Vec3(1.05, 0.0, 0.0), Vec3(1.2, 0.0, 0.0)});
  EXPECT_TRUE(report.ok) << report.message;
  const MujocoDeviceStats& st = AsMujoco(*device).stats();
  EXPECT_EQ(st.contacts, 0);
  EXPECT_NEAR(st.min_clearance, 0.03, 1e-9);
  EXPECT_NEAR(st.motion_length, 0.3, 1e-12);
  // Conservative advancement: far from the object the poses are the measured gap apart, not a step; the
  // closest pose (the path's corner) is still posed and measured exactly.
  EXPECT_GE(st.poses, 2);
  EXPECT_LT(st.poses, static_cast<int64_t>(0.3 / AsMujoco(*device).step()));
}

// The clearance range bounds how far a move advances between poses: a wider one poses the same moves fewer
// times (here 12 against 36), and the guard still stops the blocked one free, within a pose step of where the
// narrower range stopped it (which poses are checked decides where exactly).
TEST_F(MujocoTest, AWiderClearanceRangeTakesFewerPosesAndKeepsTheGuard) {
  Scenario s = BaseScenario(1.0, 0.2, 0.02);
  s.world.mujoco.objects.push_back(Primitive("sphere", {0.5}));
  struct Outcome {
    Vec3 stop;
    double min_clearance;
    int64_t poses;
  };
  auto run = [&](double range) {
    s.world.mujoco.clearance_range = range;
    auto device = MakeMujocoDevice(s);
    device->Reset(Vec3(1.2, 0.3, 0.0));
    const MoveReport free = device->Move({Vec3(1.2, 0.3, 0.0), Vec3(0.0, 1.2, 0.0)});
    EXPECT_TRUE(free.ok) << free.message;
    const MoveReport blocked = device->Move({Vec3(0.0, 1.2, 0.0), Vec3(0.0, 0.0, 0.0)});
    EXPECT_TRUE(blocked.blocked) << blocked.message;
    const MujocoDeviceStats& st = AsMujoco(*device).stats();
    EXPECT_EQ(st.contacts, 0);
    return Outcome{device->position(), st.min_clearance, st.poses};
  };
  const Outcome narrow = run(0.08), wide = run(0.32);
  EXPECT_LT(wide.poses, narrow.poses);
  EXPECT_NEAR(wide.stop.y(), narrow.stop.y(), 0.01 + 1e-12);  // both within one pose step of the guard
  EXPECT_GE(wide.stop.y(), 0.52);
  EXPECT_NEAR(wide.min_clearance, narrow.min_clearance, 0.01 + 1e-12);
}

TEST_F(MujocoTest, AMoveOutOfReachIsAFault) {
  Scenario s = BaseScenario(1.0, 0.2, 0.02);
  s.world.mujoco.objects.push_back(Primitive("sphere", {0.5}));
  auto device = MakeMujocoDevice(s);
  device->Reset(Vec3(1.2, 0.0, 0.0));
  const MoveReport report = device->Move({Vec3(1.2, 0.0, 0.0), Vec3(2.0, 0.0, 0.0)});
  EXPECT_FALSE(report.ok);
  EXPECT_NE(report.message.find("joint x"), std::string::npos) << report.message;
  EXPECT_LE(device->position().x(), 1.26 + 1e-9);
}

TEST_F(MujocoTest, ScenarioErrorsNameTheField) {
  Scenario s = BaseScenario(1.0, 0.2, 0.0);
  s.world.mujoco.objects.push_back(Primitive("sphere", {0.5}));
  const auto refused_naming = [&](const std::string& field) {
    try {
      MakeMujocoDevice(s);
      ADD_FAILURE() << "accepted; expected an error naming " << field;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  refused_naming("device.head_radius");
  s.device.head_radius = 0.02;
  s.world.mujoco.step = 0.05;
  refused_naming("world.mujoco.step");
  // Gaps are measured only within the clearance range: one below the guard (the pose step here) is refused.
  s.world.mujoco.step = 0.0;
  s.world.mujoco.clearance_range = 0.005;
  refused_naming("world.mujoco.clearance_range");
}

TEST_F(MujocoTest, OffMeshIsConvertedAndCheckedAgainstTheFile) {
  const std::string path = TempPath("shapeprobe_torus.off");
  WriteOff(TorusMesh(1.0, 0.4, 60, 30), path);
  Scenario s = BaseScenario(1.6, 0.2, 0.05);
  MujocoObjectSpec o;
  o.name = "torus";
  o.type = "mesh";
  o.file = path;
  s.world.mujoco.objects.push_back(o);
  s.probe.interior_points = {{"tube", Vec3(1.0, 0.0, 0.0)}};
  auto device = MakeMujocoDevice(s);
  MujocoDevice& mj = AsMujoco(*device);
  EXPECT_GT(mj.stats().collision_pieces, 1);
  // From the centre of the hole (free) rays hit the inner side of the tube at ~0.6.
  device->Reset(Vec3(0.0, 0.0, 0.0));
  for (int k = 0; k < 8; ++k) {
    const double a = 2.0 * std::numbers::pi * (k + 0.5) / 8;
    const RayHit hit = device->Cast(Vec3(std::cos(a), std::sin(a), 0.0));
    ASSERT_TRUE(hit.hit);
    EXPECT_NEAR(hit.distance, 0.6, 0.4 * (1 - std::cos(std::numbers::pi / 30)) + 0.6 * 0.01);
  }
  // Up through the hole nothing but the gantry.
  EXPECT_FALSE(device->Cast(Vec3::UnitZ()).hit);
  EXPECT_EQ(mj.stats().verified_hits, 8);
  EXPECT_LT(mj.stats().max_hit_disagreement, kMeshHitTolerance);
  EXPECT_EQ(mj.stats().truth_mismatches, 0);
  // A move around inside the hole stays free.
  const MoveReport report = device->Move({Vec3::Zero(), Vec3(0.3, 0.0, 0.0), Vec3(0.0, 0.3, 0.2)});
  EXPECT_TRUE(report.ok) << report.message;
}

TEST_F(MujocoTest, TheMugRunsAsAMeshObject) {
  Scenario s = BaseScenario(0.12, 0.03, 0.004);
  MujocoObjectSpec o;
  o.name = "mug";
  o.type = "mesh";
  o.file = "/usr/share/mujoco/model/mug/mug.obj";
  o.scale = 0.01;
  s.world.mujoco.objects.push_back(o);
  auto device = MakeMujocoDevice(s);
  MujocoDevice& mj = AsMujoco(*device);
  const TriMesh& mesh = mj.world().object_mesh(0);
  Vec3 lo = mesh.vertices[0], hi = lo;
  for (const Vec3& v : mesh.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  ASSERT_LT((hi - lo).norm(), 0.24) << "the mug must fit in Omega";
  const Vec3 start = Vec3(0.0, 0.0, 0.15);
  device->Reset(start);
  int hits = 0;
  for (int k = 0; k < 16; ++k) {
    const double a = 2.0 * std::numbers::pi * k / 16;
    const Vec3 target = 0.5 * (lo + hi) + 0.03 * Vec3(std::cos(a), std::sin(a), 0.0);
    hits += device->Cast((target - start).normalized()).hit ? 1 : 0;
  }
  EXPECT_GT(hits, 8);
  EXPECT_EQ(mj.stats().verified_hits, hits);
  EXPECT_LT(mj.stats().max_hit_disagreement, kMeshHitTolerance);
}

}  // namespace
}  // namespace shapeprobe::sim
