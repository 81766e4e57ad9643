// sim/replay_history.h through sim/replay.h: a real run of the torus is written as a run directory; the
// replay's Del^v and active Voronoi graph at intermediate events are compared with a direct Prober run
// stepped the same number of times. Also: going back, memory that grows linearly, the fallback when the
// re-run diverges.
#include "sim/replay_history.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/prober_state.h"
#include "sim/analytic_device.h"
#include "sim/implicit_shape.h"
#include "sim/replay.h"
#include "sim/run_writer.h"
#include "sim/scenario.h"

namespace shapeprobe::sim {
namespace {

namespace fs = std::filesystem;

constexpr double kRadiusSlack = 1e-9;        // [m] a ball is at least as wide as its facet's circumcircle
constexpr double kMinBallsFound = 0.95;      // [-] Del^v facets whose ball centre the log must give
constexpr size_t kLinearBytesPerSample = 16384;  // [B] a bound that storing whole states per step (~9 MB here) breaks

Scenario Torus() {
  return LoadScenario(std::string(SHAPEPROBE_SOURCE_DIR) + "/scenarios/torus.yaml", {"epsilon=0.25"});
}

// The app's device for an analytic scenario (apps/device_factory.cc): what the run directory records.
AnalyticDevice MakeDevice(const Scenario& s) {
  AnalyticDeviceOptions d;
  d.max_range = 2.0 * s.probe.omega.Inflated(s.probe.standoff).CircumRadius();
  d.feature_size = s.probe.epsilon_s;
  d.object_bound = s.probe.omega;
  return AnalyticDevice(ImplicitShape::Compile(s.world.shape), d);
}

using Triangles = std::vector<std::array<int, 3>>;

Triangles Sorted(Triangles t) {
  for (auto& x : t) std::rotate(x.begin(), std::min_element(x.begin(), x.end()), x.end());
  std::sort(t.begin(), t.end());
  return t;
}

Triangles Shown(const ReplayState& s) {
  Triangles t;
  for (const ShownFacet& f : s.facets) t.push_back(f.samples);
  return Sorted(t);
}

// Del^v of a Prober as sample-index triangles, oriented outward.
Triangles Direct(const Prober& prober, int64_t* position) {
  const ProbeResult r = prober.Snapshot();
  *position = static_cast<int64_t>(r.trajectory.size());
  Triangles t;
  for (const auto& tri : r.mesh.triangles)
    t.push_back({r.mesh_sample_index[tri[0]], r.mesh_sample_index[tri[1]], r.mesh_sample_index[tri[2]]});
  return Sorted(t);
}

size_t ActiveEdges(const Prober& prober) {
  size_t n = 0;
  for (const VoronoiEdgeView& e : prober.VoronoiEdges()) n += e.meets_omega && (e.a_active || e.b_active);
  return n;
}

class ReplayHistoryTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("shapeprobe_replay_history_test_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    scenario_ = new Scenario(Torus());
    AnalyticDevice device = MakeDevice(*scenario_);
    const ProbeResult result = Probe(device, scenario_->probe);
    ASSERT_EQ(result.status, RunStatus::kConverged);
    WriteRunDirectory(dir_->string(), *scenario_, result);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete scenario_;
  }
  static fs::path* dir_;
  static Scenario* scenario_;
};
fs::path* ReplayHistoryTest::dir_ = nullptr;
Scenario* ReplayHistoryTest::scenario_ = nullptr;

// A run directory written before the manifold rounds has no `manifold` key: it is re-run as it ran, without
// them. Two spheres 0.2 apart at epsilon 0.25, seed 24, end pinched at a vertex; with the rounds the re-run
// would go on past the end of the log (which the history takes for a run stopped inside its last step).
TEST(ReplayHistoryOldRuns, ARunWithoutTheManifoldKeyIsReRunWithoutTheRounds) {
  const fs::path dir = fs::temp_directory_path() / ("shapeprobe_replay_old_run_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  Scenario s = LoadScenario(std::string(SHAPEPROBE_SOURCE_DIR) + "/scenarios/narrow_gap.yaml",
                            {"epsilon=0.25", "seed=24", "manifold=false"});
  AnalyticDevice device = MakeDevice(s);
  const ProbeResult result = Probe(device, s.probe);
  ASSERT_EQ(result.status, RunStatus::kConverged);
  ASSERT_EQ(result.costs.manifold_rounds, 0);
  WriteRunDirectory(dir.string(), s, result);
  const fs::path metrics = dir / kMetricsFile;
  nlohmann::ordered_json m = nlohmann::ordered_json::parse(std::ifstream(metrics));
  ASSERT_TRUE(m["scenario"].contains("manifold"));
  m["scenario"].erase("manifold");
  std::ofstream(metrics) << m.dump(2) << "\n";

  RunData run = LoadRunDirectory(dir.string());
  ASSERT_TRUE(run.scenario.has_value()) << run.scenario_problem;
  EXPECT_FALSE(run.scenario->probe.manifold);
  Replay replay(std::move(run));
  const int64_t end = static_cast<int64_t>(replay.run().events.size());
  const ReplayState state = replay.StateAt(end);
  EXPECT_TRUE(state.core_exact) << replay.core_note();
  EXPECT_EQ(state.samples, static_cast<int64_t>(result.samples.size()));
  fs::remove_all(dir);
}

TEST_F(ReplayHistoryTest, DelVAndVoronoiGraphAtIntermediateEventsEqualADirectProberRun) {
  Replay replay(LoadRunDirectory(dir_->string()));
  const int64_t n_samples = static_cast<int64_t>(replay.run().samples.size());
  ASSERT_GT(n_samples, 40);

  AnalyticDevice device = MakeDevice(*scenario_);
  Prober prober(device, scenario_->probe);
  ASSERT_TRUE(prober.Initialize());
  int64_t position = 0;
  Triangles expected = Direct(prober, &position);
  ReplayState state = replay.StateAt(position);
  ASSERT_TRUE(state.core_exact) << replay.core_note();
  EXPECT_EQ(state.core_position, position);
  EXPECT_EQ(Shown(state), expected);  // after initialization
  EXPECT_TRUE(replay.StateAt(position - 1).facets.empty());  // the core was still initializing
  EXPECT_EQ(replay.StateAt(position - 1).core_position, -1);

  int steps = 0;
  for (const int target : {5, 25, 60}) {
    while (steps < target && prober.Step()) ++steps;
    ASSERT_EQ(steps, target);
    const int64_t before = position;
    expected = Direct(prober, &position);
    state = replay.StateAt(position);
    ASSERT_TRUE(state.core_exact) << replay.core_note();
    EXPECT_EQ(state.core_position, position);
    EXPECT_EQ(state.samples, static_cast<int64_t>(prober.Snapshot().samples.size()));
    EXPECT_EQ(Shown(state), expected) << "after " << target << " steps (event " << position << ")";
    EXPECT_EQ(state.voronoi.size(), ActiveEdges(prober)) << "after " << target << " steps";
    EXPECT_FALSE(state.voronoi.empty());
    // One event earlier the step was not complete: an earlier state of the core is shown.
    const ReplayState mid = replay.StateAt(position - 1);
    EXPECT_LT(mid.core_position, position);
    EXPECT_GE(mid.core_position, before);
    EXPECT_NE(Shown(mid), expected);
  }

  // Every ball the log gives is at least as wide as its facet's circumcircle; nearly all are found.
  int known = 0;
  for (const ShownFacet& f : state.facets) {
    if (!f.ball_known) continue;
    ++known;
    const auto& e = replay.run().samples;
    EXPECT_GE(f.radius + kRadiusSlack, Circumradius(e[f.samples[0]], e[f.samples[1]], e[f.samples[2]]));
  }
  EXPECT_GE(known, kMinBallsFound * static_cast<double>(state.facets.size()));
  EXPECT_GT(state.bad_facets, 0);  // mid-run, bad balls are still queued
}

TEST_F(ReplayHistoryTest, EndEqualsTheFinalMeshAndGoingBackGivesTheSameStates) {
  Replay replay(LoadRunDirectory(dir_->string()));
  const int64_t middle = replay.size() / 2;
  const ReplayState first = replay.StateAt(middle);
  ASSERT_TRUE(first.core_exact) << replay.core_note();
  const int64_t steps_then = replay.history()->steps();

  const ReplayState end = replay.StateAt(replay.size());
  ASSERT_TRUE(end.core_exact) << replay.core_note();
  EXPECT_GT(replay.history()->steps(), steps_then);  // computed lazily: only now up to the end
  Triangles final_mesh;
  for (const auto& t : replay.run().mesh.triangles) {
    std::array<int, 3> s;
    for (int k = 0; k < 3; ++k) {
      const Vec3& v = replay.run().mesh.vertices[t[k]];
      s[k] = static_cast<int>(std::find(replay.run().samples.begin(), replay.run().samples.end(), v) -
                              replay.run().samples.begin());
    }
    final_mesh.push_back(s);
  }
  EXPECT_EQ(Shown(end), Sorted(final_mesh));
  EXPECT_EQ(end.bad_facets, 0);  // converged: every ball of Del^v is good, by its true radius

  const ReplayState again = replay.StateAt(middle);  // undoes the recorded changes
  EXPECT_EQ(Shown(again), Shown(first));
  ASSERT_EQ(again.voronoi.size(), first.voronoi.size());
  for (size_t k = 0; k < first.voronoi.size(); ++k) {
    EXPECT_EQ(again.voronoi[k].a, first.voronoi[k].a);
    EXPECT_EQ(again.voronoi[k].b, first.voronoi[k].b);
  }
  EXPECT_EQ(replay.core_note(), "");

  const size_t samples = replay.run().samples.size();
  EXPECT_LT(replay.history()->memory_bytes(), kLinearBytesPerSample * samples)
      << replay.history()->memory_bytes() << " B for " << samples << " samples";
}

TEST_F(ReplayHistoryTest, RecordingEveryKthStepKeepsTheLastState) {
  ReplayOptions options;
  options.max_recorded_steps = 40;  // 173 samples: every 5th step
  Replay replay(LoadRunDirectory(dir_->string()), options);
  Replay full(LoadRunDirectory(dir_->string()));
  const ReplayState end = replay.StateAt(replay.size());
  ASSERT_TRUE(end.core_exact) << replay.core_note();
  EXPECT_LE(replay.history()->steps(), 45);
  EXPECT_EQ(Shown(end), Shown(full.StateAt(full.size())));
  EXPECT_EQ(end.bad_facets, 0);
  // Each recorded state is one of the full history's.
  const int64_t middle = replay.history()->step_positions()[replay.history()->steps() / 2];
  EXPECT_EQ(Shown(replay.StateAt(middle)), Shown(full.StateAt(middle)));
}

TEST_F(ReplayHistoryTest, ARunThatDoesNotReplayFallsBackToTheApproximationWithANote) {
  // Another seed in the recorded scenario: the first ray of the re-run is not the log's.
  const fs::path copy = *dir_ / "tampered";
  fs::create_directories(copy);
  for (const char* f : {"mesh.off", "samples.xyz", "trajectory.jsonl"}) fs::copy_file(*dir_ / f, copy / f);
  std::ifstream in(*dir_ / "metrics.json");
  std::stringstream text;
  text << in.rdbuf();
  std::string metrics = text.str();
  const size_t scenario = metrics.find("\"scenario\": {");
  ASSERT_NE(scenario, std::string::npos);
  const size_t seed = metrics.find("\"seed\": ", scenario);
  ASSERT_NE(seed, std::string::npos);
  metrics.insert(seed + 8, 1, '7');  // "seed": 1 -> "seed": 71
  std::ofstream(copy / "metrics.json") << metrics;

  Replay replay(LoadRunDirectory(copy.string()));
  ASSERT_TRUE(replay.run().scenario.has_value()) << replay.run().scenario_problem;
  const ReplayState end = replay.StateAt(replay.size());
  EXPECT_FALSE(end.core_exact);
  EXPECT_TRUE(end.voronoi.empty());
  EXPECT_EQ(end.facets.size(), replay.run().mesh.triangles.size());  // the approximation at the end
  EXPECT_NE(replay.core_note().find("diverged"), std::string::npos) << replay.core_note();
  fs::remove_all(copy);
}

}  // namespace
}  // namespace shapeprobe::sim
