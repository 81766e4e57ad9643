// sim/replay.h: loading run directories (good, partial, missing, corrupt), the event cursor, the state at an
// event, facet appearance and colour, layers, playback. The run directories are tiny and hand-written.
#include "sim/replay.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "sim/cost_plot.h"

namespace shapeprobe::sim {
namespace {

namespace fs = std::filesystem;

constexpr double kTight = 1e-12;  // [m] exact arithmetic on small numbers

// A tetrahedron run: 4 samples on the unit axes, 2 moves, 3 probes (one miss), 4 sample events.
//   events: 0 move, 1 probe(hit a), 2 sample a, 3 sample b, 4 sample c, 5 move, 6 probe(miss), 7 probe(hit d),
//           8 sample d
constexpr const char* kTrajectory =
    R"({"kind":"move","motion":"initialization","path":[[3,0,0],[2,0,0]]})" "\n"
    R"({"kind":"probe","origin":[2,0,0],"dir":[-1,0,0],"hit":true,"distance":1,"point":[1,0,0]})" "\n"
    R"({"kind":"sample","point":[1,0,0],"radius":0})" "\n"
    R"({"kind":"sample","point":[0,1,0],"radius":0})" "\n"
    R"({"kind":"sample","point":[0,0,1],"radius":0})" "\n"
    R"({"kind":"move","motion":"positioning","path":[[2,0,0],[2,2,0],[0,0,-2]]})" "\n"
    R"({"kind":"probe","origin":[0,0,-2],"dir":[1,0,0],"hit":false,"distance":0,"point":[0,0,0]})" "\n"
    R"({"kind":"probe","origin":[0,0,-2],"dir":[0,0,1],"hit":true,"distance":1.5,"point":[0,0,-0.5]})" "\n"
    R"({"kind":"sample","point":[0,0,-0.5],"radius":0.9})" "\n";
constexpr const char* kSamples = "1 0 0\n0 1 0\n0 0 1\n0 0 -0.5\n";
// Facets: abc (circumradius sqrt(2/3) = 0.816), abd, bcd... as an OFF (vertices in another order than E).
constexpr const char* kMesh =
    "OFF\n4 4 0\n0 0 -0.5\n1 0 0\n0 1 0\n0 0 1\n3 1 2 3\n3 0 2 1\n3 0 3 2\n3 0 1 3\n";

std::string Metrics(bool partial, int64_t events = 9, int64_t samples = 4, int64_t probes = 3,
                    const std::string& scenario = "") {
  return std::string("{\"format\":\"shapeprobe-metrics\",\"format_version\":1,\"name\":\"tiny\",\"status\":\"") +
         (partial ? "budget_exhausted" : "converged") + "\",\"message\":\"" + (partial ? "max_samples" : "") +
         "\",\"partial\":" + (partial ? "true" : "false") + ",\"epsilon\":0.7,\"samples\":" +
         std::to_string(samples) + ",\"probes\":" + std::to_string(probes) +
         ",\"displacement\":{\"total\":6.0,\"detection\":0,\"positioning\":6.0},\"trajectory_events\":" +
         std::to_string(events) + (scenario.empty() ? "" : ",\"scenario\":" + scenario) + "}\n";
}

class ReplayTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("shapeprobe_replay_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    Write("trajectory.jsonl", kTrajectory);
    Write("samples.xyz", kSamples);
    Write("mesh.off", kMesh);
    Write("metrics.json", Metrics(false));
  }
  void TearDown() override { fs::remove_all(dir_); }

  void Write(const std::string& name, const std::string& text) {
    std::ofstream out(dir_ / name, std::ios::binary);
    out << text;
  }
  // The message of the RunDirectoryError that loading throws ("" when it loads).
  std::string LoadError() {
    try {
      LoadRunDirectory(dir_.string());
    } catch (const RunDirectoryError& e) {
      return e.what();
    }
    return "";
  }

  fs::path dir_;
};

TEST_F(ReplayTest, LoadsAHandWrittenRunDirectory) {
  const RunData run = LoadRunDirectory(dir_.string());
  EXPECT_EQ(run.name, "tiny");
  EXPECT_EQ(run.status, "converged");
  EXPECT_FALSE(run.partial);
  EXPECT_EQ(run.events.size(), 9u);
  EXPECT_EQ(run.samples.size(), 4u);
  EXPECT_EQ(run.mesh.triangles.size(), 4u);
  EXPECT_DOUBLE_EQ(run.epsilon, 0.7);
  EXPECT_FALSE(run.scenario.has_value());  // no "scenario" in this metrics.json
  EXPECT_NE(run.scenario_problem.find("no resolved scenario"), std::string::npos) << run.scenario_problem;
}

TEST_F(ReplayTest, StepsScrubsAndJumps) {
  Replay replay(LoadRunDirectory(dir_.string()));
  EXPECT_EQ(replay.size(), 9);
  EXPECT_EQ(replay.position(), 0);
  EXPECT_FALSE(replay.StepBack());
  EXPECT_EQ(replay.position(), 0);
  for (int i = 1; i <= 9; ++i) {
    EXPECT_TRUE(replay.Step());
    EXPECT_EQ(replay.position(), i);
    replay.CheckInvariants();
  }
  EXPECT_TRUE(replay.at_end());
  EXPECT_FALSE(replay.Step());
  EXPECT_EQ(replay.position(), 9);
  EXPECT_TRUE(replay.StepBack());
  EXPECT_EQ(replay.position(), 8);
  replay.Seek(3);
  EXPECT_EQ(replay.position(), 3);
  replay.Seek(-5);
  EXPECT_EQ(replay.position(), 0);
  replay.Seek(1000);
  EXPECT_EQ(replay.position(), 9);
  replay.JumpToStart();
  EXPECT_EQ(replay.position(), 0);
  EXPECT_EQ(replay.NextSamplePosition(), 3);  // event 2 is the first sample
  replay.Seek(5);
  EXPECT_EQ(replay.NextSamplePosition(), 9);
  replay.JumpToEnd();
  EXPECT_EQ(replay.position(), 9);
  EXPECT_EQ(replay.NextSamplePosition(), 9);
  replay.CheckInvariants();
}

TEST_F(ReplayTest, StateCountsDeviceBeamAndPath) {
  Replay replay(LoadRunDirectory(dir_.string()));
  const ReplayState start = replay.StateAt(0);
  EXPECT_EQ(start.samples, 0);
  EXPECT_EQ(start.probes, 0);
  EXPECT_FALSE(start.has_device);
  EXPECT_FALSE(start.beam.has_value());
  EXPECT_TRUE(start.facets.empty());

  const ReplayState first_move = replay.StateAt(1);
  EXPECT_TRUE(first_move.has_device);
  EXPECT_NEAR((first_move.device - Vec3(2, 0, 0)).norm(), 0.0, kTight);
  EXPECT_NEAR(first_move.displacement, 1.0, kTight);
  EXPECT_EQ(first_move.current_path.size(), 2u);
  EXPECT_EQ(first_move.moves, 1);

  const ReplayState probed = replay.StateAt(2);
  ASSERT_TRUE(probed.beam.has_value());
  EXPECT_TRUE(probed.beam->hit);
  EXPECT_EQ(probed.beam->event, 1);
  EXPECT_NEAR((probed.beam->end - Vec3(1, 0, 0)).norm(), 0.0, kTight);
  EXPECT_TRUE(probed.current_path.empty());  // the last event is a probe, not a move
  EXPECT_EQ(probed.probes, 1);

  const ReplayState moved = replay.StateAt(6);
  EXPECT_NEAR((moved.device - Vec3(0, 0, -2)).norm(), 0.0, kTight);
  EXPECT_NEAR(moved.displacement, 1.0 + 2.0 + std::sqrt(4.0 + 4.0 + 4.0), kTight);
  EXPECT_EQ(moved.current_path.size(), 3u);
  EXPECT_EQ(moved.samples, 3);

  // A miss is drawn to max range (no scenario: 1 m) along the direction.
  const ReplayState missed = replay.StateAt(7);
  ASSERT_TRUE(missed.beam.has_value());
  EXPECT_FALSE(missed.beam->hit);
  EXPECT_NEAR((missed.beam->end - Vec3(1, 0, -2)).norm(), 0.0, kTight);

  const ReplayState end = replay.StateAt(9);
  EXPECT_EQ(end.samples, 4);
  EXPECT_EQ(end.probes, 3);
  EXPECT_EQ(end.event_count, 9);
  EXPECT_EQ(end.facets.size(), 4u);
  EXPECT_THROW(replay.StateAt(10), std::invalid_argument);
  EXPECT_THROW(replay.StateAt(-1), std::invalid_argument);
}

TEST_F(ReplayTest, FacetsAppearWhenTheirVerticesAreInsertedAndAreColouredByCircumradius) {
  Replay replay(LoadRunDirectory(dir_.string()));
  // OFF vertex order: d, a, b, c. Facet 0 = (a, b, c) appears with c (event 4 -> position 5); the others
  // need d (position 9).
  EXPECT_EQ(replay.facet_appears(0), 5);
  for (int f = 1; f < 4; ++f) EXPECT_EQ(replay.facet_appears(f), 9);
  // No scenario: the core cannot be re-run, so the facets are the approximation and there is no Voronoi graph.
  EXPECT_NE(replay.core_note().find("approximated"), std::string::npos) << replay.core_note();
  EXPECT_FALSE(replay.StateAt(5).core_exact);
  EXPECT_TRUE(replay.StateAt(9).voronoi.empty());
  EXPECT_TRUE(replay.StateAt(4).facets.empty());
  const std::array<int, 3> abc{0, 1, 2};  // samples a, b, c (E order), ascending
  ASSERT_EQ(replay.StateAt(5).facets.size(), 1u);
  EXPECT_EQ(replay.StateAt(5).facets[0].samples, abc);
  ASSERT_EQ(replay.StateAt(8).facets.size(), 1u);
  EXPECT_EQ(replay.StateAt(8).facets[0].samples, abc);
  EXPECT_FALSE(replay.StateAt(8).facets[0].ball_known);
  EXPECT_TRUE(replay.StateAt(8).facets[0].bad);
  // abc: equilateral with side sqrt(2): circumradius sqrt(2/3) = 0.8165 > epsilon 0.7: bad.
  EXPECT_NEAR(replay.facet_circumradius(0), std::sqrt(2.0 / 3.0), kTight);
  EXPECT_TRUE(replay.facet_bad(0));
  EXPECT_EQ(replay.StateAt(5).bad_facets, 1);
  // abd: a=(1,0,0), b=(0,1,0), d=(0,0,-0.5): sides sqrt2, sqrt1.25, sqrt1.25 -> R = 0.7454 > 0.7: bad too;
  // compare with the closed form instead of trusting the flag.
  const double ad = std::sqrt(1.25), ab = std::sqrt(2.0);
  const double area = 0.5 * ab * std::sqrt(ad * ad - 0.5 * 0.5 * ab * ab);
  EXPECT_NEAR(Circumradius(Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, -0.5)), ab * ad * ad / (4.0 * area), kTight);
  EXPECT_EQ(Circumradius(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(2, 0, 0)), INFINITY);
}

TEST_F(ReplayTest, CostCurveHasOnePointPerSample) {
  Replay replay(LoadRunDirectory(dir_.string()));
  const std::vector<CostPoint> curve = replay.CostCurve();
  ASSERT_EQ(curve.size(), 4u);
  EXPECT_EQ(curve[0].position, 3);
  EXPECT_EQ(curve[0].probes, 1);
  EXPECT_EQ(curve[3].samples, 4);
  EXPECT_EQ(curve[3].probes, 3);
  EXPECT_NEAR(curve[3].displacement, 3.0 + std::sqrt(12.0), kTight);
  const std::string svg = CostPlotSvg(curve, CostPlotOptions{});
  EXPECT_EQ(svg.rfind("<?xml", 0), 0u);
  EXPECT_NE(svg.find("<polyline"), std::string::npos);
  EXPECT_NE(svg.find("N = 4, probes = 3"), std::string::npos);
  EXPECT_NE(svg.find("</svg>"), std::string::npos);
  CostPlotOptions tiny;
  tiny.width = 10;
  EXPECT_THROW(CostPlotSvg(curve, tiny), std::invalid_argument);
}

TEST_F(ReplayTest, ParsesEventLists) {
  Replay replay(LoadRunDirectory(dir_.string()));
  EXPECT_EQ(replay.ParsePositions("0,4,last"), (std::vector<int64_t>{0, 4, 9}));
  EXPECT_EQ(replay.ParsePositions(" end , 9"), (std::vector<int64_t>{9, 9}));
  EXPECT_THROW(replay.ParsePositions("10"), std::invalid_argument);
  EXPECT_THROW(replay.ParsePositions("-1"), std::invalid_argument);
  EXPECT_THROW(replay.ParsePositions("3x"), std::invalid_argument);
  EXPECT_THROW(replay.ParsePositions(""), std::invalid_argument);
  try {
    replay.ParsePositions("first");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("[0, 9]"), std::string::npos) << e.what();
  }
}

TEST(Layers, ToggleByNameAndKey) {
  Layers layers;
  for (int i = 0; i < kLayerCount; ++i) EXPECT_TRUE(layers.on(static_cast<Layer>(i)));
  layers.Toggle(Layer::kBeam);
  EXPECT_FALSE(layers.on(Layer::kBeam));
  EXPECT_TRUE(layers.ToggleKey('2'));
  EXPECT_TRUE(layers.on(Layer::kBeam));
  EXPECT_TRUE(layers.ToggleKey('6'));
  EXPECT_FALSE(layers.on(Layer::kObject));
  EXPECT_TRUE(layers.ToggleKey('7'));
  EXPECT_FALSE(layers.on(Layer::kVoronoi));
  EXPECT_TRUE(layers.ToggleKey('7'));
  EXPECT_TRUE(layers.on(Layer::kVoronoi));
  EXPECT_FALSE(layers.ToggleKey('8'));
  EXPECT_FALSE(layers.ToggleKey('0'));
  EXPECT_FALSE(layers.ToggleKey('a'));
  layers.Set(Layer::kFacets, false);
  EXPECT_FALSE(layers.on(Layer::kFacets));
  EXPECT_EQ(std::string(Layers::Name(Layer::kPaths)), "paths");
  EXPECT_NE(layers.Describe().find("4 facets [off]"), std::string::npos) << layers.Describe();
  EXPECT_NE(layers.Describe().find("1 gantry [on]"), std::string::npos) << layers.Describe();
  EXPECT_NE(layers.Describe().find("7 voronoi [on]"), std::string::npos) << layers.Describe();
  EXPECT_EQ(std::string(Layers::Name(Layer::kVoronoi)), "voronoi");
}

TEST(Playback, PlaysAtItsSpeedAndCarriesFractions) {
  Playback p;
  EXPECT_FALSE(p.playing());
  EXPECT_EQ(p.Advance(10.0), 0);  // paused
  p.TogglePlay();
  const double speed = p.speed();
  EXPECT_EQ(p.Advance(1.0), static_cast<int64_t>(speed));
  p.Faster();
  EXPECT_DOUBLE_EQ(p.speed(), 2 * speed);
  p.Slower();
  p.Slower();
  EXPECT_DOUBLE_EQ(p.speed(), speed / 2);
  // Fractions carry: 4 steps of 1/speed' s give 4 events... at speed/2 = 16 events/s, 1/32 s is half an event.
  int64_t total = 0;
  for (int i = 0; i < 8; ++i) total += p.Advance(1.0 / 32.0);
  EXPECT_EQ(total, 4);
  for (int i = 0; i < 40; ++i) p.Slower();
  EXPECT_DOUBLE_EQ(p.speed(), Playback::kMinSpeed);
  for (int i = 0; i < 40; ++i) p.Faster();
  EXPECT_DOUBLE_EQ(p.speed(), Playback::kMaxSpeed);
  EXPECT_THROW(p.Advance(-1.0), std::invalid_argument);
}

TEST_F(ReplayTest, PartialRunLoadsWithANote) {
  Write("metrics.json", Metrics(true));
  const RunData run = LoadRunDirectory(dir_.string());
  EXPECT_TRUE(run.partial);
  ASSERT_FALSE(run.notes.empty());
  EXPECT_NE(run.notes[0].find("partial run (status budget_exhausted: max_samples)"), std::string::npos)
      << run.notes[0];
}

TEST_F(ReplayTest, MissingDirectoryOrFilesAreNamed) {
  fs::remove(dir_ / "metrics.json");
  EXPECT_NE(LoadError().find("metrics.json: missing; the run directory is incomplete"), std::string::npos)
      << LoadError();
  Write("metrics.json", Metrics(false));
  fs::remove(dir_ / "samples.xyz");
  EXPECT_NE(LoadError().find("samples.xyz: missing"), std::string::npos) << LoadError();
  Write("samples.xyz", kSamples);
  fs::remove(dir_ / "mesh.off");
  EXPECT_NE(LoadError().find("the final mesh is missing"), std::string::npos) << LoadError();
  Write("mesh.off", kMesh);
  fs::remove(dir_ / "trajectory.jsonl");
  EXPECT_NE(LoadError().find("trajectory.jsonl: cannot open"), std::string::npos) << LoadError();

  const std::string nowhere = (dir_ / "nowhere").string();
  try {
    LoadRunDirectory(nowhere);
    FAIL() << "no exception";
  } catch (const RunDirectoryError& e) {
    EXPECT_EQ(std::string(e.what()), nowhere + ": no such run directory");
  }
  fs::remove_all(dir_);
  fs::create_directories(dir_);
  EXPECT_NE(LoadError().find("this is not a run directory"), std::string::npos) << LoadError();
  Write("file", "x");
  EXPECT_THROW(LoadRunDirectory((dir_ / "file").string()), RunDirectoryError);
}

TEST_F(ReplayTest, CorruptFilesAreNamedWithTheirLine) {
  Write("metrics.json", "{\"format\":\"shapeprobe-metrics\", \"name\": ");
  EXPECT_NE(LoadError().find("metrics.json: not valid JSON"), std::string::npos) << LoadError();
  Write("metrics.json", "{\"format\":\"something else\"}");
  EXPECT_NE(LoadError().find("\"format\" is not \"shapeprobe-metrics\""), std::string::npos) << LoadError();
  Write("metrics.json", "{\"format\":\"shapeprobe-metrics\",\"name\":\"x\"}");
  EXPECT_NE(LoadError().find("missing key \"status\""), std::string::npos) << LoadError();
  Write("metrics.json", Metrics(false));

  // A truncated trajectory line, and one line short.
  std::string truncated = kTrajectory;
  truncated.resize(truncated.size() - 20);
  Write("trajectory.jsonl", truncated);
  EXPECT_NE(LoadError().find("trajectory.jsonl:9: not valid JSON"), std::string::npos) << LoadError();
  std::string short_by_one = kTrajectory;
  short_by_one.resize(short_by_one.rfind('\n', short_by_one.size() - 2) + 1);
  Write("trajectory.jsonl", short_by_one);
  EXPECT_NE(LoadError().find("8 events, but"), std::string::npos) << LoadError();
  Write("trajectory.jsonl", kTrajectory);

  Write("samples.xyz", "1 0 0\n0 1 zero\n0 0 1\n0 0 -0.5\n");
  EXPECT_NE(LoadError().find("samples.xyz:2: expected three numbers"), std::string::npos) << LoadError();
  Write("samples.xyz", "1 0 0\n0 1 0\n0 0 1\n0 0 -0.25\n");  // differs from the sample event
  EXPECT_NE(LoadError().find("trajectory.jsonl:9: sample event 3 differs from line 4"), std::string::npos)
      << LoadError();
  Write("samples.xyz", kSamples);

  Write("metrics.json", Metrics(false, 9, 4, 5));
  EXPECT_NE(LoadError().find("3 probe events, but"), std::string::npos) << LoadError();
  Write("metrics.json", Metrics(false));

  Write("mesh.off", "OFF\n4 1 0\n0 0 -0.5\n1 0 0\n0 1 0\n5 5 5\n3 1 2 3\n");
  EXPECT_NE(LoadError().find("mesh.off: vertex 3 is not one of the samples"), std::string::npos) << LoadError();
  Write("mesh.off", "OFF\n4 1 0\n0 0 -0.5\n1 0");
  EXPECT_NE(LoadError().find("mesh.off"), std::string::npos) << LoadError();
  Write("mesh.off", std::string("\x00\x01\x02garbage", 10));
  EXPECT_NE(LoadError().find("mesh.off"), std::string::npos) << LoadError();
}

TEST_F(ReplayTest, AScenarioThatNoLongerLoadsIsANoteNotAnError) {
  Write("metrics.json", Metrics(false, 9, 4, 3, "{\"name\": \"tiny\", \"epsilon\": -1}"));
  const RunData run = LoadRunDirectory(dir_.string());
  EXPECT_FALSE(run.scenario.has_value());
  EXPECT_NE(run.scenario_problem.find("does not load any more"), std::string::npos) << run.scenario_problem;
}

TEST_F(ReplayTest, AResolvedScenarioLoadsAgain) {
  Write("metrics.json",
        Metrics(false, 9, 4, 3,
                R"({"name": "tiny", "world": {"type": "analytic", "shape": {"expr": "x^2+y^2+z^2-1"}},)"
                R"( "omega": {"ball": {"center": [0, 0, 0], "radius": 1.5}}, "standoff": 0.1,)"
                R"( "interior_points": [{"name": "o", "point": [0, 0, 0]}], "epsilon": 0.7, "epsilon_s": 1.0})"));
  Replay replay(LoadRunDirectory(dir_.string()));
  ASSERT_TRUE(replay.run().scenario.has_value()) << replay.run().scenario_problem;
  EXPECT_DOUBLE_EQ(replay.run().scenario->probe.omega.radius, 1.5);
  // A miss is now drawn to the default max range, the diameter of the standoff shell: 2 * 1.6.
  const ReplayState missed = replay.StateAt(7);
  EXPECT_NEAR((missed.beam->end - Vec3(3.2, 0, -2)).norm(), 0.0, kTight);
}

}  // namespace
}  // namespace shapeprobe::sim
