// Section 6: several connected components, each found and meshed in at most n runs of the algorithm.
#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <memory>
#include <string>

#include "core/mesh.h"
#include "core/prober.h"
#include "sim/analytic_device.h"
#include "sim/implicit_shape.h"
#include "sim/scenario.h"
#include "support/surface_sampling.h"

namespace shapeprobe {
namespace {

constexpr double kOnSurfaceTolerance = 1e-9;  // [m]
constexpr int kHausdorffSamples = 20000;

struct Outcome {
  sim::Scenario scenario;
  std::shared_ptr<const sim::ImplicitShape> shape;
  std::unique_ptr<sim::AnalyticDevice> device;
  ProbeResult result;
};

// `edit` changes the loaded scenario's probe options (what a scenario file would be rejected for).
Outcome Probe(const std::string& name, const std::vector<std::string>& overrides = {},
              const std::function<void(ProbeOptions*)>& edit = nullptr) {
  Outcome r;
  r.scenario = sim::LoadScenario(std::string(SHAPEPROBE_SOURCE_DIR) + "/scenarios/" + name + ".yaml", overrides);
  if (edit) edit(&r.scenario.probe);
  r.shape = sim::ImplicitShape::Compile(r.scenario.world.shape);
  sim::AnalyticDeviceOptions d;
  d.max_range = 2.5 * r.scenario.probe.omega.Inflated(r.scenario.probe.standoff).CircumRadius();
  d.feature_size = r.scenario.probe.epsilon_s;
  d.object_bound = r.scenario.probe.omega;
  r.device = std::make_unique<sim::AnalyticDevice>(r.shape, d);
  r.result = shapeprobe::Probe(*r.device, r.scenario.probe);
  return r;
}

// The guarantees of the core, per component: closed, manifold, oriented outward, right genus, vertices on S,
// Hausdorff distance <= epsilon both ways, no contact.
void ExpectFaithful(const Outcome& r, std::vector<int> expected_genus) {
  const MeshTopology topo = AnalyzeTopology(r.result.mesh);
  EXPECT_TRUE(topo.closed_manifold()) << topo.Describe();
  EXPECT_TRUE(topo.consistently_oriented()) << topo.Describe();
  std::vector<int> genus = topo.genus;
  std::sort(genus.begin(), genus.end());
  std::sort(expected_genus.begin(), expected_genus.end());
  EXPECT_EQ(genus, expected_genus) << topo.Describe();
  for (const TriMesh& part : SplitComponents(r.result.mesh)) EXPECT_GT(SignedVolume(part), 0.0);
  for (const Vec3& v : r.result.mesh.vertices) ASSERT_LT(std::abs(r.device->DistanceEstimate(v)), kOnSurfaceTolerance);
  const double eps = r.scenario.probe.epsilon;
  EXPECT_LE(test::HausdorffMeshToSurface(r.result.mesh, *r.shape), eps);
  const auto dense = test::SampleSurface(*r.shape, r.scenario.probe.omega, kHausdorffSamples, 11);
  EXPECT_LE(test::HausdorffSurfaceToMesh(dense, r.result.mesh), eps);
  EXPECT_EQ(r.device->stats().contacts, 0);
}

TEST(Components, TwoSpheres) {
  const Outcome r = Probe("two_spheres", {"epsilon=0.15"});
  ASSERT_EQ(r.result.status, RunStatus::kConverged) << r.result.message;
  ExpectFaithful(r, {0, 0});
  ASSERT_EQ(r.result.components.size(), 2u);
  for (const ComponentReport& c : r.result.components) {
    EXPECT_TRUE(c.meshed) << c.name;
    EXPECT_EQ(c.genus, 0) << c.name;
    EXPECT_GT(c.facets, 0) << c.name;
    EXPECT_LE(c.run, r.result.runs - 1);
  }
  EXPECT_LE(r.result.runs, 2);
}

TEST(Components, SphereAndTorusHaveTheirOwnGenus) {
  const Outcome r = Probe("sphere_and_torus", {"epsilon=0.2"});
  ASSERT_EQ(r.result.status, RunStatus::kConverged) << r.result.message;
  ExpectFaithful(r, {0, 1});
  EXPECT_EQ(r.result.components[0].genus, 1);  // torus
  EXPECT_EQ(r.result.components[1].genus, 0);  // sphere
}

// The first probe looks at the first interior point through another object: the first run meshes the
// blocker; Section 6 then finds the hidden sphere (Lemma 6.4) and the third one, in at most n runs.
TEST(Components, HiddenComponentIsFoundLater) {
  const Outcome r = Probe("hidden_three");
  ASSERT_EQ(r.result.status, RunStatus::kConverged) << r.result.message;
  ExpectFaithful(r, {0, 0, 0});
  ASSERT_EQ(r.result.components.size(), 3u);
  EXPECT_GT(r.result.components[0].run, 0) << "the hidden sphere cannot be meshed in the first run";
  for (const ComponentReport& c : r.result.components) EXPECT_TRUE(c.meshed) << c.name;
  EXPECT_LE(r.result.runs, 3);
}

TEST(Components, GapNarrowerThanFourEpsilon) {
  const Outcome r = Probe("narrow_gap");
  ASSERT_EQ(r.result.status, RunStatus::kConverged) << r.result.message;
  ASSERT_LT(0.2, 4.0 * r.scenario.probe.epsilon);
  ExpectFaithful(r, {0, 0});
}

TEST(Components, Deterministic) {
  const Outcome a = Probe("hidden_three");
  const Outcome b = Probe("hidden_three");
  EXPECT_EQ(a.result.costs.probes, b.result.costs.probes);
  EXPECT_EQ(a.result.costs.displacement_total, b.result.costs.displacement_total);
  EXPECT_EQ(a.result.mesh.triangles, b.result.mesh.triangles);
  EXPECT_EQ(a.result.samples, b.result.samples);
}

// Without an interior point the other object cannot be known to exist: the run converges, reports only the
// components it was told of, and says how many regions it meshed.
TEST(Components, MissingInteriorPointLeavesThatObjectUnreported) {
  const Outcome r = Probe("two_spheres", {"epsilon=0.15", "interior_points=[{name: right, point: [0.8, 0, 0]}]"});
  ASSERT_EQ(r.result.status, RunStatus::kConverged) << r.result.message;
  ASSERT_EQ(r.result.components.size(), 1u);
  EXPECT_TRUE(r.result.components[0].meshed);
  EXPECT_EQ(r.result.runs, 1);
  const MeshTopology topo = AnalyzeTopology(r.result.mesh);
  EXPECT_TRUE(topo.closed_manifold()) << topo.Describe();
}

// (A scenario file with such a point is rejected when it loads, sim/scenario.cc; the core's own check.)
TEST(Components, PointOutsideEveryObjectIsAClearError) {
  const Outcome r = Probe("two_spheres", {"epsilon=0.2", "interior_points=[{name: right, point: [0.8, 0, 0]}]"},
                          [](ProbeOptions* o) { o->interior_points.push_back({"nowhere", Vec3(0, 0.7, 0)}); });
  EXPECT_EQ(r.result.status, RunStatus::kInvalidInput);
  EXPECT_NE(r.result.message.find("nowhere"), std::string::npos) << r.result.message;
  EXPECT_GT(r.result.mesh.triangles.size(), 0u) << "the meshed component is kept";
}

TEST(Components, TwoPointsInOneObjectAreNamed) {
  const Outcome r = Probe("two_spheres", {"epsilon=0.2",
                                      "interior_points=[{name: a, point: [0.8, 0, 0]}, {name: b, point: [0.9, 0.1, 0]}, "
                                      "{name: c, point: [-0.8, 0, 0]}]"});
  EXPECT_EQ(r.result.status, RunStatus::kInvalidInput);
  EXPECT_NE(r.result.message.find("'a' and 'b'"), std::string::npos) << r.result.message;
}

// A sphere nested inside a hollow shell: outside the paper's assumptions, rejected with a message.
TEST(Components, NestedObjectsAreRejected) {
  const Outcome r = Probe("two_spheres",
                      {"epsilon=0.2", "world.shape={union: [{intersection: [{expr: \"x^2+y^2+z^2-1\"}, "
                                      "{expr: \"0.6^2-x^2-y^2-z^2\"}]}, {expr: \"x^2+y^2+z^2-0.3^2\"}]}",
                       "world.reach=0.3", "epsilon_s=0.3",
                       "interior_points=[{name: shell, point: [0.8, 0, 0]}, {name: core, point: [0, 0, 0]}]"});
  EXPECT_EQ(r.result.status, RunStatus::kInvalidInput);
  EXPECT_NE(r.result.message.find("nested"), std::string::npos) << r.result.message;
}

}  // namespace
}  // namespace shapeprobe
