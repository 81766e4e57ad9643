#include "sim/run_writer.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "shapeprobe/version.h"
#include "sim/mesh_io.h"

namespace shapeprobe::sim {
namespace {

namespace fs = std::filesystem;

fs::path TestDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  fs::path dir = fs::path(::testing::TempDir()) / ("shapeprobe_run_writer_test_" + std::to_string(getpid())) /
                 (std::string(info->test_suite_name()) + "." + info->name());
  fs::create_directories(dir);
  return dir;
}

std::string ReadAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool SameBits(const Vec3& a, const Vec3& b) {
  return SameBits(a.x(), b.x()) && SameBits(a.y(), b.y()) && SameBits(a.z(), b.z());
}

// Values whose decimal forms need all 17 digits, or are otherwise awkward.
const double kThird = 1.0 / 3.0;
const double kTiny = 4.9406564584124654e-324;  // smallest subnormal
const double kAlmostOne = std::nextafter(1.0, 0.0);

std::vector<TrajectoryEvent> SampleEvents() {
  std::vector<TrajectoryEvent> events(4);
  events[0].kind = TrajectoryEvent::Kind::kMove;
  events[0].motion = TrajectoryEvent::Motion::kInitialization;
  events[0].path = {Vec3(2, 0, 0), Vec3(kThird, -0.0, kAlmostOne), Vec3(0.1, 0.2, 0.3)};
  events[1].kind = TrajectoryEvent::Kind::kProbe;
  events[1].origin = Vec3(0.1, 0.2, 0.3);
  events[1].dir = Vec3(-1, 0, 0).normalized();
  events[1].result.hit = true;
  events[1].result.distance = kThird;
  events[1].result.point = Vec3(0.1 - kThird, 0.2, 0.3);
  events[2].kind = TrajectoryEvent::Kind::kProbe;
  events[2].origin = Vec3(kTiny, 1e300, -1e-300);
  events[2].dir = Vec3(0, 1, 0);
  events[2].result.hit = false;
  events[3].kind = TrajectoryEvent::Kind::kSample;
  events[3].origin = Vec3(0.1 - kThird, 0.2, 0.3);
  events[3].radius = 0.7071067811865476;
  return events;
}

void ExpectSameEvents(const std::vector<TrajectoryEvent>& a, const std::vector<TrajectoryEvent>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    SCOPED_TRACE("event " + std::to_string(i));
    EXPECT_EQ(a[i].kind, b[i].kind);
    switch (a[i].kind) {
      case TrajectoryEvent::Kind::kMove:
        EXPECT_EQ(a[i].motion, b[i].motion);
        ASSERT_EQ(a[i].path.size(), b[i].path.size());
        for (size_t k = 0; k < a[i].path.size(); ++k) EXPECT_TRUE(SameBits(a[i].path[k], b[i].path[k])) << k;
        break;
      case TrajectoryEvent::Kind::kProbe:
        EXPECT_TRUE(SameBits(a[i].origin, b[i].origin));
        EXPECT_TRUE(SameBits(a[i].dir, b[i].dir));
        EXPECT_EQ(a[i].result.hit, b[i].result.hit);
        EXPECT_TRUE(SameBits(a[i].result.distance, b[i].result.distance));
        EXPECT_TRUE(SameBits(a[i].result.point, b[i].result.point));
        break;
      case TrajectoryEvent::Kind::kSample:
        EXPECT_TRUE(SameBits(a[i].origin, b[i].origin));
        EXPECT_TRUE(SameBits(a[i].radius, b[i].radius));
        break;
    }
  }
}

ProbeResult SampleResult() {
  ProbeResult r;
  r.status = RunStatus::kBudgetExhausted;
  r.message = "max_samples = 4 reached";
  r.certified = false;
  r.samples = {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1), Vec3(kThird, kThird, kThird)};
  // A closed tetrahedron, outward.
  r.mesh.vertices = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)};
  r.mesh.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  r.mesh_sample_index = {0, 1, 2, 3};
  r.costs.samples = 4;
  r.costs.facets = 4;
  r.costs.probes = 10;
  r.costs.probe_requests = 12;
  r.costs.displacement_total = 3.0;
  r.costs.displacement_detection = 1.0;
  r.costs.displacement_positioning = 2.0;
  r.costs.voronoi_vertices_created = 7;
  r.costs.roadmap_nodes = 5;
  r.costs.final_edges = 9;
  r.costs.time_core_s = 0.25;
  r.costs.time_device_s = 0.5;
  r.trajectory = SampleEvents();
  ComponentReport c;
  c.name = "blob";
  c.meshed = true;
  c.c1 = true;
  c.c2 = false;
  c.run = 0;
  c.samples = 4;
  c.facets = 4;
  c.genus = 0;
  r.components = {c};
  r.runs = 1;
  return r;
}

Scenario SampleScenario() {
  const fs::path file = TestDir() / "blob.yaml";
  std::ofstream(file) << "world: {shape: {expr: \"x^2+y^2+z^2-1\"}}\n"
                         "omega: {ball: {center: [0, 0, 0], radius: 2}}\n"
                         "interior_points: [{name: blob, point: [0, 0, 0]}]\n"
                         "epsilon: 0.5\n"
                         "epsilon_s: 1\n"
                         "seed: 42\n";
  return LoadScenario(file.string());
}

TEST(RunWriter, TrajectoryRoundTripsBitwise) {
  const std::string path = (TestDir() / "trajectory.jsonl").string();
  const auto events = SampleEvents();
  WriteTrajectory(path, events);
  ExpectSameEvents(events, ReadTrajectory(path));
  const std::string text = ReadAll(path);
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 4);
  EXPECT_EQ(text.rfind("{\"kind\":\"move\",\"motion\":\"initialization\",\"path\":[[2,0,0],", 0), 0u) << text;
}

// `shapeprobe run` streams the trajectory (WriteTrajectory writes through it too): one line per event, in
// order, across the 1 MB chunks.
TEST(RunWriter, TrajectoryWriterWritesOneLinePerEventAcrossChunks) {
  const std::string streamed = (TestDir() / "streamed.jsonl").string();
  std::vector<TrajectoryEvent> events;
  for (int k = 0; k < 5000; ++k)  // past the 1 MB chunk
    for (const TrajectoryEvent& e : SampleEvents()) events.push_back(e);
  std::string expected;
  for (const TrajectoryEvent& e : events) expected += TrajectoryEventJson(e) + "\n";
  TrajectoryWriter writer(streamed);
  for (const TrajectoryEvent& e : events) writer.Add(e);
  EXPECT_EQ(writer.events(), static_cast<int64_t>(events.size()));
  writer.Close();
  EXPECT_GT(expected.size(), size_t{1} << 20);
  EXPECT_EQ(ReadAll(streamed), expected);
  EXPECT_THROW(writer.Close(), std::runtime_error);
  try {
    TrajectoryWriter bad((TestDir() / "no" / "such" / "t.jsonl").string());
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("t.jsonl"), std::string::npos) << e.what();
  }
}

// A full disk: the first failed write is the error from then on, and nothing is written twice.
TEST(RunWriter, TrajectoryWriterStopsAtTheFirstWriteError) {
  ASSERT_TRUE(fs::exists("/dev/full"));  // Linux's always-full device
  TrajectoryWriter writer("/dev/full");
  bool threw = false;
  int64_t added = 0;
  try {
    for (; added < 100000; ++added) writer.Add(SampleEvents()[0]);  // ~8 MB: past the first 1 MB chunk
  } catch (const std::runtime_error& e) {
    threw = true;
    EXPECT_NE(std::string(e.what()).find("/dev/full: write error"), std::string::npos) << e.what();
  }
  ASSERT_TRUE(threw);
  EXPECT_LT(added, 100000);
  EXPECT_THROW(writer.Add(SampleEvents()[1]), std::runtime_error);
  EXPECT_THROW(writer.Close(), std::runtime_error);
  EXPECT_THROW(writer.Close(), std::runtime_error);  // closed now: "already closed"
}

TEST(RunWriter, PrepareRunDirectoryRemovesOnlyAnEarlierRunsFiles) {
  const fs::path dir = TestDir() / "prepared";
  EXPECT_TRUE(PrepareRunDirectory(dir.string()));
  WriteRunDirectory(dir.string(), SampleScenario(), SampleResult());
  std::ofstream(dir / "notes.txt") << "mine";
  std::ofstream(dir / "scene_notes.txt") << "mine too";
  std::ofstream(dir / "scene_table.stl") << "mine as well";
  for (const char* f : {"scene.xml", "scene_object0.stl", "scene_reconstruction.stl"})  // render's, of that run
    std::ofstream(dir / f) << "earlier";
  EXPECT_FALSE(PrepareRunDirectory(dir.string()));
  for (const char* f : {kMetricsFile, kMeshPlyFile, kMeshOffFile, kSamplesFile, kTrajectoryFile, "scene.xml",
                        "scene_object0.stl", "scene_reconstruction.stl"})
    EXPECT_FALSE(fs::exists(dir / f)) << f;
  EXPECT_TRUE(fs::is_regular_file(dir / "notes.txt"));
  EXPECT_TRUE(fs::is_regular_file(dir / "scene_notes.txt"));
  EXPECT_TRUE(fs::is_regular_file(dir / "scene_table.stl"));
}

// The written lines take a fast path (no JSON tree); it must read what the general parser reads, bit for bit,
// and leave every other line to it: other spacing is still read, a number outside JSON's grammar still rejected.
// `n` events of every kind holding doubles of every exponent and sign, some integers, some subnormals.
std::vector<TrajectoryEvent> RandomEvents(int n, uint64_t seed) {
  std::mt19937_64 gen(seed);
  std::vector<TrajectoryEvent> events;
  const auto any = [&gen] {
    const uint64_t bits = gen();
    double v;
    std::memcpy(&v, &bits, sizeof v);
    if (!std::isfinite(v)) v = static_cast<double>(static_cast<int64_t>(bits >> 40));
    return v;
  };
  for (int k = 0; k < n; ++k) {
    TrajectoryEvent e;
    e.kind = static_cast<TrajectoryEvent::Kind>(k % 3);
    e.motion = static_cast<TrajectoryEvent::Motion>(k % 3);
    for (int i = 0; i <= k % 4; ++i) e.path.emplace_back(any(), any(), any());
    e.origin = Vec3(any(), any(), any());
    e.dir = Vec3(any(), any(), any());
    e.result.hit = k % 2 == 0;
    e.result.distance = any();
    e.result.point = Vec3(any(), any(), any());
    e.radius = any();
    events.push_back(e);
  }
  return events;
}

// The written lines take a fast path (no JSON tree); it must read what the general parser reads, bit for bit,
// and leave every other line to it: other spacing is still read, a number outside JSON's grammar still rejected.
TEST(RunWriter, TrajectoryLinesReadTheSameByEitherParser) {
  std::vector<TrajectoryEvent> events = SampleEvents();
  for (TrajectoryEvent& e : RandomEvents(3000, 5)) events.push_back(std::move(e));
  const std::string path = (TestDir() / "fast.jsonl").string();
  WriteTrajectory(path, events);
  ExpectSameEvents(events, ReadTrajectory(path));
  // The general parser's reading of the same lines, spaced out so that the fast path declines each.
  std::string spaced;
  for (const TrajectoryEvent& e : events) {
    std::string line = TrajectoryEventJson(e);
    for (size_t at = 0; (at = line.find(',', at)) != std::string::npos; at += 2) line.insert(at + 1, 1, ' ');
    spaced += line + "\n";
  }
  const std::string spaced_path = (TestDir() / "spaced.jsonl").string();
  std::ofstream(spaced_path) << spaced;
  ExpectSameEvents(events, ReadTrajectory(spaced_path));
  for (const char* number : {"01", "1.", ".5", "+1", "1e", "0x1p3", "inf", "nan", "1e999"}) {
    const std::string bad = (TestDir() / "bad.jsonl").string();
    std::ofstream(bad) << "{\"kind\":\"sample\",\"point\":[0,0,0],\"radius\":" << number << "}\n";
    EXPECT_THROW(ReadTrajectory(bad), std::runtime_error) << number;
  }
}

// A replay holds the trajectory as an EventLog (flat arrays): every event reads back bit for bit, through
// operator[], kind() and path(), also around a path longer than one of its point blocks (2^20 points).
TEST(RunWriter, EventLogHoldsEveryEventBitwise) {
  std::vector<TrajectoryEvent> events = SampleEvents();
  for (TrajectoryEvent& e : RandomEvents(2000, 11)) events.push_back(std::move(e));
  TrajectoryEvent long_move;
  long_move.motion = TrajectoryEvent::Motion::kDetection;
  for (int k = 0; k < (1 << 20) + 3; ++k) long_move.path.emplace_back(k, -0.5 * k, 1.0 / (k + 1));
  events.insert(events.begin() + 1000, long_move);
  for (TrajectoryEvent& e : RandomEvents(500, 12)) events.push_back(std::move(e));
  EventLog log;
  for (const TrajectoryEvent& e : events) log.push_back(e);
  ASSERT_EQ(log.size(), events.size());
  std::vector<TrajectoryEvent> back;
  size_t iterated = 0;
  for (const EventView v : log) {
    back.push_back(v.ToEvent());
    ++iterated;
  }
  EXPECT_EQ(iterated, events.size());
  ExpectSameEvents(events, back);
  for (size_t i = 0; i < events.size(); ++i) {
    ASSERT_EQ(log.kind(i), events[i].kind) << i;
    const std::span<const Vec3> path = log.path(i);
    ASSERT_EQ(path.size(), events[i].kind == TrajectoryEvent::Kind::kMove ? events[i].path.size() : 0u) << i;
    for (size_t k = 0; k < path.size(); ++k) ASSERT_TRUE(SameBits(path[k], events[i].path[k])) << i << " " << k;
  }
  // Read from a file, the same events as ReadTrajectory reads.
  const std::string file = (TestDir() / "log.jsonl").string();
  WriteTrajectory(file, events);
  const EventLog read = ReadEventLog(file);
  back.clear();
  for (size_t i = 0; i < read.size(); ++i) back.push_back(read[i].ToEvent());
  ExpectSameEvents(ReadTrajectory(file), back);
  EXPECT_LT(read.bytes(), 30 * events.size() + 24 * (long_move.path.size() + 3 * events.size()) + (1 << 25));
}

TEST(RunWriter, ReadTrajectoryNamesFileAndLineOfCorruption) {
  const fs::path dir = TestDir();
  const std::string good = TrajectoryEventJson(SampleEvents()[1]);
  auto expect_error = [&](const std::string& name, const std::string& text, const std::string& where,
                          const std::string& fragment) {
    const std::string path = (dir / name).string();
    std::ofstream(path, std::ios::binary) << text;
    try {
      ReadTrajectory(path);
      ADD_FAILURE() << name << ": no error";
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()).rfind(path + where + ": ", 0), 0u) << e.what();
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect_error("truncated.jsonl", good + "\n" + good.substr(0, good.size() / 2), ":2", "not valid JSON");
  expect_error("binary.jsonl", good + "\n" + good + "\n\x01\x02\x7f\n", ":3", "not valid JSON");
  expect_error("kind.jsonl", "{\"kind\":\"teleport\"}\n", ":1", "unknown kind \"teleport\"");
  expect_error("missing.jsonl", good + "\n{\"kind\":\"probe\",\"origin\":[0,0,0]}\n", ":2", "missing key \"dir\"");
  expect_error("vec.jsonl", "{\"kind\":\"sample\",\"point\":[0,0],\"radius\":1}\n", ":1", "not an array of 3 numbers");
  expect_error("nonfinite.jsonl", "{\"kind\":\"sample\",\"point\":[0,0,0],\"radius\":null}\n", ":1", "not a number");
  expect_error("empty_line.jsonl", good + "\n\n" + good + "\n", ":2", "empty line");
  try {
    ReadTrajectory((dir / "nope.jsonl").string());
    ADD_FAILURE() << "no error for a missing file";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find((dir / "nope.jsonl").string() + ": cannot open"), std::string::npos) << e.what();
  }
}

TEST(RunWriter, WritesTheWholeRunDirectory) {
  const Scenario scenario = SampleScenario();
  const ProbeResult result = SampleResult();
  const fs::path dir = TestDir() / "run" / "nested";
  RunExtras extras;
  extras.mujoco_version = "2.2.2";
  extras.wall_time_s = 1.5;
  WriteRunDirectory(dir.string(), scenario, result, extras);

  for (const char* f : {kMeshPlyFile, kMeshOffFile, kSamplesFile, kMetricsFile, kTrajectoryFile})
    EXPECT_TRUE(fs::is_regular_file(dir / f)) << f;

  const TriMesh ply = ReadMesh((dir / kMeshPlyFile).string());
  const TriMesh off = ReadMesh((dir / kMeshOffFile).string());
  EXPECT_EQ(ply.triangles, result.mesh.triangles);
  EXPECT_EQ(off.triangles, result.mesh.triangles);
  ASSERT_EQ(ply.vertices.size(), 4u);
  for (size_t i = 0; i < 4; ++i) EXPECT_TRUE(SameBits(ply.vertices[i], result.mesh.vertices[i]));

  std::istringstream samples(ReadAll(dir / kSamplesFile));
  std::vector<Vec3> read;
  double x, y, z;
  while (samples >> x >> y >> z) read.emplace_back(x, y, z);
  ASSERT_EQ(read.size(), result.samples.size());
  for (size_t i = 0; i < read.size(); ++i) EXPECT_TRUE(SameBits(read[i], result.samples[i])) << i;

  ExpectSameEvents(result.trajectory, ReadTrajectory((dir / kTrajectoryFile).string()));

  const auto m = nlohmann::json::parse(ReadAll(dir / kMetricsFile));
  EXPECT_EQ(m["status"], "budget_exhausted");
  EXPECT_EQ(m["partial"], true);
  EXPECT_EQ(m["certified"], false);
  EXPECT_EQ(m["message"], "max_samples = 4 reached");
  EXPECT_EQ(m["seed"], 42u);
  EXPECT_EQ(m["samples"], 4);
  EXPECT_EQ(m["facets"], 4);
  EXPECT_EQ(m["probes"], 10);
  EXPECT_EQ(m["probe_requests"], 12);
  EXPECT_EQ(m["displacement"]["total"], 3.0);
  EXPECT_EQ(m["displacement"]["detection"], 1.0);
  EXPECT_EQ(m["displacement"]["positioning"], 2.0);
  EXPECT_EQ(m["voronoi_vertices_created"], 7);
  EXPECT_EQ(m["roadmap_nodes"], 5);
  EXPECT_EQ(m["final_edges"], 9);
  EXPECT_EQ(m["time"]["core_s"], 0.25);
  EXPECT_EQ(m["time"]["device_s"], 0.5);
  EXPECT_EQ(m["time"]["wall_s"], 1.5);
  EXPECT_EQ(m["normalized"]["probes_per_sample"], 2.5);
  EXPECT_EQ(m["normalized"]["final_edges_per_sample"], 2.25);
  EXPECT_EQ(m["normalized"]["displacement_per_sample_epsilon"], 3.0 / (4 * 0.5));
  EXPECT_EQ(m["topology"]["closed_manifold"], true);
  EXPECT_EQ(m["topology"]["genus"], nlohmann::json::array({0}));
  ASSERT_EQ(m["components"].size(), 1u);
  EXPECT_EQ(m["components"][0]["name"], "blob");
  EXPECT_EQ(m["components"][0]["c2"], false);
  EXPECT_EQ(m["versions"]["shapeprobe"], SHAPEPROBE_VERSION);
  EXPECT_EQ(m["versions"]["cgal"], SHAPEPROBE_CGAL_VERSION);
  EXPECT_EQ(m["versions"]["mujoco"], "2.2.2");
  EXPECT_EQ(m["scenario"]["epsilon"], 0.5);
  EXPECT_EQ(m["scenario"]["seed"], 42u);
  EXPECT_EQ(m["scenario"]["interior_points"][0]["name"], "blob");
  EXPECT_EQ(m["scenario_file"], scenario.path);
}

TEST(RunWriter, ConvergedRunIsNotPartialAndInterruptedRunIs) {
  const Scenario scenario = SampleScenario();
  ProbeResult result = SampleResult();
  result.status = RunStatus::kConverged;
  result.message.clear();
  const fs::path dir = TestDir();
  WriteRunDirectory((dir / "ok").string(), scenario, result);
  auto m = nlohmann::json::parse(ReadAll(dir / "ok" / kMetricsFile));
  EXPECT_EQ(m["status"], "converged");
  EXPECT_EQ(m["partial"], false);
  EXPECT_EQ(m["versions"]["mujoco"], "");

  RunExtras extras;
  extras.error = "std::bad_alloc";
  WriteRunDirectory((dir / "interrupted").string(), scenario, result, extras);
  m = nlohmann::json::parse(ReadAll(dir / "interrupted" / kMetricsFile));
  EXPECT_EQ(m["status"], "internal_error");
  EXPECT_EQ(m["partial"], true);
  EXPECT_EQ(m["message"], "std::bad_alloc");
}

TEST(RunWriter, EmptyResultStillWritesValidFiles) {
  const Scenario scenario = SampleScenario();
  ProbeResult result;
  result.status = RunStatus::kDeviceFault;
  const fs::path dir = TestDir() / "empty";
  WriteRunDirectory(dir.string(), scenario, result);
  EXPECT_TRUE(ReadMesh((dir / kMeshPlyFile).string()).triangles.empty());
  EXPECT_TRUE(ReadMesh((dir / kMeshOffFile).string()).vertices.empty());
  EXPECT_TRUE(ReadTrajectory((dir / kTrajectoryFile).string()).empty());
  const auto m = nlohmann::json::parse(ReadAll(dir / kMetricsFile));
  EXPECT_EQ(m["status"], "device_fault");
  EXPECT_EQ(m["partial"], true);
  EXPECT_TRUE(m["normalized"]["probes_per_sample"].is_null());
}

TEST(RunWriter, UnwritableDirectoryIsReported) {
  const fs::path file = TestDir() / "a_file";
  std::ofstream(file) << "x";
  try {
    WriteRunDirectory((file / "run").string(), SampleScenario(), SampleResult());
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find((file / "run").string()), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace shapeprobe::sim
