// The probing algorithm run end to end in the MuJoCo world, against the analytic world on the same scenario.
// Primitives (MuJoCo's rays are exact to ~1e-13 on them) must give the same output mesh (or, for the
// degenerate sphere, an equivalent one); a tessellated torus runs under a sample budget with the core told
// the head's size. In every run: zero head-object contacts, hits within the stated disagreement of ground
// truth. Each test takes at most ~10 s (Release, one core).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <string>

#include "core/mesh.h"
#include "core/prober.h"
#include "sim/analytic_device.h"
#include "sim/implicit_shape.h"
#include "sim/mujoco/mujoco_device.h"
#include "sim/scenario.h"
#include "support/surface_sampling.h"
#include "tests/mujoco/mujoco_fixture.h"

namespace shapeprobe::sim {
namespace {

using testing::MujocoTest;

// The MuJoCo head. The analytic world runs a point probe: the core plans for a point (its paths may pass
// within any distance of S), and uses the head radius only in initialization, where max(epsilon / 20,
// 3 head_radius) is epsilon / 20 for this head at the epsilons below, so both runs ask the same questions.
constexpr double kHeadRadius = 0.001;         // [m]
constexpr double kSameSampleTolerance = 1e-9; // [m] a sample of the MuJoCo run vs the analytic run's
constexpr double kPrimitiveHitTolerance = 1e-9;  // [m] MuJoCo primitive hit vs |f| / |grad f|

Scenario Load(const std::string& name, std::vector<std::string> overrides = {}) {
  return LoadScenario(std::string(SHAPEPROBE_SOURCE_DIR) + "/scenarios/" + name + ".yaml", overrides);
}

std::unique_ptr<AnalyticDevice> Analytic(const Scenario& s) {
  AnalyticDeviceOptions o;
  o.max_range = 2.0 * s.probe.omega.Inflated(s.probe.standoff).CircumRadius();
  o.head_radius = 0.0;
  o.feature_size = s.probe.epsilon_s;
  return std::make_unique<AnalyticDevice>(ImplicitShape::Compile(s.world.shape), o);
}

// The analytic scenario turned into a MuJoCo one with `objects`; world.shape stays as ground truth.
Scenario AsMujoco(Scenario s, std::vector<MujocoObjectSpec> objects) {
  s.world.type = WorldSpec::Type::kMujoco;
  s.world.mujoco.objects = std::move(objects);
  s.device.head_radius = kHeadRadius;
  return s;
}

MujocoObjectSpec Primitive(const std::string& name, const std::string& type, std::vector<double> size,
                           const Vec3& pos = Vec3::Zero()) {
  MujocoObjectSpec o;
  o.name = name;
  o.type = type;
  o.size = std::move(size);
  o.pos = pos;
  return o;
}

struct MujocoRun {
  ProbeResult result;
  MujocoDeviceStats stats;
  double seconds = 0.0;
};

MujocoRun RunMujoco(const Scenario& s) {
  MujocoRun run;
  const auto start = std::chrono::steady_clock::now();
  std::unique_ptr<ProbeDevice> device = MakeMujocoDevice(s);
  run.result = Probe(*device, s.probe);
  run.stats = dynamic_cast<MujocoDevice&>(*device).stats();
  run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return run;
}

void ExpectSameRun(const ProbeResult& analytic, const MujocoRun& mujoco) {
  std::printf("  samples %zu probes %lld, MuJoCo %.2f s: casts %lld (%.1f us each), poses %lld, motion %.2f m "
              "(%.1f ms/m), min clearance %.4f m, self-occlusions %lld, max hit error %.2e m\n",
              mujoco.result.samples.size(), static_cast<long long>(mujoco.result.costs.probes), mujoco.seconds,
              static_cast<long long>(mujoco.stats.casts), 1e6 * mujoco.stats.cast_time_s / mujoco.stats.casts,
              static_cast<long long>(mujoco.stats.poses), mujoco.stats.motion_length,
              1e3 * mujoco.stats.move_time_s / std::max(mujoco.stats.motion_length, 1e-9), mujoco.stats.min_clearance,
              static_cast<long long>(mujoco.stats.self_occlusions), mujoco.stats.max_hit_disagreement);
  for (size_t i = 0; i < std::min(analytic.samples.size(), mujoco.result.samples.size()); ++i) {
    if ((mujoco.result.samples[i] - analytic.samples[i]).norm() > kSameSampleTolerance) {
      ADD_FAILURE() << "first different sample: " << i << " of " << analytic.samples.size() << ", by "
                    << (mujoco.result.samples[i] - analytic.samples[i]).norm() << " m";
      break;
    }
  }
  ASSERT_EQ(analytic.status, RunStatus::kConverged) << analytic.message;
  ASSERT_EQ(mujoco.result.status, RunStatus::kConverged) << mujoco.result.message;
  ASSERT_EQ(mujoco.result.samples.size(), analytic.samples.size());
  double worst = 0.0;
  for (size_t i = 0; i < analytic.samples.size(); ++i) {
    worst = std::max(worst, (mujoco.result.samples[i] - analytic.samples[i]).norm());
  }
  EXPECT_LE(worst, kSameSampleTolerance);
  EXPECT_EQ(mujoco.result.mesh.triangles, analytic.mesh.triangles);
  EXPECT_EQ(mujoco.result.costs.probes, analytic.costs.probes);
  EXPECT_NEAR(mujoco.result.costs.displacement_total, analytic.costs.displacement_total, 1e-6);
  EXPECT_EQ(mujoco.stats.contacts, 0);
  EXPECT_GT(mujoco.stats.min_clearance, 0.0);
  EXPECT_EQ(mujoco.stats.verified_hits, mujoco.stats.hits);
  EXPECT_LE(mujoco.stats.max_hit_disagreement, kPrimitiveHitTolerance);
}

// scenarios/mujoco_ellipsoid.yaml is scenarios/ellipsoid.yaml at its epsilon with the ellipsoid as a primitive.
TEST_F(MujocoTest, EllipsoidPrimitiveGivesTheAnalyticMesh) {
  const Scenario mujoco = Load("mujoco_ellipsoid");
  Scenario analytic = Load("ellipsoid", {"epsilon=" + std::to_string(mujoco.probe.epsilon)});
  // The core plans for the gantry's head in both worlds (the analytic device stays a point probe).
  analytic.probe.clearance = mujoco.device.head_radius;
  auto device = Analytic(analytic);
  const ProbeResult expected = Probe(*device, analytic.probe);
  ExpectSameRun(expected, RunMujoco(mujoco));
}

// A sphere is degenerate (all samples cospherical, every circumcentre at the centre): rays that differ in the
// last bits (MuJoCo's quadratic vs the analytic world's bracketing, both within 1e-15 of S) flip the core's
// choices early, so the runs differ in detail. Both must be faithful meshes of the same topology.
void ExpectEquivalentRun(const ProbeResult& analytic, const MujocoRun& mujoco, const ImplicitShape& shape,
                         double epsilon, size_t components) {
  constexpr double kSampleCountSpread = 0.1;  // relative difference of N allowed between the two runs
  ASSERT_EQ(analytic.status, RunStatus::kConverged) << analytic.message;
  ASSERT_EQ(mujoco.result.status, RunStatus::kConverged) << mujoco.result.message;
  const MeshTopology a = AnalyzeTopology(analytic.mesh), m = AnalyzeTopology(mujoco.result.mesh);
  EXPECT_TRUE(m.closed_manifold()) << m.Describe();
  EXPECT_EQ(m.genus, a.genus);
  EXPECT_EQ(m.genus.size(), components);
  EXPECT_NEAR(static_cast<double>(mujoco.result.samples.size()), static_cast<double>(analytic.samples.size()),
              kSampleCountSpread * analytic.samples.size());
  EXPECT_LE(test::HausdorffMeshToSurface(mujoco.result.mesh, shape), epsilon);
  EXPECT_EQ(mujoco.stats.contacts, 0);
  EXPECT_GT(mujoco.stats.min_clearance, 0.0);
  EXPECT_EQ(mujoco.stats.verified_hits, mujoco.stats.hits);
  EXPECT_LE(mujoco.stats.max_hit_disagreement, kPrimitiveHitTolerance);
  std::printf("  analytic N %zu, MuJoCo N %zu, probes %lld, %.2f s, min clearance %.4f m, max hit error %.2e m\n",
              analytic.samples.size(), mujoco.result.samples.size(),
              static_cast<long long>(mujoco.result.costs.probes), mujoco.seconds, mujoco.stats.min_clearance,
              mujoco.stats.max_hit_disagreement);
}

TEST_F(MujocoTest, SpherePrimitiveGivesAnEquivalentMesh) {
  const Scenario analytic = Load("sphere");
  auto device = Analytic(analytic);
  const ProbeResult expected = Probe(*device, analytic.probe);
  ExpectEquivalentRun(expected, RunMujoco(AsMujoco(analytic, {Primitive("sphere", "sphere", {1.0})})),
                      device->shape(), analytic.probe.epsilon, 1);
}

// scenarios/mujoco_two_spheres.yaml is scenarios/two_spheres.yaml with the balls as two sphere primitives.
TEST_F(MujocoTest, TwoSpherePrimitivesGiveAnEquivalentMesh) {
  const Scenario analytic = Load("two_spheres");
  auto device = Analytic(analytic);
  const ProbeResult expected = Probe(*device, analytic.probe);
  ExpectEquivalentRun(expected, RunMujoco(Load("mujoco_two_spheres")), device->shape(), analytic.probe.epsilon, 2);
}

// A triangle-mesh object end to end: converged to the given genera (sorted) with zero contacts, positive
// measured clearance, every ray's edge answered, hits and samples on the tessellation within its chord error
// of S (resolution^2 / (2 * smallest curvature radius)), and a mesh within epsilon (plus that error) of S.
MujocoRun ExpectMeshObjectRun(const Scenario& s, double resolution, std::vector<int> genus) {
  const MujocoRun run = RunMujoco(s);
  EXPECT_EQ(run.result.status, RunStatus::kConverged) << run.result.message;
  const MeshTopology topology = AnalyzeTopology(run.result.mesh);
  EXPECT_TRUE(topology.closed_manifold()) << topology.Describe();
  EXPECT_TRUE(topology.consistently_oriented()) << topology.Describe();
  EXPECT_GT(SignedVolume(run.result.mesh), 0.0);  // outward
  std::vector<int> measured = topology.genus;
  std::sort(measured.begin(), measured.end());
  EXPECT_EQ(measured, genus) << topology.Describe();
  EXPECT_EQ(run.stats.contacts, 0);
  EXPECT_GT(run.stats.min_clearance, 0.0);
  EXPECT_EQ(run.stats.verified_hits, run.stats.hits);
  EXPECT_EQ(run.result.costs.unanswered_edges, 0);
  const double chord = resolution * resolution / (2.0 * s.probe.epsilon_s);
  EXPECT_LE(run.stats.max_hit_disagreement, chord);
  const auto shape = ImplicitShape::Compile(s.world.shape);
  for (const Vec3& p : run.result.samples)
    EXPECT_LE(std::abs(shape->Value(p)) / shape->Gradient(p).norm(), chord) << p.transpose();
  EXPECT_LE(test::HausdorffMeshToSurface(run.result.mesh, *shape), s.probe.epsilon + chord);
  std::printf("  %s: samples %zu probes %lld, %.2f s: pieces %d (slab %.2e m), casts %lld (%.1f us each), poses "
              "%lld, motion %.2f m (%.1f ms/m), min clearance %.5f m, max hit error %.2e m, guarded stops %lld, "
              "clearance samples %lld, line answers %lld\n",
              s.name.c_str(), run.result.samples.size(), static_cast<long long>(run.result.costs.probes), run.seconds,
              run.stats.collision_pieces, run.stats.collision_tolerance, static_cast<long long>(run.stats.casts),
              1e6 * run.stats.cast_time_s / std::max<long long>(run.stats.casts, 1),
              static_cast<long long>(run.stats.poses), run.stats.motion_length,
              1e3 * run.stats.move_time_s / std::max(run.stats.motion_length, 1e-9), run.stats.min_clearance,
              run.stats.max_hit_disagreement, static_cast<long long>(run.stats.guarded_stops),
              static_cast<long long>(run.result.costs.clearance_samples),
              static_cast<long long>(run.result.costs.line_answers));
  return run;
}

// A tessellated non-convex object (scenarios/mujoco_torus.yaml: the torus at R = 0.1 m, a 1 mm head, collided
// through convex pieces). The core plans for the head (ProbeOptions: max(clearance, the device's head
// radius)). With vertex casts it enters a Voronoi vertex only with room ahead, travels only along segments
// its head has traversed, turns back where the device's proximity guard stops a first traversal beside S,
// and answers the edges of vertices it cannot enter along their lines. With line casts (as shipped) it
// enters no vertex: it hops onto the edges' lines under the guard and casts from there (measured at 0.02:
// 57 m of motion beside 175 m).
TEST_F(MujocoTest, TessellatedTorusRunsEndToEndWithoutContact) {
  const Scenario s = Load("mujoco_torus", {"epsilon=0.02"});
  ASSERT_EQ(s.world.mujoco.objects.size(), 1u);
  ASSERT_EQ(s.probe.cast_from, CastFrom::kLine);
  const MujocoRun line = ExpectMeshObjectRun(s, s.world.mujoco.objects[0].resolution, {1});
  EXPECT_GT(line.stats.collision_pieces, 1);
  const Scenario vertex = Load("mujoco_torus", {"epsilon=0.02", "strategy.cast_from=vertex", "strategy.ray_cost=3",
                                                "strategy.defer_beyond=1", "strategy.update_order=nearest"});
  const MujocoRun eager = ExpectMeshObjectRun(vertex, s.world.mujoco.objects[0].resolution, {1});
  EXPECT_LT(line.result.costs.displacement_total, eager.result.costs.displacement_total);
  // Vertex casts insert a sample wherever the head cannot enter a vertex; line casts enter none and insert
  // one only where the guard stops a walk down a stored path (measured 14 and 1).
  EXPECT_LT(line.result.costs.clearance_samples, eager.result.costs.clearance_samples);
}

// The ellipsoid and the two spheres as triangle meshes, tessellated from their analytic shapes.
void ExpectTessellatedRun(const std::string& name, double epsilon, double resolution, std::vector<int> genus) {
  Scenario analytic = Load(name, {"epsilon=" + std::to_string(epsilon)});
  MujocoObjectSpec o;
  o.name = name;
  o.type = "tessellate";
  o.shape = analytic.world.shape;
  o.resolution = resolution;
  ExpectMeshObjectRun(AsMujoco(analytic, {o}), resolution, std::move(genus));
}

TEST_F(MujocoTest, TessellatedEllipsoidRunsEndToEnd) { ExpectTessellatedRun("ellipsoid", 0.15, 0.02, {0}); }

TEST_F(MujocoTest, TessellatedTwoSpheresRunEndToEnd) { ExpectTessellatedRun("two_spheres", 0.2, 0.02, {0, 0}); }

}  // namespace
}  // namespace shapeprobe::sim
