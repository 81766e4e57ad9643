// Properties of the probing algorithm on the exact analytic world: topology, geometry, the invariants of
// Section 4.2, Del^v = Del_|S, free motion, determinism, bad input and budgets.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <string>

#include "core/mesh.h"
#include "core/prober.h"
#include "core/prober_state.h"
#include "sim/analytic_device.h"
#include "sim/implicit_shape.h"
#include "sim/replay_device.h"
#include "sim/scenario.h"
#include "support/surface_sampling.h"

namespace shapeprobe {
namespace {

constexpr double kOnSurfaceTolerance = 1e-9;  // [m] distance of an output vertex to S
constexpr int kHausdorffSamples = 20000;     // dense samples on S for the two-sided Hausdorff distance
constexpr double kBoundaryTolerance = 1e-7;  // [m] a stored path's end on the boundary of Omega

struct World {
  sim::Scenario scenario;
  std::shared_ptr<const sim::ImplicitShape> shape;
  std::unique_ptr<sim::AnalyticDevice> device;
};

World LoadWorld(const std::string& name, double epsilon) {
  World w;
  w.scenario = sim::LoadScenario(std::string(SHAPEPROBE_SOURCE_DIR) + "/scenarios/" + name + ".yaml",
                                 {"epsilon=" + std::to_string(epsilon)});
  w.shape = sim::ImplicitShape::Compile(w.scenario.world.shape);
  sim::AnalyticDeviceOptions d;
  d.max_range = 2.5 * w.scenario.probe.omega.Inflated(w.scenario.probe.standoff).CircumRadius();
  d.feature_size = w.scenario.probe.epsilon_s;
  d.object_bound = w.scenario.probe.omega;
  w.device = std::make_unique<sim::AnalyticDevice>(w.shape, d);
  w.scenario.probe.record_trajectory = true;
  return w;
}

// Whether the segment [a, b] meets S itself (not merely the closed object): the dual edges of Del_|S.
// A segment that starts or ends outside O meets S iff it meets the closed object; one with both ends inside
// meets S iff it leaves O somewhere, found by sampling f at steps of epsilon_s / 64.
bool MeetsSurface(const World& w, const Vec3& a, const Vec3& b) {
  if (!w.device->SegmentCrossesSurface(a, b)) return false;
  if (w.shape->Value(a) >= 0.0 || w.shape->Value(b) >= 0.0) return true;
  const int steps = 1 + static_cast<int>((b - a).norm() / (w.scenario.probe.epsilon_s / 64.0));
  for (int k = 1; k < steps; ++k)
    if (w.shape->Value(a + (b - a) * (static_cast<double>(k) / steps)) >= 0.0) return true;
  return false;
}

struct ShapeCase {
  std::string name;
  double epsilon;
  std::vector<int> genus;  // per component, sorted
};

std::ostream& operator<<(std::ostream& out, const ShapeCase& c) { return out << c.name << "@" << c.epsilon; }

// Issue 9: every guarantee must hold under every strategy.
struct Strategy {
  std::string name;
  RefineOrder order;
  Planner planner;
  CastFrom cast_from = CastFrom::kVertex;
  bool reuse_lines = false;
  double defer_beyond = 0.0;
  double ray_cost = 3.0;
  void ApplyTo(ProbeOptions* o) const {
    o->order = order;
    o->planner = planner;
    o->cast_from = cast_from;
    o->reuse_lines = reuse_lines;
    o->defer_beyond = defer_beyond;
    o->ray_cost = ray_cost;
    o->update_order = MeasuredUpdateOrder(order, defer_beyond);  // as in the bench
  }
};
const Strategy kStrategies[] = {
    {"paper", RefineOrder::kLargestFirst, Planner::kPaper},
    {"nearest", RefineOrder::kNearestWithinFactor, Planner::kPaper},
    {"shortest", RefineOrder::kLargestFirst, Planner::kShortestKnownFree},
    {"fast", RefineOrder::kNearestWithinFactor, Planner::kShortestKnownFree},
    {"fast_line", RefineOrder::kNearestWithinFactor, Planner::kShortestKnownFree, CastFrom::kLine},
    {"paper_reuse", RefineOrder::kLargestFirst, Planner::kPaper, CastFrom::kVertex, true},
    {"fast_line_reuse", RefineOrder::kNearestWithinFactor, Planner::kShortestKnownFree, CastFrom::kLine, true},
    {"fast_defer", RefineOrder::kNearestWithinFactor, Planner::kShortestKnownFree, CastFrom::kVertex, true, 1.0},
    {"fast_line_defer", RefineOrder::kNearestWithinFactor, Planner::kShortestKnownFree, CastFrom::kLine, true,
     kMeasuredLineDeferBeyond, kMeasuredLineRayCost}};

class ReferenceShapes : public ::testing::TestWithParam<std::tuple<ShapeCase, Strategy>> {};

// Closed, edge- and vertex-manifold, consistently and outwardly oriented, right genus per component, every
// vertex on S, two-sided Hausdorff distance <= epsilon, E a 2 epsilon-sample; no contact with S.
TEST_P(ReferenceShapes, OutputIsAFaithfulMesh) {
  const ShapeCase& c = std::get<0>(GetParam());
  World w = LoadWorld(c.name, c.epsilon);
  std::get<1>(GetParam()).ApplyTo(&w.scenario.probe);
  const ProbeResult r = Probe(*w.device, w.scenario.probe);
  ASSERT_EQ(r.status, RunStatus::kConverged) << r.message;
  const MeshTopology topo = AnalyzeTopology(r.mesh);
  EXPECT_TRUE(topo.closed_manifold()) << topo.Describe();
  EXPECT_TRUE(topo.consistently_oriented()) << topo.Describe();
  std::vector<int> genus = topo.genus;
  std::sort(genus.begin(), genus.end());
  EXPECT_EQ(genus, c.genus) << topo.Describe();
  for (const TriMesh& part : SplitComponents(r.mesh)) EXPECT_GT(SignedVolume(part), 0.0) << "inward component";
  for (const Vec3& v : r.mesh.vertices) {
    ASSERT_LT(std::abs(w.device->DistanceEstimate(v)), kOnSurfaceTolerance) << v.transpose();
  }
  const std::vector<Vec3> dense =
      test::SampleSurface(*w.shape, w.scenario.probe.omega, kHausdorffSamples, /*seed=*/7);
  const double h_mesh_to_s = test::HausdorffMeshToSurface(r.mesh, *w.shape);
  const double h_s_to_mesh = test::HausdorffSurfaceToMesh(dense, r.mesh);
  EXPECT_LE(h_mesh_to_s, c.epsilon);
  EXPECT_LE(h_s_to_mesh, c.epsilon);
  EXPECT_LE(test::MaxDistanceToSampleSet(dense, r.samples), 2.0 * c.epsilon);
  EXPECT_EQ(w.device->stats().contacts, 0);
  for (const ComponentReport& comp : r.components) EXPECT_TRUE(comp.meshed) << comp.name;
  // Closed by the algorithm itself, not by the manifold rounds (ProbeOptions::manifold).
  EXPECT_EQ(r.costs.manifold_rounds, 0);
}

std::string CaseName(const ::testing::TestParamInfo<std::tuple<ShapeCase, Strategy>>& info) {
  const ShapeCase& c = std::get<0>(info.param);
  std::string eps = std::to_string(static_cast<int>(std::lround(c.epsilon * 1000)));
  return c.name + "_eps" + eps + "_" + std::get<1>(info.param).name;
}

// The paper's strategy on every reference shape at two epsilons.
INSTANTIATE_TEST_SUITE_P(
    Paper, ReferenceShapes,
    ::testing::Combine(::testing::Values(ShapeCase{"sphere", 0.3, {0}}, ShapeCase{"sphere", 0.15, {0}},
                                         ShapeCase{"ellipsoid", 0.12, {0}}, ShapeCase{"ellipsoid", 0.08, {0}},
                                         ShapeCase{"torus", 0.2, {1}}, ShapeCase{"torus", 0.12, {1}},
                                         ShapeCase{"two_spheres", 0.15, {0, 0}}, ShapeCase{"genus2", 0.15, {2}},
                                         ShapeCase{"genus2", 0.1, {2}}, ShapeCase{"tanglecube", 0.2, {5}},
                                         ShapeCase{"tanglecube", 0.15, {5}}, ShapeCase{"chair", 0.35, {3}},
                                         ShapeCase{"chair", 0.25, {3}}),
                       ::testing::Values(kStrategies[0])),
    CaseName);

// Every other strategy on every reference shape at one epsilon (issue 9: the guarantees hold under each).
// The chair at 0.25: from 0.32 to 0.40 (5-7 epsilon_s, far outside Section 3.2's bound, as every case here is)
// its legs come out open or non-manifold under one strategy or another, by the order of insertion (measured:
// 9 of 35 runs of five strategies, the paper's at 0.40 among them); from 0.24 to 0.30 all 63 runs of the nine
// came out closed with genus 3.
INSTANTIATE_TEST_SUITE_P(
    OtherStrategies, ReferenceShapes,
    ::testing::Combine(::testing::Values(ShapeCase{"sphere", 0.3, {0}}, ShapeCase{"ellipsoid", 0.12, {0}},
                                         ShapeCase{"torus", 0.15, {1}}, ShapeCase{"two_spheres", 0.15, {0, 0}},
                                         ShapeCase{"genus2", 0.15, {2}}, ShapeCase{"tanglecube", 0.2, {5}},
                                         ShapeCase{"chair", 0.25, {3}}),
                       ::testing::Values(kStrategies[1], kStrategies[2], kStrategies[3], kStrategies[4],
                                         kStrategies[5], kStrategies[6], kStrategies[7], kStrategies[8])),
    CaseName);

// Section 4.2: P1 (every active vertex's stored path is free and reaches outside Omega) re-verified against
// the world during the run; at the end P2 (no free edge joins an active and an inactive vertex) and
// Del^v = Del_|S(E) by brute force on every dual edge (end of Section 4.3). With check_invariants the core
// also checks each grid walk for the nearest bad ball and the nearest set-aside side against every entry.
class Invariants : public ::testing::TestWithParam<Strategy> {};

TEST_P(Invariants, HoldDuringAndAfterTheRun) {
  World w = LoadWorld("torus", 0.2);
  ProbeOptions opt = w.scenario.probe;
  opt.check_invariants = true;
  GetParam().ApplyTo(&opt);
  Prober prober(*w.device, opt);
  ASSERT_TRUE(prober.Initialize());
  int steps = 0;
  auto check_paths = [&]() {
    for (const Polyline& path : prober.ActivePaths()) {
      ASSERT_GE(path.size(), 2u);
      EXPECT_NEAR(opt.omega.SignedDistance(path.back()), 0.0, kBoundaryTolerance) << "path does not reach Omega's boundary";
      for (size_t k = 1; k < path.size(); ++k)
        ASSERT_FALSE(w.device->SegmentCrossesSurface(path[k - 1], path[k])) << "stored path not free";
    }
  };
  while (prober.Step()) {
    if (++steps % 25 == 0) check_paths();
  }
  ASSERT_EQ(prober.Snapshot().status, RunStatus::kConverged);
  check_paths();
  int mixed = 0, unsound = 0, missed_visible = 0, edges = 0;
  for (const VoronoiEdgeView& e : prober.VoronoiEdges()) {
    const bool crosses = e.meets_omega && MeetsSurface(w, e.a, e.b);
    if (e.a_active != e.b_active && !crosses) ++mixed;
    if (e.in_del_v && !crosses) ++unsound;
    if ((e.a_active || e.b_active) && crosses && !e.in_del_v) ++missed_visible;
    ++edges;
  }
  EXPECT_GT(edges, 0);
  EXPECT_EQ(mixed, 0) << "P2 violated: free edges between active and inactive vertices";
  EXPECT_EQ(unsound, 0) << "facets in Del^v whose dual edge does not meet S";
  EXPECT_EQ(missed_visible, 0) << "restricted facets with an active dual vertex missing from Del^v";
}

INSTANTIATE_TEST_SUITE_P(AllStrategies, Invariants, ::testing::ValuesIn(kStrategies),
                         [](const ::testing::TestParamInfo<Strategy>& info) { return info.param.name; });

// Issue 9: Costs::final_edges counts the current Voronoi edges that meet Omega with an active endpoint (as
// VoronoiEdges() reports them); each restricted facet's dual edge is one of them, and each needed a ray of its
// own, so the count lies between the output's facets and the rays cast.
TEST_P(Invariants, FinalEdgesLieBetweenTheFacetsAndTheProbes) {
  World w = LoadWorld("torus", 0.2);
  GetParam().ApplyTo(&w.scenario.probe);
  Prober prober(*w.device, w.scenario.probe);
  const ProbeResult r = prober.Run();
  ASSERT_EQ(r.status, RunStatus::kConverged) << r.message;
  int64_t edges = 0;
  for (const VoronoiEdgeView& e : prober.VoronoiEdges()) edges += e.meets_omega && (e.a_active || e.b_active);
  EXPECT_EQ(r.costs.final_edges, edges);
  EXPECT_GE(r.costs.final_edges, static_cast<int64_t>(r.mesh.triangles.size()));
  EXPECT_LE(r.costs.final_edges, r.costs.probes);
  EXPECT_EQ(prober.Snapshot().costs.final_edges, r.costs.final_edges);
  // A point probe answers every edge of every vertex it reaches.
  EXPECT_EQ(r.costs.unanswered_edges, 0);
}

// With epsilon < 0.05 epsilon_s the end of Section 4.3 proves Del^v = Del_|S(E): checked by brute force on
// every dual edge.
TEST(Prober, DelVEqualsRestrictedDelaunayInTheTheoryRange) {
  World w = LoadWorld("sphere", 0.045);  // epsilon_s = 1
  Prober prober(*w.device, w.scenario.probe);
  const ProbeResult r = prober.Run();
  ASSERT_EQ(r.status, RunStatus::kConverged);
  int mismatches = 0, restricted = 0;
  for (const VoronoiEdgeView& e : prober.VoronoiEdges()) {
    const bool crosses = e.meets_omega && MeetsSurface(w, e.a, e.b);
    restricted += crosses;
    mismatches += e.in_del_v != crosses;
  }
  EXPECT_EQ(restricted, r.costs.facets);
  EXPECT_EQ(mismatches, 0);
}

// Replaying the executed trajectory against the world finds no segment that crosses or touches S.
TEST_P(Invariants, TrajectoryIsFree) {
  World w = LoadWorld("two_spheres", 0.2);
  GetParam().ApplyTo(&w.scenario.probe);
  const ProbeResult r = Probe(*w.device, w.scenario.probe);
  ASSERT_EQ(r.status, RunStatus::kConverged) << r.message;
  int moves = 0;
  for (const TrajectoryEvent& e : r.trajectory) {
    if (e.kind != TrajectoryEvent::Kind::kMove) continue;
    ++moves;
    for (size_t k = 1; k < e.path.size(); ++k)
      ASSERT_FALSE(w.device->SegmentCrossesSurface(e.path[k - 1], e.path[k])) << "move " << moves;
  }
  EXPECT_GT(moves, 10);
  double length = 0.0;
  for (const TrajectoryEvent& e : r.trajectory)
    if (e.kind == TrajectoryEvent::Kind::kMove) length += PathLength(e.path);
  EXPECT_NEAR(length, r.costs.displacement_total, 1e-9 * length);
  EXPECT_NEAR(r.costs.displacement_detection + r.costs.displacement_positioning, r.costs.displacement_total,
              1e-9 * length);
}

// Issue 5: a head of radius r (with a proximity guard of r / 2) around a torus at a head-to-epsilon ratio
// where the point probe's plan would touch S: the prober enters vertices only with room ahead, travels only
// along segments the head has traversed, turns back where the guard stops a first traversal and inserts the
// surface points found there. The run keeps every guarantee and the head never touches S.
// A run of the torus for a head: closed, genus 1, no contact, every move free, Hausdorff within epsilon,
// replayed bitwise from its log (guarded stops included, as the viewer re-runs it).
double RaysPerSample(const ProbeResult& r) { return double(r.costs.probes) / double(r.costs.samples); }

// The analytic device of world w with a head of `head_radius` and a guard of half that.
sim::AnalyticDevice HeadDevice(const World& w, double head_radius) {
  sim::AnalyticDeviceOptions d;
  d.max_range = w.device->max_range();
  d.feature_size = w.scenario.probe.epsilon_s;
  d.object_bound = w.scenario.probe.omega;
  d.head_radius = head_radius;
  d.guard = 0.5 * head_radius;
  return sim::AnalyticDevice(w.shape, d);
}

ProbeResult ExpectHeadRun(double epsilon, double head_radius, const std::function<void(ProbeOptions*)>& configure = {}) {
  World w = LoadWorld("torus", epsilon);
  if (configure) configure(&w.scenario.probe);
  sim::AnalyticDevice head = HeadDevice(w, head_radius);
  const ProbeResult r = Probe(head, w.scenario.probe);
  EXPECT_EQ(r.status, RunStatus::kConverged) << r.message;
  const MeshTopology topo = AnalyzeTopology(r.mesh);
  EXPECT_TRUE(topo.closed_manifold()) << topo.Describe();
  EXPECT_TRUE(topo.consistently_oriented()) << topo.Describe();
  EXPECT_GT(SignedVolume(r.mesh), 0.0);  // outward
  EXPECT_EQ(topo.genus, std::vector<int>{1}) << topo.Describe();
  EXPECT_EQ(head.stats().contacts, 0);
  EXPECT_GT(head.stats().min_clearance, head_radius);
  EXPECT_EQ(r.costs.guarded_stops, head.stats().guarded_stops);
  for (const Vec3& v : r.mesh.vertices) EXPECT_LT(std::abs(head.DistanceEstimate(v)), kOnSurfaceTolerance);
  const std::vector<Vec3> dense = test::SampleSurface(*w.shape, w.scenario.probe.omega, kHausdorffSamples, 7);
  EXPECT_LE(test::HausdorffMeshToSurface(r.mesh, *w.shape), epsilon);
  EXPECT_LE(test::HausdorffSurfaceToMesh(dense, r.mesh), epsilon);
  // Executed moves (guarded stops included, as executed) add up to the displacement and never cross S.
  double length = 0.0;
  for (const TrajectoryEvent& e : r.trajectory) {
    if (e.kind != TrajectoryEvent::Kind::kMove) continue;
    length += PathLength(e.path);
    for (size_t k = 1; k < e.path.size(); ++k) EXPECT_FALSE(head.SegmentCrossesSurface(e.path[k - 1], e.path[k]));
  }
  EXPECT_NEAR(length, r.costs.displacement_total, 1e-9 * length);
  sim::ReplayDevice replay(sim::ProbeLog(r.trajectory), head.max_range(), head_radius);
  replay.SetMoveEnds(sim::MoveEnds(r.trajectory));
  const ProbeResult again = Probe(replay, w.scenario.probe);
  EXPECT_FALSE(replay.diverged()) << replay.divergence();
  EXPECT_EQ(again.samples, r.samples);
  EXPECT_EQ(again.mesh.triangles, r.mesh.triangles);
  EXPECT_EQ(again.costs.guarded_stops, r.costs.guarded_stops);
  EXPECT_EQ(again.costs.line_answers, r.costs.line_answers);
  EXPECT_EQ(r.costs.unanswered_edges, 0);
  return r;
}

// The initialization alone (Section 3.2's facet search, then the first tetrahedron) of `shape` at epsilon, seed
// `seed`, with a head of `head_radius`: the result so far and the head's device.
struct HeadStart {
  World w;
  std::unique_ptr<sim::AnalyticDevice> head;
  ProbeResult r;
};
HeadStart InitializeWithHead(const std::string& shape, double epsilon, uint64_t seed, double head_radius) {
  HeadStart s{LoadWorld(shape, epsilon), nullptr, {}};
  s.w.scenario.probe.seed = seed;
  s.head = std::make_unique<sim::AnalyticDevice>(HeadDevice(s.w, head_radius));
  Prober prober(*s.head, s.w.scenario.probe);
  EXPECT_TRUE(prober.Initialize()) << prober.Snapshot().message;
  s.r = prober.Snapshot();
  EXPECT_EQ(s.head->stats().contacts, 0);
  return s;
}

// A ray certifies a point's way, not a head's: the initialization's approach along its first ray, which here
// grazes the genus-2 surface (seed 16; a sweep of 300 starts, six shapes at 0.2 with heads of 0.02 and 0.05,
// found 8 that faulted so, on three shapes), brings S within the guard of a 0.02 head before the hit. The
// head's guard stops it, the head goes back the way it came and starts again elsewhere on Omega's boundary
// (before: a device fault). Measured: one guarded stop here.
TEST(ProberHead, InitializationSurvivesAGrazingApproach) {
  constexpr double kHead = 0.02;
  const HeadStart s = InitializeWithHead("genus2", 0.2, 16, kHead);
  EXPECT_GE(s.r.samples.size(), 4u);  // the first facet and the far hit of its dual line
  EXPECT_GE(s.head->stats().guarded_stops, 1);
  EXPECT_EQ(s.r.costs.guarded_stops, s.head->stats().guarded_stops);
  EXPECT_GT(s.head->stats().min_clearance, kHead);
  for (const TrajectoryEvent& e : s.r.trajectory)
    for (size_t k = 1; e.kind == TrajectoryEvent::Kind::kMove && k < e.path.size(); ++k)
      EXPECT_FALSE(s.head->SegmentCrossesSurface(e.path[k - 1], e.path[k]));
}

// The initialization's normal estimate reads the directions whose rays hit S near the first hit; a head stands
// three radii off S there, and between the two spheres (0.6 apart) with a 0.08 head its net of rays also hit
// the other sphere, which filled the gap the normal is read from: no small facet was found (7 of 25 starts
// failed so). A head now takes only hits within twice that standoff of the first hit.
TEST(ProberHead, InitializationReadsTheNormalOfTheNearSurface) {
  constexpr double kEpsilon = 0.2;
  const HeadStart s = InitializeWithHead("two_spheres", kEpsilon, 4, 0.08);
  ASSERT_GE(s.r.samples.size(), 4u);
  for (const Vec3& p : s.r.samples)
    EXPECT_LT(std::abs(s.head->DistanceEstimate(p)), kOnSurfaceTolerance) << p.transpose();
  // The first facet lies on the sphere of the first interior point, small (circumradius <= epsilon / 3, so
  // no side longer than 2 epsilon / 3).
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR((s.r.samples[k] - Vec3(0.8, 0, 0)).norm(), 0.5, 1e-9);
    EXPECT_LE((s.r.samples[k] - s.r.samples[(k + 1) % 3]).norm(), 2.0 * kEpsilon / 3.0);
  }
}

TEST(ProberHead, PlansAroundTheObjectForAHead) {
  const ProbeResult r = ExpectHeadRun(0.2, 0.02);
  // The run exercised both mechanisms.
  EXPECT_GT(r.costs.clearance_samples, 0);
  EXPECT_GT(r.costs.guarded_stops, 0);
  EXPECT_EQ(r.costs.shortcuts, 0);  // the paper's planner takes none
}

// Issue 9 with a head: the shortest planner's straight guarded shortcuts, nearest-first visits, reused lines
// and roots' far edges set aside (a head's device stands at the vertex it probes from, so only roots' edges
// can start far from it) keep every guarantee (ExpectHeadRun) and cut motion and rays. Measured on the torus
// at 0.2 with a head of 0.02 beside the paper's strategy: displacement per sample 13.95 -> 6.60 m, rays per
// sample 17.4 -> 13.6.
// fast_defer with nearest-first visits: the local strategy for a head with vertex casts
// (scenarios/mujoco_torus.yaml before line casts).
void FastDeferVisits(ProbeOptions* o) {
  kStrategies[7].ApplyTo(o);
  ASSERT_EQ(o->defer_beyond, 1.0);
  o->update_order = UpdateOrder::kNearestFirst;
}

// `better` moves less than max_motion_ratio and casts fewer than max_ray_ratio times `base` per sample.
void ExpectCheaperPerSample(const ProbeResult& base, const ProbeResult& better, double max_motion_ratio,
                            double max_ray_ratio) {
  const double move_base = base.costs.displacement_total / base.costs.samples;
  const double move_better = better.costs.displacement_total / better.costs.samples;
  EXPECT_LT(move_better, max_motion_ratio * move_base) << move_base << " -> " << move_better;
  EXPECT_LT(RaysPerSample(better), max_ray_ratio * RaysPerSample(base))
      << RaysPerSample(base) << " -> " << RaysPerSample(better);
}

TEST(ProberHead, LocalStrategiesCutAHeadsMotionAndRays) {
  constexpr double kMaxMotionRatio = 0.65, kMaxRayRatio = 0.9;  // measured 0.47 and 0.78
  const ProbeResult paper = ExpectHeadRun(0.2, 0.02);
  const ProbeResult fast = ExpectHeadRun(0.2, 0.02, FastDeferVisits);
  EXPECT_GT(fast.costs.shortcuts, 0);
  EXPECT_GT(fast.costs.deferred_sides, 0);
  EXPECT_GT(fast.costs.reused_answers, 0);
  ExpectCheaperPerSample(paper, fast, kMaxMotionRatio, kMaxRayRatio);
}

// Issue 5: a head 0.07 wide on a tube of radius 0.4 cannot enter many free Voronoi vertices; their edges
// are answered along their lines from points it reaches (without that: 54 boundary edges, genus -1).
TEST(ProberHead, AnswersTheEdgesOfVerticesNoHeadCanEnter) {
  const ProbeResult r = ExpectHeadRun(0.15, 0.07);
  EXPECT_GT(r.costs.line_answers, 100);
}

// Issue 9 with a head: line casts (fast_line_defer) move the head lazily. It enters no vertex; every edge is
// answered along its line from points it reaches by straight guarded hops, and it travels only along
// segments it has moved along before, so the guarantees hold (ExpectHeadRun: closed, genus 1, no contact,
// every move free, Hausdorff, replayed bitwise, no edge unanswered). The guard certifies the hops, so they
// cost no ray. Measured on the torus at 0.2 with a head of 0.02: 6.60 m per sample with vertex casts
// (fast_defer, eager), 1.71 m with line casts, at 11.1 rays per sample (13.6).
TEST(ProberHead, LineCastsMoveAHeadLazily) {
  constexpr double kMaxMotionRatio = 0.4, kMaxRayRatio = 0.95;  // measured 0.26 and 0.82
  const ProbeResult eager = ExpectHeadRun(0.2, 0.02, FastDeferVisits);
  const ProbeResult line = ExpectHeadRun(0.2, 0.02, [](ProbeOptions* o) { kStrategies[8].ApplyTo(o); });
  // No vertex is entered: a sample is inserted only where the guard stops a walk down a stored path.
  EXPECT_LT(line.costs.clearance_samples, eager.costs.clearance_samples);
  EXPECT_GT(line.costs.guarded_stops, 0);      // the guard stopped hops, which fell back
  EXPECT_GT(line.costs.deferred_sides, 0);
  ExpectCheaperPerSample(eager, line, kMaxMotionRatio, kMaxRayRatio);
}

// The wide head of AnswersTheEdgesOfVerticesNoHeadCanEnter under line casts: the guard stops many hops
// (39 measured), each falls back to another point of the line or to Omega's boundary, and every edge is
// answered.
TEST(ProberHead, LineCastsAnswerEveryEdgeForAWideHead) {
  const ProbeResult r = ExpectHeadRun(0.15, 0.07, [](ProbeOptions* o) { kStrategies[8].ApplyTo(o); });
  EXPECT_GT(r.costs.guarded_stops, 10);
}

// Line casts with a head where no hop answers an edge and the planner knows no way the head moved along to
// its vertex: the edge is answered from where its line crosses Omega's boundary or by walking down the
// vertex's stored path under the guard, the shorter first (torus at 0.2: eight and one with a 0.01 head;
// a side none answers is not tried again before the next insertion, and the surface point where the guard
// stopped a walk is inserted, as with vertex casts). Before that the 0.01 head's run never ended (its
// closure retried an unanswerable side) and the 0.05 head's left an edge unanswered and the mesh open.
TEST(ProberHead, LineCastsAnswerEdgesNoHopReaches) {
  const auto line = [](ProbeOptions* o) { kStrategies[8].ApplyTo(o); };
  for (double head : {0.01, 0.05}) {
    const ProbeResult r = ExpectHeadRun(0.2, head, line);
    EXPECT_GT(r.costs.line_answers, 0) << head;
  }
}

TEST(Prober, RunsAreBitwiseDeterministic) {
  World a = LoadWorld("ellipsoid", 0.15);
  World b = LoadWorld("ellipsoid", 0.15);
  const ProbeResult ra = Probe(*a.device, a.scenario.probe);
  const ProbeResult rb = Probe(*b.device, b.scenario.probe);
  EXPECT_EQ(ra.costs.samples, rb.costs.samples);
  EXPECT_EQ(ra.costs.probes, rb.costs.probes);
  EXPECT_EQ(ra.costs.probe_requests, rb.costs.probe_requests);
  EXPECT_EQ(ra.costs.displacement_total, rb.costs.displacement_total);
  EXPECT_EQ(ra.costs.voronoi_vertices_created, rb.costs.voronoi_vertices_created);
  ASSERT_EQ(ra.mesh.vertices.size(), rb.mesh.vertices.size());
  for (size_t k = 0; k < ra.mesh.vertices.size(); ++k) EXPECT_EQ(ra.mesh.vertices[k], rb.mesh.vertices[k]);
  EXPECT_EQ(ra.mesh.triangles, rb.mesh.triangles);
}

// Issue 9: the line casts are deterministic too, and they cut motion (ellipsoid at 0.15: 30.8 -> 18.9
// displacement/(N eps) beside nearest + shortest), at the price of extra rays.
TEST(Prober, LineCastsAreDeterministicAndCutMotion) {
  constexpr double kMaxMotionRatio = 0.8;  // line / vertex displacement per sample, measured 0.63
  World a = LoadWorld("ellipsoid", 0.15);
  World b = LoadWorld("ellipsoid", 0.15);
  World v = LoadWorld("ellipsoid", 0.15);
  for (World* w : {&a, &b, &v}) {
    w->scenario.probe.order = RefineOrder::kNearestWithinFactor;
    w->scenario.probe.planner = Planner::kShortestKnownFree;
  }
  a.scenario.probe.cast_from = b.scenario.probe.cast_from = CastFrom::kLine;
  const ProbeResult ra = Probe(*a.device, a.scenario.probe);
  const ProbeResult rb = Probe(*b.device, b.scenario.probe);
  const ProbeResult rv = Probe(*v.device, v.scenario.probe);
  ASSERT_EQ(ra.status, RunStatus::kConverged) << ra.message;
  ASSERT_EQ(rv.status, RunStatus::kConverged) << rv.message;
  EXPECT_EQ(ra.costs.probes, rb.costs.probes);
  EXPECT_EQ(ra.costs.displacement_total, rb.costs.displacement_total);
  EXPECT_EQ(ra.mesh.vertices, rb.mesh.vertices);
  EXPECT_EQ(ra.mesh.triangles, rb.mesh.triangles);
  const double per_sample_line = ra.costs.displacement_total / ra.costs.samples;
  const double per_sample_vertex = rv.costs.displacement_total / rv.costs.samples;
  EXPECT_LT(per_sample_line, kMaxMotionRatio * per_sample_vertex);
  EXPECT_GT(ra.costs.probes * rv.costs.samples, rv.costs.probes * ra.costs.samples) << "no extra rays: no hops?";
}

// The issue-9 saving tests: the run converged to a closed genus-1 mesh.
void ExpectClosedTorus(const ProbeResult& r) {
  ASSERT_EQ(r.status, RunStatus::kConverged) << r.message;
  const MeshTopology topo = AnalyzeTopology(r.mesh);
  EXPECT_TRUE(topo.closed_manifold()) << topo.Describe();
  EXPECT_EQ(topo.genus, std::vector<int>{1});
}

// Issue 9: reuse_lines answers PROBE(e) from earlier rays along e's line and saves rays (torus at 0.15 on
// the paper's strategy: 22 %); a reused hit may be another point of S on the edge, so samples may differ.
TEST(Prober, ReusedLinesSaveRays) {
  constexpr double kMinSaving = 0.15;  // measured 0.22 at 0.1 and 0.15
  World a = LoadWorld("torus", 0.15);
  World b = LoadWorld("torus", 0.15);
  b.scenario.probe.reuse_lines = true;
  const ProbeResult ra = Probe(*a.device, a.scenario.probe);
  const ProbeResult rb = Probe(*b.device, b.scenario.probe);
  ExpectClosedTorus(rb);
  EXPECT_GT(rb.costs.reused_answers, 0);
  EXPECT_EQ(ra.costs.reused_answers, 0);
  EXPECT_LT(RaysPerSample(rb), (1.0 - kMinSaving) * RaysPerSample(ra));
  EXPECT_GE(rb.costs.probes, rb.costs.final_edges);
}

// Issue 9: defer_beyond sets aside the sides whose ray would start far from the device and serves them
// nearest first later; most are cut away by the next samples first. Measured on the torus at 0.15 with line
// casts and reuse, a ray worth 0.75 epsilon in both: displacement per sample 3.13 -> 1.20 m (-62 %), rays per
// sample 25.8 -> 19.0 (-26 %), deferring beyond 0.625 epsilon; the mesh keeps every guarantee (ReferenceShapes,
// Invariants under fast_defer and fast_line_defer).
TEST(Prober, DeferringFarSidesSavesMotionAndRays) {
  constexpr double kMinMotionSaving = 0.5, kMinRaySaving = 0.08;
  World a = LoadWorld("torus", 0.15);
  World b = LoadWorld("torus", 0.15);
  kStrategies[6].ApplyTo(&a.scenario.probe);  // fast_line_reuse
  kStrategies[8].ApplyTo(&b.scenario.probe);  // fast_line_defer: the same, deferring beyond 0.625 epsilon
  a.scenario.probe.ray_cost = b.scenario.probe.ray_cost;  // only the deferral differs
  ASSERT_EQ(b.scenario.probe.defer_beyond, kMeasuredLineDeferBeyond);
  const ProbeResult ra = Probe(*a.device, a.scenario.probe);
  const ProbeResult rb = Probe(*b.device, b.scenario.probe);
  ASSERT_EQ(ra.status, RunStatus::kConverged) << ra.message;
  ExpectClosedTorus(rb);
  EXPECT_EQ(ra.costs.deferred_sides, 0);
  EXPECT_GT(rb.costs.deferred_sides, 0);
  EXPECT_EQ(rb.costs.unanswered_edges, 0);
  // Sides whose edge a ray from the other end answered while they were set aside leave the pool then, not by
  // a search (Invariants checks Del^v at the end by brute force).
  EXPECT_GT(rb.costs.answered_while_set_aside, rb.costs.deferred_sides / 10);
  EXPECT_LT(rb.costs.answered_while_set_aside, rb.costs.deferred_sides);
  const double move_a = ra.costs.displacement_total / ra.costs.samples;
  const double move_b = rb.costs.displacement_total / rb.costs.samples;
  EXPECT_LT(move_b, (1.0 - kMinMotionSaving) * move_a) << move_a << " -> " << move_b;
  EXPECT_LT(RaysPerSample(rb), (1.0 - kMinRaySaving) * RaysPerSample(ra))
      << RaysPerSample(ra) << " -> " << RaysPerSample(rb);
  // Bitwise reproducible.
  World c = LoadWorld("torus", 0.15);
  kStrategies[8].ApplyTo(&c.scenario.probe);
  const ProbeResult rc = Probe(*c.device, c.scenario.probe);
  EXPECT_EQ(rc.samples, rb.samples);
  EXPECT_EQ(rc.costs.displacement_total, rb.costs.displacement_total);
}

// Issue 9: serve_candidates, from the nearest stored side alone (1) to the most compared (64), changes only
// which set-aside side is served next: every run keeps the guarantees, and check_invariants compares each
// choice with a scan of the whole pool.
TEST(Prober, ServeCandidatesKeepTheGuarantees) {
  for (const int n : {1, kMaxServeCandidates}) {
    World w = LoadWorld("torus", 0.2);
    kStrategies[8].ApplyTo(&w.scenario.probe);  // fast_line_defer
    w.scenario.probe.serve_candidates = n;
    w.scenario.probe.check_invariants = true;
    const ProbeResult r = Probe(*w.device, w.scenario.probe);
    ExpectClosedTorus(r);
    EXPECT_GT(r.costs.deferred_sides, 0);
    EXPECT_EQ(r.costs.unanswered_edges, 0);
    // Most far searches are answered from the far cache, each checked (check_invariants) against a scan of
    // the whole pool; the rest walk it.
    EXPECT_GT(r.costs.far_cache_answers, r.costs.far_searches / 2) << n;
    EXPECT_LT(r.costs.far_cache_answers, r.costs.far_searches) << n;
  }
}

TEST(Prober, SeedChangesTheRunNotTheTopology) {
  World a = LoadWorld("sphere", 0.3);
  World b = LoadWorld("sphere", 0.3);
  b.scenario.probe.seed = 12345;
  const ProbeResult ra = Probe(*a.device, a.scenario.probe);
  const ProbeResult rb = Probe(*b.device, b.scenario.probe);
  EXPECT_NE(ra.samples.front(), rb.samples.front());
  EXPECT_EQ(AnalyzeTopology(ra.mesh).genus, AnalyzeTopology(rb.mesh).genus);
}

TEST(ProberBadInput, InvalidOptionsAreRejectedBeforeProbing) {
  World w = LoadWorld("sphere", 0.3);
  ProbeOptions opt = w.scenario.probe;
  opt.epsilon = 0.0;
  EXPECT_THROW(Probe(*w.device, opt), std::invalid_argument);
  opt = w.scenario.probe;
  opt.epsilon = -1.0;
  EXPECT_THROW(Probe(*w.device, opt), std::invalid_argument);
  opt = w.scenario.probe;
  opt.cast_from = CastFrom::kLine;  // needs the lazy motion of Planner::kShortestKnownFree
  try {
    Probe(*w.device, opt);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("strategy.cast_from"), std::string::npos) << e.what();
  }
  for (const int bad : {0, kMaxServeCandidates + 1}) {
    opt = w.scenario.probe;
    opt.serve_candidates = bad;
    try {
      Probe(*w.device, opt);
      FAIL() << "no exception";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("strategy.serve_candidates must be 1 to 64"), std::string::npos) << e.what();
    }
  }
  opt = w.scenario.probe;
  opt.interior_points[0].point = Vec3(5, 0, 0);  // outside Omega
  try {
    Probe(*w.device, opt);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("interior_points.sphere"), std::string::npos) << e.what();
  }
  EXPECT_EQ(w.device->stats().casts, 0);
}

TEST(ProberBadInput, InteriorPointOutsideTheObjectIsInvalidInput) {
  World w = LoadWorld("sphere", 0.3);
  ProbeOptions opt = w.scenario.probe;
  opt.interior_points[0].point = Vec3(1.2, 0, 0);  // inside Omega, outside the object
  const ProbeResult r = Probe(*w.device, opt);
  EXPECT_EQ(r.status, RunStatus::kInvalidInput);
  EXPECT_NE(r.message.find("not inside the object"), std::string::npos) << r.message;
}

// A point just outside the object, where the first ray still hits S before reaching it: only the finished
// mesh can tell that it lies in no object.
TEST(ProberBadInput, InteriorPointJustOutsideTheObjectIsInvalidInput) {
  World w = LoadWorld("sphere", 0.2);
  ProbeOptions opt = w.scenario.probe;
  opt.interior_points[0].point = Vec3(0, 0, 1.3);
  const ProbeResult r = Probe(*w.device, opt);
  EXPECT_EQ(r.status, RunStatus::kInvalidInput) << r.message;
  EXPECT_NE(r.message.find("sphere"), std::string::npos) << r.message;
}

// An uncertified run cannot tell a wrong interior point from an epsilon too coarse to mesh its object: the
// message says both; a certified run's says only the first.
TEST(ProberBadInput, AnUnmeshedObjectOfAnUncertifiedRunNamesEpsilon) {
  World w = LoadWorld("sphere", 0.2);
  ProbeOptions opt = w.scenario.probe;
  opt.interior_points[0].point = Vec3(0, 0, 1.3);  // outside the unit sphere, its first ray hits S
  const ProbeResult r = Probe(*w.device, opt);
  ASSERT_FALSE(r.certified);
  EXPECT_EQ(r.status, RunStatus::kInvalidInput) << r.message;
  EXPECT_NE(r.message.find("a smaller epsilon may mesh it"), std::string::npos) << r.message;
  World v = LoadWorld("sphere", 0.08);
  opt = v.scenario.probe;
  opt.interior_points[0].point = Vec3(0, 0, 1.3);
  const ProbeResult s = Probe(*v.device, opt);
  // Below Section 3.2's bound (invalid input, so not certified either): the point is wrong, epsilon is not.
  ASSERT_LT(opt.epsilon, 0.091 * opt.epsilon_s);
  EXPECT_FALSE(s.certified);
  EXPECT_EQ(s.status, RunStatus::kInvalidInput) << s.message;
  EXPECT_EQ(s.message.find("smaller epsilon"), std::string::npos) << s.message;
}

// Section 6: a component's first facet may lie where the refinement finds no bad ball (its dual edge crosses
// the small sphere twice and the first hit is the near one: hidden_three, seed 2, the shipped line casts, the
// third sphere kept its three samples and was reported unmeshed). A component still unmeshed after a first facet
// was inserted is sought again from other points of Omega's boundary, whose rays hit its far side.
// Before, at the scenes' own epsilons, seeds 1-40, the line casts left a sphere so in 12 hidden_three runs and 4
// two_spheres runs (the paper's strategy in none).
TEST(ProberComponents, AComponentLeftWithItsFirstFacetIsSoughtAgain) {
  const struct {
    const char* scene;
    double epsilon;
    uint64_t seed;
    int objects;
  } cases[] = {{"hidden_three", 0.12, 2, 3}, {"two_spheres", 0.1, 3, 2}};
  for (const auto& k : cases) {
    World w = LoadWorld(k.scene, k.epsilon);
    kStrategies[std::size(kStrategies) - 1].ApplyTo(&w.scenario.probe);
    w.scenario.probe.seed = k.seed;
    const ProbeResult r = Probe(*w.device, w.scenario.probe);
    ASSERT_EQ(r.status, RunStatus::kConverged) << k.scene << ": " << r.message;
    for (const ComponentReport& c : r.components) {
      EXPECT_TRUE(c.meshed) << k.scene << " " << c.name;
      EXPECT_GT(c.samples, 20) << k.scene << " " << c.name;
      EXPECT_EQ(c.genus, 0) << k.scene << " " << c.name;
    }
    const MeshTopology topo = AnalyzeTopology(r.mesh);
    EXPECT_TRUE(topo.closed_manifold()) << k.scene << ": " << topo.Describe();
    EXPECT_EQ(topo.components, k.objects) << k.scene << ": " << topo.Describe();
  }
}

// ProbeOptions::manifold: far beyond Section 3.2's bound the refinement may end with no bad ball and Del^v
// pinched or torn: the tanglecube at 0.5 (a non-manifold edge), the chair at 0.5 (boundary and non-manifold
// edges), two spheres 0.2 apart at 0.5 (joined at a vertex). Refining the balls of the facets around the
// defects closes them, each object with its own genus. Without the rounds every case stays open (that is what
// the cases exercise).
TEST(ProberManifold, APinchedOrTornMeshIsRefinedUntilClosed) {
  const struct {
    const char* scene;
    uint64_t seed;
    std::vector<int> genus;  // per component, sorted
  } cases[] = {{"tanglecube", 1, {5}}, {"chair", 1, {3}}, {"narrow_gap", 1, {0, 0}}};
  for (const auto& k : cases) {
    for (const Strategy& strategy : {kStrategies[0], kStrategies[std::size(kStrategies) - 1]}) {
      const std::string what = std::string(k.scene) + " " + strategy.name;
      World w = LoadWorld(k.scene, 0.5);
      strategy.ApplyTo(&w.scenario.probe);
      w.scenario.probe.seed = k.seed;
      ProbeOptions off = w.scenario.probe;
      off.manifold = false;
      const ProbeResult open = Probe(*w.device, off);
      ASSERT_EQ(open.status, RunStatus::kConverged) << what << ": " << open.message;
      EXPECT_FALSE(AnalyzeTopology(open.mesh).closed_manifold()) << what;
      EXPECT_EQ(open.costs.manifold_rounds, 0) << what;

      const ProbeResult r = Probe(*w.device, w.scenario.probe);
      ASSERT_EQ(r.status, RunStatus::kConverged) << what << ": " << r.message;
      const MeshTopology topo = AnalyzeTopology(r.mesh);
      EXPECT_TRUE(topo.closed_manifold()) << what << ": " << topo.Describe();
      EXPECT_TRUE(topo.consistently_oriented()) << what << ": " << topo.Describe();
      std::vector<int> genus = topo.genus;
      std::sort(genus.begin(), genus.end());
      EXPECT_EQ(genus, k.genus) << what << ": " << topo.Describe();
      for (const TriMesh& part : SplitComponents(r.mesh)) EXPECT_GT(SignedVolume(part), 0.0) << what;
      for (const Vec3& v : r.mesh.vertices)
        ASSERT_LT(std::abs(w.device->DistanceEstimate(v)), kOnSurfaceTolerance) << what << " " << v.transpose();
      EXPECT_GE(r.costs.manifold_rounds, 1) << what;
      EXPECT_LE(r.costs.manifold_rounds, kManifoldRounds) << what;
      EXPECT_GE(r.costs.manifold_samples, 1) << what;
      // The run up to the first round is the run without them: only samples are added.
      EXPECT_GE(r.costs.samples, open.costs.samples + r.costs.manifold_samples) << what;
      EXPECT_EQ(std::vector<Vec3>(r.samples.begin(), r.samples.begin() + open.samples.size()), open.samples) << what;
      EXPECT_EQ(w.device->stats().contacts, 0) << what;
    }
  }
}

TEST(ProberBadInput, OmegaThatDoesNotContainTheObjectIsADeviceFault) {
  World w = LoadWorld("sphere", 0.3);
  ProbeOptions opt = w.scenario.probe;
  opt.omega.radius = 0.9;  // the unit sphere sticks out of Omega: the first probe starts inside the object
  const ProbeResult r = Probe(*w.device, opt);
  EXPECT_EQ(r.status, RunStatus::kDeviceFault);
  EXPECT_FALSE(r.message.empty());
}

TEST(Prober, EpsilonOutsideTheTheoryRunsUncertified) {
  World w = LoadWorld("sphere", 0.3);  // 0.3 >= 0.091 * epsilon_s = 0.091
  const ProbeResult r = Probe(*w.device, w.scenario.probe);
  EXPECT_EQ(r.status, RunStatus::kConverged);
  EXPECT_FALSE(r.certified);
  World v = LoadWorld("sphere", 0.08);
  const ProbeResult done = Probe(*v.device, v.scenario.probe);
  EXPECT_EQ(done.status, RunStatus::kConverged);
  EXPECT_TRUE(done.certified);
  // Stopped by a budget, a run below the bound is not certified either: the guarantees are a finished run's.
  ProbeOptions opt = v.scenario.probe;
  opt.budgets.max_samples = 10;
  const ProbeResult stopped = Probe(*v.device, opt);
  EXPECT_EQ(stopped.status, RunStatus::kBudgetExhausted);
  EXPECT_FALSE(stopped.certified);
  // Refined to the end, then found invalid (two interior points in the one object): not certified either.
  opt = v.scenario.probe;
  opt.interior_points.push_back({"second", Vec3(0.5, 0.0, 0.0)});
  const ProbeResult shared = Probe(*v.device, opt);
  EXPECT_EQ(shared.status, RunStatus::kInvalidInput) << shared.message;
  EXPECT_FALSE(shared.certified);
}

TEST(Prober, BudgetsEndTheRunWithPartialOutput) {
  World w = LoadWorld("torus", 0.1);
  ProbeOptions opt = w.scenario.probe;
  opt.budgets.max_samples = 40;
  ProbeResult r = Probe(*w.device, opt);
  EXPECT_EQ(r.status, RunStatus::kBudgetExhausted);
  EXPECT_EQ(r.costs.samples, 40);
  EXPECT_GT(r.mesh.triangles.size(), 0u);
  EXPECT_NE(r.message.find("sample budget"), std::string::npos);
  opt = w.scenario.probe;
  opt.budgets.max_probes = 300;
  r = Probe(*w.device, opt);
  EXPECT_EQ(r.status, RunStatus::kBudgetExhausted);
  EXPECT_LE(r.costs.probes, 300);
  opt = w.scenario.probe;
  opt.budgets.max_displacement = 50.0;
  r = Probe(*w.device, opt);
  EXPECT_EQ(r.status, RunStatus::kBudgetExhausted);
}

}  // namespace
}  // namespace shapeprobe
