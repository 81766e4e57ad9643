// shapeprobe_bench: the costs of the probing algorithm on the reference shapes (issue 3, "Benchmark"),
// beside CGAL's surface mesher with the same radius rule (the peer).
//
// For each shape scenario and epsilon: N, facets, probes/N, probe_requests/N, final_edges/N (a lower bound on
// probes/N, issue 9), displacement/(N eps) split into detection and positioning (Section 5.3), Voronoi
// vertices per N, core time per sample, peak memory, the status and a topology check; the peer
// (make_surface_mesh, angle bound 0, radius bound eps, seeded on every component) with its N, time and
// memory; and shared/DESIGN.md's yardstick N eps^2 / Area(S) (~0.65 for the peer). Each run is measured in a
// forked child: its peak resident memory is its own, and a crash or a hard timeout of one run is a row, not
// the end of the bench.
//
//   shapeprobe_bench [--scenarios DIR] [--shapes torus,sphere] [--eps 0.2,0.1] [--strategy paper,nearest]
//                    [--csv out.csv] [--json out.json] [--markdown out.md]
// Progress goes to stderr; the markdown table to stdout (or --markdown).
//
//   shapeprobe_bench --mujoco-compare scenarios/mujoco_ellipsoid.yaml,scenarios/mujoco_torus.yaml [--set ...]
// Issue 5: each MuJoCo scenario run twice, in MuJoCo and in the analytic world of its world.shape (same probe
// options, same head radius), with wall time per probe and per metre of motion in each world.
//
//   shapeprobe_bench --dynamic scenarios/mujoco_ellipsoid.yaml,bench/scenarios/mujoco_sphere.yaml [--set ...]
// Issue 6: each MuJoCo scenario run in kinematic and in dynamic mode (world.mujoco.mode), with the dynamic
// run's robot time (motion, re-orientation, settling), wall time, real-time factor, tracking error, worst
// deviation from the planned path, contacts, and whether it gave the kinematic run's samples and mesh.
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "core/prober.h"
#include "sim/analytic_device.h"
#include "sim/huge_pages.h"
#include "sim/implicit_shape.h"
#include "sim/scenario.h"
#include "sim/tessellate.h"
#if SHAPEPROBE_HAS_MUJOCO
#include "sim/mujoco/mujoco_device.h"
#endif

namespace shapeprobe::bench {
namespace {

using Json = nlohmann::ordered_json;
namespace fs = std::filesystem;

/// Genus of every component of the reference shapes (shared/DESIGN.md, "Reference shapes"), sorted.
/// Shapes not listed are checked against the peer's topology at the same epsilon instead.
const std::map<std::string, std::vector<int>>& ExpectedGenus() {
  static const std::map<std::string, std::vector<int>> table = {
      {"sphere", {0}}, {"ellipsoid", {0}}, {"torus", {1}},     {"two_spheres", {0, 0}},
      {"genus2", {2}}, {"chair", {3}},     {"tanglecube", {5}},
  };
  return table;
}

const std::vector<std::string> kDefaultShapes = {"sphere", "ellipsoid", "torus",     "two_spheres",
                                                 "genus2", "chair",     "tanglecube"};
const std::vector<double> kDefaultEpsilons = {0.2, 0.1, 0.05, 0.025};

struct Strategy {
  std::string name;
  RefineOrder order;
  Planner planner;
  CastFrom cast_from = CastFrom::kVertex;
  bool reuse_lines = false;
  double defer_beyond = 0.0;  ///< [epsilon]
  double ray_cost = 3.0;      ///< [epsilon]
};

const std::vector<Strategy>& Strategies() {
  static const std::vector<Strategy> all = {
      {"paper", RefineOrder::kLargestFirst, Planner::kPaper},
      {"nearest", RefineOrder::kNearestWithinFactor, Planner::kPaper},
      {"shortest", RefineOrder::kLargestFirst, Planner::kShortestKnownFree},
      {"nearest_shortest", RefineOrder::kNearestWithinFactor, Planner::kShortestKnownFree},
      {"nearest_shortest_line", RefineOrder::kNearestWithinFactor, Planner::kShortestKnownFree, CastFrom::kLine},
      {"paper_reuse", RefineOrder::kLargestFirst, Planner::kPaper, CastFrom::kVertex, true},
      {"nearest_shortest_reuse", RefineOrder::kNearestWithinFactor, Planner::kShortestKnownFree, CastFrom::kVertex,
       true},
      {"nearest_shortest_line_reuse", RefineOrder::kNearestWithinFactor, Planner::kShortestKnownFree,
       CastFrom::kLine, true},
      {"nearest_shortest_reuse_defer", RefineOrder::kNearestWithinFactor, Planner::kShortestKnownFree,
       CastFrom::kVertex, true, 1.0},
      {"nearest_shortest_line_reuse_defer", RefineOrder::kNearestWithinFactor, Planner::kShortestKnownFree,
       CastFrom::kLine, true, kMeasuredLineDeferBeyond, kMeasuredLineRayCost},
  };
  return all;
}

struct BenchOptions {
  std::string scenario_dir = "scenarios";
  std::vector<std::string> shapes = kDefaultShapes;
  std::vector<double> epsilons = kDefaultEpsilons;
  std::vector<std::string> strategies = {"paper"};
  std::vector<std::string> overrides;  ///< passed to LoadScenario
  int64_t max_samples = 0;
  double max_wall_time_s = 0.0;
  double hard_timeout_s = 0.0;  ///< kill a run's child after this long [s]; 0: never
  bool peer = true;
  bool probe = true;
  bool fork = true;
  bool check_invariants = false;
  int repeat = 1;  ///< rounds of the whole grid: costs must match bitwise, the table keeps the fastest times
  std::string csv_path, json_path, markdown_path;
};

// ---------------------------------------------------------------------------------------------------------
// Memory: peak resident set of the current process since the last reset, from /proc/self/status. Writing
// "5" to /proc/self/clear_refs resets VmHWM to the current VmRSS (Linux >= 4.0).

int64_t StatusKb(const char* field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const size_t n = std::strlen(field);
  while (std::getline(in, line)) {
    if (line.compare(0, n, field) == 0 && line.size() > n && line[n] == ':') return std::stoll(line.substr(n + 1));
  }
  return -1;
}

class PeakMemory {
 public:
  PeakMemory() {
    std::ofstream clear("/proc/self/clear_refs");
    exact_ = static_cast<bool>(clear << "5" << std::flush);
    baseline_kb_ = StatusKb("VmRSS");
  }
  /// Peak resident memory above the baseline since construction [kB]; when the reset failed, the peak of the
  /// whole process above the baseline (an over-estimate only if an earlier run peaked higher).
  int64_t DeltaKb() const { return std::max<int64_t>(0, StatusKb("VmHWM") - baseline_kb_); }
  bool exact() const { return exact_; }

 private:
  bool exact_ = false;
  int64_t baseline_kb_ = 0;
};

// ---------------------------------------------------------------------------------------------------------

double MeshArea(const TriMesh& mesh) {
  double area = 0.0;
  for (const auto& t : mesh.triangles) {
    area += 0.5 * (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm();
  }
  return area;
}

Json TopologyJson(const TriMesh& mesh) {
  const MeshTopology t = AnalyzeTopology(mesh);
  std::vector<int> genus = t.genus;
  std::sort(genus.begin(), genus.end());
  return Json{{"closed_manifold", t.closed_manifold()},
              {"oriented", t.consistently_oriented()},
              {"components", t.components},
              {"genus", genus},
              {"boundary_edges", t.boundary_edges},
              {"nonmanifold_edges", t.nonmanifold_edges},
              {"nonmanifold_vertices", t.nonmanifold_vertices},
              {"volume", SignedVolume(mesh)},
              {"describe", t.Describe()}};
}

struct Job {
  const sim::Scenario* scenario = nullptr;
  std::shared_ptr<const sim::ImplicitShape> shape;
  std::string shape_name;
  double epsilon = 0.0;
  const Strategy* strategy = nullptr;  ///< null for the peer
};

/// FNV-1a over the mesh's coordinates (their bits) and triangles: equal hashes for bitwise equal meshes.
std::string MeshHash(const TriMesh& mesh) {
  uint64_t h = 1469598103934665603ull;
  auto mix = [&h](const void* data, size_t n) {
    const auto* bytes = static_cast<const unsigned char*>(data);
    for (size_t k = 0; k < n; ++k) h = (h ^ bytes[k]) * 1099511628211ull;
  };
  for (const Vec3& v : mesh.vertices) {
    const double xyz[3] = {v.x(), v.y(), v.z()};
    mix(xyz, sizeof(xyz));
  }
  for (const auto& t : mesh.triangles) mix(t.data(), sizeof(int) * 3);
  char text[17];
  std::snprintf(text, sizeof(text), "%016llx", static_cast<unsigned long long>(h));
  return text;
}

Json RunProber(const Job& job, const BenchOptions& bench) {
  ProbeOptions options = job.scenario->probe;
  options.epsilon = job.epsilon;
  options.order = job.strategy->order;
  options.planner = job.strategy->planner;
  options.cast_from = job.strategy->cast_from;
  options.reuse_lines = job.strategy->reuse_lines;
  options.defer_beyond = job.strategy->defer_beyond;
  options.ray_cost = job.strategy->ray_cost;
  options.update_order = MeasuredUpdateOrder(job.strategy->order, job.strategy->defer_beyond);  // as in the tests
  options.record_trajectory = false;
  options.check_invariants = bench.check_invariants;
  if (bench.max_samples > 0) options.budgets.max_samples = bench.max_samples;
  if (bench.max_wall_time_s > 0) options.budgets.max_wall_time_s = bench.max_wall_time_s;
  auto last = std::chrono::steady_clock::now();
  std::ostringstream label_stream;
  label_stream << job.shape_name << " eps=" << job.epsilon << " " << job.strategy->name;
  const std::string label = label_stream.str();
  options.progress = [&](const ProbeProgress& p) {
    const auto now = std::chrono::steady_clock::now();
    if (now - last < std::chrono::seconds(5)) return;
    last = now;
    std::fprintf(stderr, "    %s: N=%lld probes=%lld bad=%lld largest=%.4g run=%d\n", label.c_str(),
                 static_cast<long long>(p.samples), static_cast<long long>(p.probes),
                 static_cast<long long>(p.bad_balls), p.largest_bad_radius, p.component_run);
  };

  sim::AnalyticDevice device(job.shape, sim::AnalyticOptionsFor(*job.scenario));  // as `shapeprobe run`

  const PeakMemory memory;
  const auto start = std::chrono::steady_clock::now();
  const ProbeResult result = Probe(device, options);
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const Costs& c = result.costs;
  int meshed = 0;
  for (const ComponentReport& r : result.components) meshed += r.meshed;
  return Json{{"status", ToString(result.status)},
              {"message", result.message},
              {"certified", result.certified},
              {"samples", c.samples},
              {"facets", c.facets},
              {"probes", c.probes},
              {"probe_requests", c.probe_requests},
              {"displacement",
               {{"total", c.displacement_total},
                {"detection", c.displacement_detection},
                {"positioning", c.displacement_positioning}}},
              {"voronoi_vertices_created", c.voronoi_vertices_created},
              {"roadmap_nodes", c.roadmap_nodes},
              {"final_edges", c.final_edges},
              {"deferred_sides", c.deferred_sides},
              {"closure_sides", c.closure_sides},
              {"answered_while_set_aside", c.answered_while_set_aside},
              {"far_searches", c.far_searches},
              {"far_cache_answers", c.far_cache_answers},
              {"manifold_samples", c.manifold_samples},
              {"manifold_rounds", c.manifold_rounds},
              {"time", {{"core_s", c.time_core_s}, {"device_s", c.time_device_s}, {"wall_s", wall_s}}},
              {"memory_kb", memory.DeltaKb()},
              {"memory_exact", memory.exact()},
              {"runs", result.runs},
              {"components_meshed", meshed},
              {"components_expected", static_cast<int>(result.components.size())},
              {"area", MeshArea(result.mesh)},
              {"mesh_hash", MeshHash(result.mesh)},
              {"topology", TopologyJson(result.mesh)}};
}

bool HasCosts(const Json& record) { return record.is_object() && record.contains("samples"); }

/// BenchOptions::repeat: merges a later round's record of a prober job into the first round's. Every round
/// must give the same costs and mesh, bitwise (else the record's status becomes "nondeterministic", a
/// failure); the record keeps the first round's costs and each time's minimum over the rounds, with every
/// round's core time in "core_s_runs". The rounds run the whole grid one after the other, so a slow spell of
/// this machine (its timings drift by up to ~30 %) falls on every strategy alike; the fastest run of each is
/// the least disturbed.
void MergeRound(Json* first, const Json& again, int round) {
  if (!HasCosts(*first) || first->value("status", "") == "nondeterministic") return;
  // Everything but the times and memory: the costs, the status, the mesh (its hash and topology).
  auto costs = [](Json r) {
    r.erase("time");
    r.erase("memory_kb");
    r.erase("memory_exact");
    r.erase("repeats");
    return r.dump();
  };
  Json& time = (*first)["time"];
  if (!time.contains("core_s_runs")) time["core_s_runs"] = Json::array({time["core_s"]});
  if (!HasCosts(again) || costs(again) != costs(*first)) {
    (*first)["status"] = "nondeterministic";
    (*first)["message"] = "round " + std::to_string(round + 1) + " differs from the first (costs or mesh)" +
                          (again.value("message", "").empty() ? "" : ": " + again.value("message", ""));
    return;
  }
  for (const char* key : {"core_s", "device_s", "wall_s"})
    time[key] = std::min(time[key].get<double>(), again["time"][key].get<double>());
  time["core_s_runs"].push_back(again["time"]["core_s"]);
  (*first)["repeats"] = round + 1;
}

Json RunPeer(const Job& job) {
  const ProbeOptions& probe = job.scenario->probe;
  sim::TessellateOptions options;
  options.bounding_center = probe.omega.center;
  // The ball around Omega's centre that contains Omega (and so S), a little larger so S is strictly inside.
  constexpr double kBoundingMargin = 1.01;  // [-]
  options.bounding_radius = kBoundingMargin * probe.omega.CircumRadius();
  options.radius_bound = job.epsilon;
  options.distance_bound = options.bounding_radius;  // large: the radius rule alone, as in the prober
  options.angle_bound_deg = 0.0;
  std::vector<Vec3> seeds;
  for (const InteriorPoint& p : probe.interior_points) seeds.push_back(p.point);
  const sim::ImplicitShape& shape = *job.shape;
  const PeakMemory memory;
  const sim::TessellateResult r =
      sim::TessellateImplicit([&shape](const Vec3& p) { return shape.Value(p); }, seeds, options);
  return Json{{"status", "converged"},
              {"samples", static_cast<int64_t>(r.mesh.vertices.size())},
              {"facets", static_cast<int64_t>(r.mesh.triangles.size())},
              {"seed_points", r.seed_points},
              {"time", {{"wall_s", r.time_s}}},
              {"memory_kb", memory.DeltaKb()},
              {"memory_exact", memory.exact()},
              {"area", MeshArea(r.mesh)},
              {"topology", TopologyJson(r.mesh)}};
}

/// Runs `work` in a forked child (or inline), returning its record or {"status": "error"|"crashed", ...}.
Json RunMeasured(const std::function<Json()>& work, const BenchOptions& bench) {
  auto guarded = [&]() -> Json {
    try {
      return work();
    } catch (const std::exception& e) {
      return Json{{"status", "error"}, {"message", e.what()}};
    }
  };
  if (!bench.fork) return guarded();
  int fds[2];
  if (pipe(fds) != 0) throw std::runtime_error(std::string("pipe: ") + std::strerror(errno));
  std::fflush(stderr);
  std::cout.flush();
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    close(fds[0]);
    if (bench.hard_timeout_s > 0) alarm(static_cast<unsigned>(std::ceil(bench.hard_timeout_s)));
    const std::string text = guarded().dump();
    size_t written = 0;
    while (written < text.size()) {
      const ssize_t n = write(fds[1], text.data() + written, text.size() - written);
      if (n <= 0) _exit(3);
      written += static_cast<size_t>(n);
    }
    close(fds[1]);
    std::fflush(stderr);
    _exit(0);
  }
  close(fds[1]);
  std::string text;
  char buffer[1 << 16];
  for (;;) {
    const ssize_t n = read(fds[0], buffer, sizeof(buffer));
    if (n > 0) {
      text.append(buffer, static_cast<size_t>(n));
    } else if (n == 0 || errno != EINTR) {
      break;
    }
  }
  close(fds[0]);
  int wstatus = 0;
  while (waitpid(pid, &wstatus, 0) < 0 && errno == EINTR) {
  }
  if (WIFSIGNALED(wstatus)) {
    const int sig = WTERMSIG(wstatus);
    return Json{{"status", sig == SIGALRM ? "timeout" : "crashed"},
                {"message", std::string("killed by signal ") + std::to_string(sig) + " (" + strsignal(sig) + ")"}};
  }
  if (!WIFEXITED(wstatus) || WEXITSTATUS(wstatus) != 0 || text.empty()) {
    return Json{{"status", "crashed"}, {"message", "child exited with status " + std::to_string(WEXITSTATUS(wstatus))}};
  }
  return Json::parse(text);
}

// ---------------------------------------------------------------------------------------------------------
// Table

struct Row {
  std::string shape;
  std::string scenario_path;
  double epsilon = 0.0;
  std::string strategy;
  Json ours;  ///< empty when not run
  Json peer;  ///< empty when not run
};

std::string Fmt(double value, int precision) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(precision);
  out << value;
  return out.str();
}


/// "ok g=[1]" when closed, manifold, oriented and of the expected genus; otherwise what is wrong.
std::string TopologyCell(const Json& record, const std::optional<std::vector<int>>& expected) {
  if (!HasCosts(record)) return "-";
  const Json& t = record["topology"];
  std::vector<int> genus = t["genus"].get<std::vector<int>>();
  std::string g = "[";
  for (size_t i = 0; i < genus.size(); ++i) g += (i ? "," : "") + std::to_string(genus[i]);
  g += "]";
  std::vector<std::string> problems;
  if (!t["closed_manifold"].get<bool>()) {
    if (t["boundary_edges"].get<int>() > 0) problems.push_back("open(" + std::to_string(t["boundary_edges"].get<int>()) + ")");
    if (t["nonmanifold_edges"].get<int>() + t["nonmanifold_vertices"].get<int>() > 0) problems.push_back("nonmanifold");
    if (problems.empty()) problems.push_back("not closed");
  }
  if (!t["oriented"].get<bool>()) problems.push_back("unoriented");
  if (t["volume"].get<double>() <= 0.0) problems.push_back("inward");
  if (expected && genus != *expected) {
    std::string e = "[";
    for (size_t i = 0; i < expected->size(); ++i) e += (i ? "," : "") + std::to_string((*expected)[i]);
    problems.push_back("expected g=" + e + "]");
  }
  if (problems.empty()) return "ok g=" + g;
  std::string cell = "g=" + g;
  for (const std::string& p : problems) cell += " " + p;
  return cell;
}

std::optional<std::vector<int>> Expected(const Row& row) {
  const auto& table = ExpectedGenus();
  if (auto it = table.find(row.shape); it != table.end()) return it->second;
  if (HasCosts(row.peer) && row.peer["topology"]["closed_manifold"].get<bool>()) {
    return row.peer["topology"]["genus"].get<std::vector<int>>();
  }
  return std::nullopt;
}

/// Reference area of each shape: the peer's mesh at the smallest epsilon that ran (or ours when no peer
/// ran). An inscribed mesh of circumradius rho loses a relative area of order (rho kappa)^2, ~1e-3 at 0.025.
std::map<std::string, double> ReferenceAreas(const std::vector<Row>& rows) {
  std::map<std::string, bool> has_peer;
  for (const Row& row : rows) has_peer[row.shape] = has_peer[row.shape] || HasCosts(row.peer);
  std::map<std::string, std::pair<double, double>> finest;  // shape -> (epsilon, area)
  for (const Row& row : rows) {
    const Json& r = has_peer[row.shape] ? row.peer : row.ours;
    if (!HasCosts(r)) continue;
    auto [it, inserted] = finest.emplace(row.shape, std::make_pair(row.epsilon, r["area"].get<double>()));
    if (!inserted && row.epsilon < it->second.first) it->second = {row.epsilon, r["area"].get<double>()};
  }
  std::map<std::string, double> areas;
  for (const auto& [shape, ea] : finest) areas[shape] = ea.second;
  return areas;
}

struct Column {
  std::string header;
  std::function<std::string(const Row&)> cell;  ///< markdown text
  std::function<std::string(const Row&)> raw;   ///< CSV value
  bool numeric = true;                          ///< right-aligned in markdown
};

std::vector<Column> Columns(const std::map<std::string, double>& areas) {
  auto num = [](const Json& r, const char* key) { return HasCosts(r) ? r[key].get<double>() : 0.0; };
  auto per_n = [num](const Json& r, double value) { return HasCosts(r) && num(r, "samples") > 0 ? value / num(r, "samples") : 0.0; };
  auto ours = [](const Row& row) { return HasCosts(row.ours); };
  auto peer = [](const Row& row) { return HasCosts(row.peer); };
  auto disp = [per_n](const Row& row, const char* part) {
    return per_n(row.ours, row.ours["displacement"][part].get<double>()) / row.epsilon;
  };
  auto yardstick = [areas, num](const Row& row, const Json& r) {
    const auto it = areas.find(row.shape);
    return it == areas.end() || it->second <= 0 ? 0.0 : num(r, "samples") * row.epsilon * row.epsilon / it->second;
  };
  std::vector<Column> cols;
  auto add = [&cols](std::string header, std::function<bool(const Row&)> has, std::function<double(const Row&)> value,
                     int precision) {
    cols.push_back({header,
                    [=](const Row& row) { return has(row) ? Fmt(value(row), precision) : std::string("-"); },
                    [=](const Row& row) { return has(row) ? Fmt(value(row), 9) : std::string(""); }, true});
  };
  auto add_text = [&cols](std::string header, std::function<std::string(const Row&)> text) {
    cols.push_back({header, text, text, false});
  };
  add_text("shape", [](const Row& r) { return r.shape; });
  add_text("eps", [](const Row& r) { return Fmt(r.epsilon, 3); });
  add_text("strategy", [](const Row& r) { return r.strategy; });
  add_text("status", [](const Row& r) {
    if (!r.ours.is_object()) return std::string("-");
    std::string s = r.ours.value("status", "?");
    if (HasCosts(r.ours) && !r.ours["certified"].get<bool>()) s += "*";
    return s;
  });
  add("N", ours, [num](const Row& r) { return num(r.ours, "samples"); }, 0);
  add("facets", ours, [num](const Row& r) { return num(r.ours, "facets"); }, 0);
  add("probes/N", ours, [=](const Row& r) { return per_n(r.ours, num(r.ours, "probes")); }, 2);
  add("requests/N", ours, [=](const Row& r) { return per_n(r.ours, num(r.ours, "probe_requests")); }, 2);
  add("LB/N", ours, [=](const Row& r) { return per_n(r.ours, num(r.ours, "final_edges")); }, 2);
  add("disp/(N eps)", ours, [=](const Row& r) { return disp(r, "total"); }, 2);
  add("detect", ours, [=](const Row& r) { return disp(r, "detection"); }, 2);
  add("position", ours, [=](const Row& r) { return disp(r, "positioning"); }, 2);
  add("vor/N", ours, [=](const Row& r) { return per_n(r.ours, num(r.ours, "voronoi_vertices_created")); }, 2);
  add("core us/N", ours, [=](const Row& r) { return per_n(r.ours, 1e6 * r.ours["time"]["core_s"].get<double>()); }, 1);
  add("core s", ours, [](const Row& r) { return r.ours["time"]["core_s"].get<double>(); }, 2);
  add("device s", ours, [](const Row& r) { return r.ours["time"]["device_s"].get<double>(); }, 2);
  add("mem MB", ours, [num](const Row& r) { return num(r.ours, "memory_kb") / 1024.0; }, 1);
  add_text("topology", [](const Row& r) { return TopologyCell(r.ours, Expected(r)); });
  add("N eps^2/A", ours, [=](const Row& r) { return yardstick(r, r.ours); }, 3);
  add("peer N", peer, [num](const Row& r) { return num(r.peer, "samples"); }, 0);
  add("peer s", peer, [](const Row& r) { return r.peer["time"]["wall_s"].get<double>(); }, 2);
  add("peer MB", peer, [num](const Row& r) { return num(r.peer, "memory_kb") / 1024.0; }, 1);
  add_text("peer topology", [](const Row& r) {
    if (r.peer.is_object() && !HasCosts(r.peer)) return r.peer.value("status", "?");
    return TopologyCell(r.peer, Expected(r));
  });
  add("peer N eps^2/A", peer, [=](const Row& r) { return yardstick(r, r.peer); }, 3);
  return cols;
}

std::string Markdown(const std::vector<Row>& rows, const std::vector<Column>& cols) {
  std::ostringstream out;
  out << "|";
  for (const Column& c : cols) out << " " << c.header << " |";
  out << "\n|";
  for (const Column& c : cols) out << (c.numeric ? " ---: |" : " --- |");
  out << "\n";
  for (const Row& row : rows) {
    out << "|";
    for (const Column& c : cols) out << " " << c.cell(row) << " |";
    out << "\n";
  }
  out << "\nstatus*: uncertified (epsilon >= 0.091 epsilon_s, Section 3.2). disp: displacement / (N eps), total "
         "= detect + position (Section 5.3). LB/N: final_edges / N, the Voronoi edges meeting Omega with an active "
         "endpoint at the end, a lower bound on probes/N for any edge-by-edge certification (issue 9). N eps^2/A: A = area of the finest peer mesh of the shape (ours without the peer); the "
         "peer's is ~0.65 (shared/DESIGN.md). core s / device s: wall time in the algorithm / in the analytic "
         "device (rays, move checks). mem: peak resident memory of the run above its start.\n";
  bool any_failure = false;
  for (const Row& row : rows) {
    for (const auto& [who, r] : {std::pair<const char*, const Json*>{"ours", &row.ours}, {"peer", &row.peer}}) {
      if (r->is_object() && r->value("message", "") != "") {
        if (!any_failure) out << "\nMessages:\n";
        any_failure = true;
        out << "- " << row.shape << " eps=" << Fmt(row.epsilon, 3) << " " << row.strategy << " (" << who
            << "): " << r->value("status", "?") << ": " << (*r)["message"].get<std::string>() << "\n";
      }
    }
  }
  return out.str();
}

std::string CsvEscape(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

std::string Csv(const std::vector<Row>& rows, const std::vector<Column>& cols) {
  std::ostringstream out;
  for (size_t i = 0; i < cols.size(); ++i) out << (i ? "," : "") << CsvEscape(cols[i].header);
  out << "\n";
  for (const Row& row : rows) {
    for (size_t i = 0; i < cols.size(); ++i) out << (i ? "," : "") << CsvEscape(cols[i].raw(row));
    out << "\n";
  }
  return out.str();
}

void WriteText(const std::string& path, const std::string& text) {
  if (path.empty()) return;
  if (path == "-") {
    std::cout << text << std::flush;
    return;
  }
  std::ofstream out(path);
  out << text;
  if (!out.flush()) throw std::runtime_error(path + ": cannot write");
}

std::string FindScenario(const std::string& dir, const std::string& shape) {
  if (shape.ends_with(".yaml") || shape.ends_with(".yml")) return shape;
  for (const char* ext : {".yaml", ".yml"}) {
    const fs::path p = fs::path(dir) / (shape + ext);
    if (fs::exists(p)) return p.string();
  }
  throw std::runtime_error("no scenario for shape '" + shape + "' in " + dir + " (looked for " + shape +
                           ".yaml and .yml; --scenarios DIR sets the folder)");
}

// ---------------------------------------------------------------------------------------------------------
// --mujoco-compare

/// Forwards to a device and times its moves and casts (the analytic device keeps no such split).
class TimedDevice : public ProbeDevice {
 public:
  explicit TimedDevice(ProbeDevice& inner) : inner_(inner) {}
  double move_s = 0.0, cast_s = 0.0, motion_m = 0.0;
  int64_t casts = 0;

 protected:
  void DoReset(const Vec3& start) override { inner_.Reset(start); }
  MoveReport DoMove(const Polyline& path, Vec3* reached) override {
    const auto start = std::chrono::steady_clock::now();
    MoveReport r = inner_.Move(path);
    move_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    *reached = inner_.position();
    // A move that stopped ends the run; its partial length is left out.
    if (r.ok) {
      for (size_t i = 1; i < path.size(); ++i) motion_m += (path[i] - path[i - 1]).norm();
    }
    return r;
  }
  RayHit DoCast(const Vec3& /*origin: the inner device's position*/, const Vec3& dir) override {
    const auto start = std::chrono::steady_clock::now();
    RayHit h = inner_.Cast(dir);
    cast_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ++casts;
    return h;
  }
  double DoMaxRange() const override { return inner_.max_range(); }
  double DoHeadRadius() const override { return inner_.head_radius(); }

 private:
  ProbeDevice& inner_;
};

struct CompareRow {
  std::string scenario, world, status;
  int64_t samples = 0, probes = 0;
  double motion_m = 0.0, wall_s = 0.0, build_s = 0.0, us_per_probe = 0.0, ms_per_m = 0.0;
  int64_t contacts = -1;       ///< MuJoCo only; -1 in the analytic world
  double min_clearance = 0.0;  ///< [m], MuJoCo only (negative: penetration)
};

std::string StatusName(RunStatus s) {
  switch (s) {
    case RunStatus::kConverged: return "converged";
    case RunStatus::kBudgetExhausted: return "budget_exhausted";
    case RunStatus::kDeviceFault: return "device_fault";
    case RunStatus::kInvalidInput: return "invalid_input";
  }
  return "?";
}

int MujocoCompare(const std::vector<std::string>& paths, const std::vector<std::string>& overrides) {
#if SHAPEPROBE_HAS_MUJOCO
  std::vector<CompareRow> rows;
  for (const std::string& path : paths) {
    const sim::Scenario s = sim::LoadScenario(path, overrides);
    if (s.world.type != sim::WorldSpec::Type::kMujoco || !s.world.has_shape) {
      throw std::invalid_argument(s.path + ": --mujoco-compare needs a mujoco world with world.shape (the analytic twin)");
    }
    s.probe.Validate();
    for (const bool mujoco : {false, true}) {
      CompareRow row;
      row.scenario = s.name;
      row.world = mujoco ? "mujoco" : "analytic";
      const auto start = std::chrono::steady_clock::now();
      std::unique_ptr<ProbeDevice> device;
      if (mujoco) {
        device = sim::MakeMujocoDevice(s);
      } else {
        device = std::make_unique<sim::AnalyticDevice>(sim::ImplicitShape::Compile(s.world.shape),
                                                       sim::AnalyticOptionsFor(s));
      }
      row.build_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      TimedDevice timed(*device);
      ProbeOptions probe = s.probe;
      probe.record_trajectory = false;
      const ProbeResult r = Probe(timed, probe);
      row.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      row.status = StatusName(r.status);
      row.samples = static_cast<int64_t>(r.samples.size());
      row.probes = r.costs.probes;
      row.motion_m = timed.motion_m;
      row.us_per_probe = timed.casts > 0 ? 1e6 * timed.cast_s / timed.casts : 0.0;
      row.ms_per_m = timed.motion_m > 0.0 ? 1e3 * timed.move_s / timed.motion_m : 0.0;
      if (auto* mj = dynamic_cast<sim::MujocoDevice*>(device.get())) {
        row.contacts = mj->stats().contacts;
        row.min_clearance = mj->stats().min_clearance;
      }
      std::fprintf(stderr, "%s %s: %s N=%lld %.2f s\n", row.scenario.c_str(), row.world.c_str(), row.status.c_str(),
                   static_cast<long long>(row.samples), row.wall_s);
      rows.push_back(row);
    }
  }
  std::printf("| scenario | world | status | N | probes | motion [m] | wall [s] | build [s] | per probe [us] | "
              "per metre [ms] | contacts | min clearance [m] |\n");
  std::printf("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n");
  for (const CompareRow& r : rows) {
    std::printf("| %s | %s | %s | %lld | %lld | %.1f | %.2f | %.2f | %.1f | %.2f | %s | %s |\n", r.scenario.c_str(),
                r.world.c_str(), r.status.c_str(), static_cast<long long>(r.samples),
                static_cast<long long>(r.probes), r.motion_m, r.wall_s, r.build_s, r.us_per_probe, r.ms_per_m,
                r.contacts < 0 ? "-" : std::to_string(r.contacts).c_str(),
                r.contacts < 0 ? "-" : std::to_string(r.min_clearance).c_str());
  }
  std::printf("\nper probe: wall time of one ray (MuJoCo: orientation, rangefinder, object ray, ground-truth check); "
              "per metre: wall time of device motion per metre of the laser origin's path (MuJoCo: a pose with "
              "collision every half head radius).\n");
  return 0;
#else
  (void)paths;
  (void)overrides;
  throw std::invalid_argument("--mujoco-compare: this shapeprobe_bench was built without MuJoCo");
#endif
}

// ---------------------------------------------------------------------------------------------------------
// --dynamic

struct DynamicRow {
  std::string scenario, status;
  int64_t samples = 0, kinematic_samples = 0;
  bool same_run = false;        ///< same samples (bitwise, in order) and the same mesh as kinematic mode
  double kinematic_wall_s = 0.0, wall_s = 0.0;
  double cpu_s = 0.0;  ///< processor time of the dynamic run [s] (wall time on a loaded machine is not)
  std::map<std::string, double> metrics;  ///< the dynamic device's mujoco.* metrics
  double metric(const std::string& key) const {
    const auto it = metrics.find(key);
    return it == metrics.end() ? NAN : it->second;
  }
};

int DynamicBench(const std::vector<std::string>& paths, const std::vector<std::string>& overrides) {
#if SHAPEPROBE_HAS_MUJOCO
  std::vector<DynamicRow> rows;
  int failures = 0;
  for (const std::string& path : paths) {
    sim::Scenario s = sim::LoadScenario(path, overrides);
    if (s.world.type != sim::WorldSpec::Type::kMujoco) {
      throw std::invalid_argument(s.path + ": --dynamic needs a mujoco world");
    }
    s.probe.Validate();
    s.probe.record_trajectory = false;
    DynamicRow row;
    row.scenario = s.name;
    ProbeResult kinematic;
    for (const std::string mode : {"kinematic", "dynamic"}) {
      s.world.mujoco.mode = mode;
      const auto start = std::chrono::steady_clock::now();
      const std::clock_t cpu_start = std::clock();
      std::unique_ptr<ProbeDevice> device = sim::MakeMujocoDevice(s);
      ProbeResult r = Probe(*device, s.probe);
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      const double cpu = static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC;
      std::fprintf(stderr, "%s %s: %s N=%zu %.2f s%s%s\n", s.name.c_str(), mode.c_str(), StatusName(r.status).c_str(),
                   r.samples.size(), wall, r.message.empty() ? "" : " -- ", r.message.c_str());
      if (mode == "kinematic") {
        row.kinematic_wall_s = wall;
        row.kinematic_samples = static_cast<int64_t>(r.samples.size());
        kinematic = std::move(r);
        continue;
      }
      row.wall_s = wall;
      row.cpu_s = cpu;
      row.status = StatusName(r.status);
      row.samples = static_cast<int64_t>(r.samples.size());
      row.same_run = r.samples == kinematic.samples && r.mesh.triangles == kinematic.mesh.triangles;
      for (const auto& [key, value] : dynamic_cast<sim::MujocoDevice&>(*device).Metrics()) row.metrics[key] = value;
      std::fprintf(stderr, "%s dynamic: robot time %.1f s, CPU %.2f s, same run as kinematic: %s\n", s.name.c_str(),
                   row.metric("mujoco.robot_time_s"), row.cpu_s, row.same_run ? "yes" : "no");
      failures += r.status != RunStatus::kConverged && r.status != RunStatus::kBudgetExhausted;
    }
    rows.push_back(row);
  }
  std::printf("| scenario | status | N | same run as kinematic | robot time [s] | motion / reorient / settle [s] | "
              "wall [s] (kinematic) | CPU [s] | real-time factor wall / CPU | tracking max / RMS [m] | tolerance [m] | "
              "bandwidth [Hz] | path deviation max [m] | contacts | min clearance [m] |\n");
  std::printf("| --- | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n");
  for (const DynamicRow& r : rows) {
    const double robot = r.metric("mujoco.robot_time_s");
    const double reorient = r.metric("mujoco.dynamic.reorientation_time_s");
    const double settle = r.metric("mujoco.dynamic.settle_time_s");
    std::printf("| %s | %s | %lld | %s | %.1f | %.1f / %.1f / %.1f | %.2f (%.2f) | %.2f | %.0f / %.0f | %.3g / %.3g | "
                "%.3g | %.1f | %.3g | %.0f | %.3g |\n",
                r.scenario.c_str(), r.status.c_str(), static_cast<long long>(r.samples),
                r.same_run ? "yes" : ("no (kinematic N = " + std::to_string(r.kinematic_samples) + ")").c_str(), robot,
                robot - reorient, reorient, settle, r.wall_s, r.kinematic_wall_s, r.cpu_s,
                r.wall_s > 0.0 ? robot / r.wall_s : 0.0, r.cpu_s > 0.0 ? robot / r.cpu_s : 0.0,
                r.metric("mujoco.dynamic.tracking_error_max"), r.metric("mujoco.dynamic.tracking_error_rms"),
                r.metric("mujoco.dynamic.tracking_tolerance"), r.metric("mujoco.dynamic.bandwidth_hz"),
                r.metric("mujoco.dynamic.path_deviation_max"), r.metric("mujoco.contacts"),
                r.metric("mujoco.min_clearance"));
  }
  std::printf("\nrobot time: simulated time of all moves and head re-orientations, settling included (motion = moves "
              "with their settling, reorient = re-orientations with theirs, settle = all settling); wall: the whole "
              "dynamic run (build, core, physics), CPU: its processor time; real-time factor = robot time / wall "
              "(or CPU) time; tracking: laser origin vs its planned point at each 2 ms step; path deviation: its "
              "distance from the planned polyline; same run: identical samples (bitwise) and mesh as the kinematic "
              "run.\n");
  return failures == 0 ? 0 : 1;
#else
  (void)paths;
  (void)overrides;
  throw std::invalid_argument("--dynamic: this shapeprobe_bench was built without MuJoCo");
#endif
}

// ---------------------------------------------------------------------------------------------------------
// --formulas: the analytic device's formula evaluation, muparser's evaluator against ImplicitShape's own run
// of its bytecode, point by point (Value) and ImplicitShape::kBatch points at a time (Values), on points spread
// over each scenario's Omega; all three must agree bitwise (exit 1 otherwise).

int FormulaBench(const BenchOptions& bench) {
  constexpr int kPoints = 1 << 17, kRounds = 3;
  std::printf("| shape | muparser ns/eval | own ns/eval | own batch ns/eval | batch speed-up | own bytecode |\n"
              "|---|---:|---:|---:|---:|---|\n");
  bool all_same = true;
  for (const std::string& name : bench.shapes) {
    const sim::Scenario s = sim::LoadScenario(FindScenario(bench.scenario_dir, name), bench.overrides);
    const auto own = sim::ImplicitShape::Compile(s.world.shape);
    const auto reference = sim::ImplicitShape::Compile(s.world.shape, /*own_bytecode=*/false);
    const Vec3 c = s.probe.omega.center;
    const double r = s.probe.omega.CircumRadius();
    uint64_t state = 1;  // the points: a fixed sequence (no seed to print)
    const auto unit = [&]() {
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      return static_cast<double>(state >> 11) * 0x1.0p-53;
    };
    std::vector<Vec3> points(kPoints);
    for (Vec3& p : points) p = c + r * Vec3(2.0 * unit() - 1.0, 2.0 * unit() - 1.0, 2.0 * unit() - 1.0);
    std::vector<double> a(kPoints), b(kPoints), v(kPoints);
    const auto fastest_ns = [&](const std::function<void()>& f) {
      double best = 1e300;
      for (int round = 0; round < kRounds; ++round) {
        const auto t0 = std::chrono::steady_clock::now();
        f();
        best = std::min(best, std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count());
      }
      return best / kPoints;
    };
    const double t_ref = fastest_ns([&] { for (int i = 0; i < kPoints; ++i) a[i] = reference->Value(points[i]); });
    const double t_own = fastest_ns([&] { for (int i = 0; i < kPoints; ++i) b[i] = own->Value(points[i]); });
    const double t_batch = fastest_ns([&] { own->Values(points.data(), kPoints, v.data()); });
    bool same = true;
    for (int i = 0; i < kPoints; ++i)
      same = same && std::memcmp(&a[i], &b[i], sizeof(double)) == 0 && std::memcmp(&a[i], &v[i], sizeof(double)) == 0;
    all_same = all_same && same;
    std::printf("| %s | %.1f | %.1f | %.1f | %.2fx | %s |\n", name.c_str(), t_ref, t_own, t_batch, t_ref / t_batch,
                !own->RunsOwnBytecode() ? "no (muparser)" : same ? "yes, bitwise muparser's" : "MISMATCH");
  }
  std::fflush(stdout);
  return all_same ? 0 : 1;
}

int Main(int argc, char** argv) {
  BenchOptions bench;
  std::string shapes, epsilons, strategies;
  CLI::App app{"shapeprobe benchmark: probing costs on the reference shapes beside CGAL's surface mesher"};
  app.add_option("--scenarios", bench.scenario_dir, "folder of the shape scenarios")->capture_default_str();
  app.add_option("--shapes", shapes, "comma-separated shape names (scenario stems) or .yaml paths");
  app.add_option("--eps", epsilons, "comma-separated epsilons [m] (default 0.2,0.1,0.05,0.025)");
  app.add_option("--strategy", strategies, "comma-separated: paper, nearest, shortest, nearest_shortest, nearest_shortest_line, paper_reuse, "
                 "nearest_shortest_reuse, nearest_shortest_line_reuse, nearest_shortest_reuse_defer, "
                 "nearest_shortest_line_reuse_defer");
  app.add_option("--set", bench.overrides, "scenario override key.path=value (repeatable)");
  app.add_option("--max-samples", bench.max_samples, "sample budget per run (0: the scenario's)");
  app.add_option("--max-wall-time", bench.max_wall_time_s, "wall-time budget per run [s] (0: the scenario's)");
  app.add_option("--hard-timeout", bench.hard_timeout_s, "kill a run after this long [s] (0: never)");
  app.add_flag("!--no-peer", bench.peer, "skip CGAL's mesher");
  bool peer_only = false;
  app.add_flag("--peer-only", peer_only, "run only CGAL's mesher");
  app.add_flag("!--no-fork", bench.fork, "run in this process (memory is then a high-water mark)");
  app.add_flag("--check-invariants", bench.check_invariants, "expensive core checks after every insertion");
  app.add_option("--repeat", bench.repeat,
                 "run the whole grid this many rounds: each run's costs and mesh must match its first round's "
                 "bitwise (else it fails as nondeterministic); the times are each run's fastest round")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  app.add_option("--csv", bench.csv_path, "write the table as CSV");
  app.add_option("--json", bench.json_path, "write every record as JSON");
  app.add_option("--markdown", bench.markdown_path, "write the markdown table here instead of stdout");
  std::string mujoco_compare;
  app.add_option("--mujoco-compare", mujoco_compare,
                 "comma-separated MuJoCo scenario files: each in MuJoCo and in its analytic twin, time per probe "
                 "and per metre");
  std::string dynamic;
  bool formulas = false;
  app.add_flag("--formulas", formulas,
               "time the shapes' formula evaluation (muparser, own bytecode, own bytecode in batches) on points of "
               "Omega; exit 1 unless all agree bitwise");
  app.add_option("--dynamic", dynamic,
                 "comma-separated MuJoCo scenario files: each in kinematic and dynamic mode, robot time, wall time, "
                 "real-time factor, tracking error, path deviation, contacts");
  CLI11_PARSE(app, argc, argv);
  if (peer_only) bench.probe = false;

  auto split = [](const std::string& s) {
    std::vector<std::string> out;
    std::stringstream in(s);
    for (std::string item; std::getline(in, item, ',');) {
      if (!item.empty()) out.push_back(item);
    }
    return out;
  };
  if (!mujoco_compare.empty()) return MujocoCompare(split(mujoco_compare), bench.overrides);
  if (!dynamic.empty()) return DynamicBench(split(dynamic), bench.overrides);
  if (!shapes.empty()) bench.shapes = split(shapes);
  if (formulas) return FormulaBench(bench);
  if (!epsilons.empty()) {
    bench.epsilons.clear();
    for (const std::string& e : split(epsilons)) {
      size_t used = 0;
      double value = 0.0;
      try {
        value = std::stod(e, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != e.size() || !(value > 0.0)) throw std::invalid_argument("--eps: '" + e + "' is not a positive number");
      bench.epsilons.push_back(value);
    }
  }
  if (!strategies.empty()) bench.strategies = split(strategies);
  std::vector<const Strategy*> chosen;
  for (const std::string& name : bench.strategies) {
    const auto it = std::find_if(Strategies().begin(), Strategies().end(), [&](const Strategy& s) { return s.name == name; });
    if (it == Strategies().end()) {
      throw std::invalid_argument("--strategy: unknown '" + name + "' (allowed: paper, nearest, shortest, nearest_shortest, nearest_shortest_line, "
                                  "paper_reuse, nearest_shortest_reuse, nearest_shortest_line_reuse, "
                                  "nearest_shortest_reuse_defer, nearest_shortest_line_reuse_defer)");
    }
    chosen.push_back(&*it);
  }

  // Load and compile everything first, so a bad scenario fails before hours of runs.
  struct Loaded {
    std::string name;
    sim::Scenario scenario;
    std::shared_ptr<const sim::ImplicitShape> shape;
  };
  std::vector<Loaded> loaded;
  for (const std::string& s : bench.shapes) {
    Loaded l;
    l.scenario = sim::LoadScenario(FindScenario(bench.scenario_dir, s), bench.overrides);
    if (l.scenario.world.type != sim::WorldSpec::Type::kAnalytic || !l.scenario.world.has_shape) {
      throw std::invalid_argument(l.scenario.path + ": the bench needs an analytic world with a shape");
    }
    l.name = fs::path(s).stem().string();
    l.shape = sim::ImplicitShape::Compile(l.scenario.world.shape);
    loaded.push_back(std::move(l));
  }

  std::fprintf(stderr, "heap pages: %s\n", sim::HeapUsesHugePages() ? "huge (glibc.malloc.hugetlb=1)" : "4 KB");
  std::vector<Row> rows;
  const size_t per_round = loaded.size() * bench.epsilons.size() * (bench.probe ? chosen.size() : 1);
  const size_t total = per_round * (bench.probe ? static_cast<size_t>(bench.repeat) : 1);  // the peer runs once
  size_t done = 0;
  for (int round = 0; round < bench.repeat; ++round) {
    size_t index = 0;  // of the row this job fills (round 0) or merges into
    for (const Loaded& l : loaded) {
      for (double eps : bench.epsilons) {
        Job job{&l.scenario, l.shape, l.name, eps, nullptr};
        Json peer;
        if (bench.peer && round == 0) {
          peer = RunMeasured([&] { return RunPeer(job); }, bench);
          std::fprintf(stderr, "  peer %s eps=%g: %s N=%lld %.2f s %.1f MB\n", l.name.c_str(), eps,
                       peer.value("status", "?").c_str(), static_cast<long long>(peer.value("samples", int64_t{0})),
                       HasCosts(peer) ? peer["time"]["wall_s"].get<double>() : 0.0,
                       peer.value("memory_kb", int64_t{0}) / 1024.0);
        }
        const std::vector<const Strategy*> runs = bench.probe ? chosen : std::vector<const Strategy*>{nullptr};
        for (const Strategy* strategy : runs) {
          const size_t at = index++;
          if (round > 0 && !strategy) continue;  // the peer runs once
          Json ours;
          if (strategy) {
            job.strategy = strategy;
            const auto start = std::chrono::steady_clock::now();
            ours = RunMeasured([&] { return RunProber(job, bench); }, bench);
            const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            std::fprintf(stderr, "[%zu/%zu] %s eps=%g %s%s: %s N=%lld %.2f s %.1f MB%s%s\n", ++done, total,
                         l.name.c_str(), eps, strategy->name.c_str(),
                         bench.repeat > 1 ? (" (round " + std::to_string(round + 1) + ")").c_str() : "",
                         ours.value("status", "?").c_str(), static_cast<long long>(ours.value("samples", int64_t{0})),
                         s, ours.value("memory_kb", int64_t{0}) / 1024.0,
                         ours.value("message", "").empty() ? "" : " -- ", ours.value("message", "").c_str());
          } else {
            std::fprintf(stderr, "[%zu/%zu] %s eps=%g (peer only)\n", ++done, total, l.name.c_str(), eps);
          }
          if (round == 0) {
            rows.push_back(Row{l.name, l.scenario.path, eps, strategy ? strategy->name : "-", std::move(ours), peer});
          } else {
            const bool was_bad = rows[at].ours.value("status", "") == "nondeterministic";
            MergeRound(&rows[at].ours, ours, round);
            if (!was_bad && rows[at].ours.value("status", "") == "nondeterministic")
              std::fprintf(stderr, "    %s\n", rows[at].ours.value("message", "").c_str());
          }
        }
      }
    }
  }

  const std::vector<Column> cols = Columns(ReferenceAreas(rows));
  WriteText(bench.markdown_path.empty() ? "-" : bench.markdown_path, Markdown(rows, cols));
  WriteText(bench.csv_path, Csv(rows, cols));
  if (!bench.json_path.empty()) {
    Json all = Json::array();
    for (const Row& row : rows) {
      all.push_back(Json{{"shape", row.shape},
                         {"scenario", row.scenario_path},
                         {"epsilon", row.epsilon},
                         {"strategy", row.strategy},
                         {"ours", row.ours},
                         {"peer", row.peer}});
    }
    WriteText(bench.json_path, all.dump(2) + "\n");
  }
  // Exit status 1 when a run failed (an error, a crash, a fault); a budget ending a run is not a failure.
  int failures = 0;
  for (const Row& row : rows) {
    for (const Json* r : {&row.ours, &row.peer}) {
      if (!r->is_object()) continue;
      const std::string status = r->value("status", "");
      failures += status != "converged" && status != "budget_exhausted";
    }
  }
  return failures == 0 ? 0 : 1;
}

}  // namespace
}  // namespace shapeprobe::bench

int main(int argc, char** argv) {
  shapeprobe::sim::UseHugePagesForHeap(argv);
  try {
    return shapeprobe::bench::Main(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shapeprobe_bench: %s\n", e.what());
    return 2;
  }
}
