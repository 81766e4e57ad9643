#include "sim/replay.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <unistd.h>

#include "sim/mesh_io.h"
#include "sim/run_writer.h"

namespace shapeprobe::sim {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

[[noreturn]] void Fail(const std::string& what) {
  std::fprintf(stderr, "shapeprobe internal error (sim/replay): %s\n", what.c_str());
  std::abort();
}

[[noreturn]] void Bad(const std::string& what) { throw RunDirectoryError(what); }

std::string ReadText(const fs::path& path, const std::string& role) {
  std::error_code ec;
  if (!fs::exists(path, ec)) Bad(path.string() + ": missing (" + role + ")");
  std::ifstream in(path, std::ios::binary);
  if (!in) Bad(path.string() + ": cannot open (" + role + ")");
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) Bad(path.string() + ": read error");
  return s.str();
}

const Json& Key(const Json& j, const char* key, const std::string& file) {
  auto it = j.find(key);
  if (it == j.end()) Bad(file + ": missing key \"" + key + "\"");
  return *it;
}

double NumberKey(const Json& j, const char* key, const std::string& file) {
  const Json& v = Key(j, key, file);
  if (!v.is_number()) Bad(file + ": \"" + key + "\" is not a number");
  return v.get<double>();
}

std::vector<Vec3> ReadSamples(const fs::path& path) {
  const std::string text = ReadText(path, "the samples E");
  std::vector<Vec3> samples;
  std::istringstream in(text);
  std::string line;
  int64_t number = 0;
  while (std::getline(in, line)) {
    ++number;
    const std::string where = path.string() + ":" + std::to_string(number);
    std::istringstream fields(line);
    Vec3 p;
    std::string rest;
    if (!(fields >> p.x() >> p.y() >> p.z())) Bad(where + ": expected three numbers \"x y z\"");
    if (fields >> rest) Bad(where + ": unexpected text after \"x y z\": \"" + rest + "\"");
    if (!p.allFinite()) Bad(where + ": coordinates are not finite");
    samples.push_back(p);
  }
  return samples;
}

using PointKey = std::array<double, 3>;
PointKey KeyOf(const Vec3& p) { return {p.x(), p.y(), p.z()}; }

// Writes the resolved scenario (JSON is YAML) to a temporary file and loads it with the scenario loader.
Scenario LoadResolvedScenario(Json scenario, const std::string& metrics_file) {
  // Runs written before the manifold rounds (stop 27) ended as the paper's algorithm ends: re-running them with
  // the rounds would ask for rays beyond the log.
  if (scenario.is_object() && !scenario.contains("manifold")) scenario["manifold"] = false;
  static std::atomic<int> counter{0};
  const fs::path tmp = fs::temp_directory_path() / ("shapeprobe_replay_scenario_" + std::to_string(::getpid()) +
                                                    "_" + std::to_string(counter++) + ".yaml");
  struct Remove {
    fs::path path;
    ~Remove() {
      std::error_code ec;
      fs::remove(path, ec);
    }
  } remove{tmp};
  {
    std::ofstream out(tmp, std::ios::binary);
    out << scenario.dump(2) << "\n";
    if (!out) Bad(tmp.string() + ": cannot write a temporary copy of the scenario of " + metrics_file);
  }
  try {
    return LoadScenario(tmp.string());
  } catch (const ScenarioError& e) {  // blamed on metrics.json's "scenario", not on the temporary copy
    std::string what = e.what();
    if (what.rfind(e.where(), 0) == 0) what = metrics_file + " \"scenario\"" + what.substr(e.where().size());
    throw std::runtime_error(what);
  }
}

}  // namespace

double Circumradius(const Vec3& a, const Vec3& b, const Vec3& c) {
  const double ab = (b - a).norm(), bc = (c - b).norm(), ca = (a - c).norm();
  const double area2 = (b - a).cross(c - a).norm();  // twice the area
  if (!(area2 > 0.0)) return std::numeric_limits<double>::infinity();
  return ab * bc * ca / (2.0 * area2);
}

RunData LoadRunDirectory(const std::string& dir) {
  RunData run;
  run.dir = dir;
  std::error_code ec;
  const fs::path d(dir);
  if (!fs::exists(d, ec)) Bad(dir + ": no such run directory");
  if (!fs::is_directory(d, ec)) Bad(dir + ": not a directory (expected a run directory from `shapeprobe run`)");

  // metrics.json is written last: without it the run directory is incomplete.
  const fs::path metrics_path = d / kMetricsFile;
  if (!fs::exists(metrics_path, ec)) {
    const bool some = fs::exists(d / kTrajectoryFile, ec) || fs::exists(d / kSamplesFile, ec);
    Bad(metrics_path.string() + ": missing; " +
        (some ? "the run directory is incomplete (the run stopped before writing it)"
              : "this is not a run directory (expected mesh.off, samples.xyz, trajectory.jsonl, metrics.json)"));
  }
  const std::string metrics_file = metrics_path.string();
  Json metrics;
  try {
    metrics = Json::parse(ReadText(metrics_path, "the run's costs and status"));
  } catch (const Json::parse_error& e) {
    Bad(metrics_file + ": not valid JSON (truncated or corrupt?): " + e.what());
  }
  if (!metrics.is_object()) Bad(metrics_file + ": not a JSON object");
  const Json& format = Key(metrics, "format", metrics_file);
  if (!format.is_string() || format.get<std::string>() != "shapeprobe-metrics")
    Bad(metrics_file + ": \"format\" is not \"shapeprobe-metrics\"");

  try {
    const Json& name = Key(metrics, "name", metrics_file);
    const Json& status = Key(metrics, "status", metrics_file);
    const Json& message = Key(metrics, "message", metrics_file);
    const Json& partial = Key(metrics, "partial", metrics_file);
    if (!name.is_string() || !status.is_string() || !message.is_string() || !partial.is_boolean())
      Bad(metrics_file + ": \"name\", \"status\", \"message\" must be strings and \"partial\" a boolean");
    run.name = name.get<std::string>();
    run.status = status.get<std::string>();
    run.message = message.get<std::string>();
    run.partial = partial.get<bool>();
    run.epsilon = NumberKey(metrics, "epsilon", metrics_file);
    if (!(run.epsilon > 0.0) || !std::isfinite(run.epsilon)) Bad(metrics_file + ": \"epsilon\" must be > 0");
    const double probes = NumberKey(metrics, "probes", metrics_file);
    run.probes_total = static_cast<int64_t>(probes);
    run.displacement_total = NumberKey(Key(metrics, "displacement", metrics_file), "total", metrics_file);
    const int64_t sample_count = static_cast<int64_t>(NumberKey(metrics, "samples", metrics_file));
    const int64_t event_count = static_cast<int64_t>(NumberKey(metrics, "trajectory_events", metrics_file));

    try {
      run.events = ReadEventLog((d / kTrajectoryFile).string());
    } catch (const std::runtime_error& e) {
      Bad(e.what());
    }
    if (static_cast<int64_t>(run.events.size()) != event_count) {
      Bad((d / kTrajectoryFile).string() + ": " + std::to_string(run.events.size()) + " events, but " +
          metrics_file + " says " + std::to_string(event_count) + " (truncated or from another run?)");
    }
    run.samples = ReadSamples(d / kSamplesFile);
    if (static_cast<int64_t>(run.samples.size()) != sample_count) {
      Bad((d / kSamplesFile).string() + ": " + std::to_string(run.samples.size()) + " samples, but " +
          metrics_file + " says " + std::to_string(sample_count));
    }
    int64_t k = 0, probe_events = 0;
    for (size_t i = 0; i < run.events.size(); ++i) {
      const EventView e = run.events[i];
      if (e.kind == TrajectoryEvent::Kind::kProbe) ++probe_events;
      if (e.kind != TrajectoryEvent::Kind::kSample) continue;
      if (k >= sample_count || !(e.origin == run.samples[k])) {
        Bad((d / kTrajectoryFile).string() + ":" + std::to_string(i + 1) + ": sample event " + std::to_string(k) +
            (k >= sample_count ? " beyond the " + std::to_string(sample_count) + " samples of samples.xyz"
                               : " differs from line " + std::to_string(k + 1) + " of samples.xyz"));
      }
      ++k;
    }
    if (k != sample_count) {
      Bad((d / kTrajectoryFile).string() + ": " + std::to_string(k) + " sample events, but samples.xyz has " +
          std::to_string(sample_count));
    }
    if (probe_events != run.probes_total) {
      Bad((d / kTrajectoryFile).string() + ": " + std::to_string(probe_events) + " probe events, but " +
          metrics_file + " says \"probes\": " + std::to_string(run.probes_total));
    }

    try {
      run.mesh = ReadMesh((d / kMeshOffFile).string());
    } catch (const MeshIoError& e) {
      Bad(std::string(e.what()) + (fs::exists(d / kMeshOffFile, ec) ? "" : " (the final mesh is missing)"));
    }
    std::map<PointKey, int> sample_index;
    for (size_t i = 0; i < run.samples.size(); ++i) sample_index.emplace(KeyOf(run.samples[i]), static_cast<int>(i));
    for (size_t v = 0; v < run.mesh.vertices.size(); ++v) {
      if (!sample_index.contains(KeyOf(run.mesh.vertices[v]))) {
        Bad((d / kMeshOffFile).string() + ": vertex " + std::to_string(v) +
            " is not one of the samples of samples.xyz (the mesh is from another run?)");
      }
    }

    auto scenario = metrics.find("scenario");
    if (scenario == metrics.end() || !scenario->is_object()) {
      run.scenario_problem = metrics_file + ": no resolved scenario (the object cannot be shown)";
    } else {
      try {
        run.scenario = LoadResolvedScenario(*scenario, metrics_file);
      } catch (const std::exception& e) {
        run.scenario_problem = metrics_file + ": the run's scenario does not load any more: " + e.what();
      }
    }
  } catch (const Json::exception& e) {
    Bad(metrics_file + ": unexpected content: " + e.what());
  }

  if (run.partial) {
    run.notes.push_back("partial run (status " + run.status + (run.message.empty() ? "" : ": " + run.message) +
                        "): the replay shows what was done before it stopped");
  }
  if (!run.scenario_problem.empty()) run.notes.push_back(run.scenario_problem);
  return run;
}

bool Layers::ToggleKey(char key) {
  if (key < '1' || key >= '1' + kLayerCount) return false;
  Toggle(static_cast<Layer>(key - '1'));
  return true;
}

const char* Layers::Name(Layer layer) {
  switch (layer) {
    case Layer::kGantry: return "gantry";
    case Layer::kBeam: return "beam";
    case Layer::kSamples: return "samples";
    case Layer::kFacets: return "facets";
    case Layer::kPaths: return "paths";
    case Layer::kObject: return "object";
    case Layer::kVoronoi: return "voronoi";
  }
  return "?";
}

std::string Layers::Describe() const {
  std::string s;
  for (int i = 0; i < kLayerCount; ++i) {
    if (i > 0) s += "  ";
    s += std::to_string(i + 1) + " " + Name(static_cast<Layer>(i)) + (on_[i] ? " [on]" : " [off]");
  }
  return s;
}

Replay::Replay(RunData run, const ReplayOptions& options) : run_(std::move(run)) {
  const int64_t n = size();
  samples_before_.assign(n + 1, 0);
  probes_before_.assign(n + 1, 0);
  moves_before_.assign(n + 1, 0);
  displacement_before_.assign(n + 1, 0.0);
  last_probe_before_.assign(n + 1, -1);
  last_locate_before_.assign(n + 1, -1);
  std::vector<int64_t> sample_appears;  // position at which sample k appears
  for (int64_t i = 0; i < n; ++i) {
    const EventView e = run_.events[i];
    samples_before_[i + 1] = samples_before_[i];
    probes_before_[i + 1] = probes_before_[i];
    moves_before_[i + 1] = moves_before_[i];
    displacement_before_[i + 1] = displacement_before_[i];
    last_probe_before_[i + 1] = last_probe_before_[i];
    last_locate_before_[i + 1] = last_locate_before_[i];
    switch (e.kind) {
      case TrajectoryEvent::Kind::kMove:
        ++moves_before_[i + 1];
        displacement_before_[i + 1] += PathLength(e.path);
        last_locate_before_[i + 1] = i;
        break;
      case TrajectoryEvent::Kind::kProbe:
        ++probes_before_[i + 1];
        last_probe_before_[i + 1] = i;
        last_locate_before_[i + 1] = i;
        break;
      case TrajectoryEvent::Kind::kSample:
        ++samples_before_[i + 1];
        sample_appears.push_back(i + 1);
        break;
    }
  }
  if (static_cast<int64_t>(sample_appears.size()) != static_cast<int64_t>(run_.samples.size())) {
    Fail("Replay: " + std::to_string(sample_appears.size()) + " sample events for " +
         std::to_string(run_.samples.size()) + " samples (RunData not from LoadRunDirectory?)");
  }
  std::map<PointKey, int64_t> appears;
  std::map<PointKey, int> index;
  for (size_t k = 0; k < run_.samples.size(); ++k) {
    appears.emplace(KeyOf(run_.samples[k]), sample_appears[k]);
    index.emplace(KeyOf(run_.samples[k]), static_cast<int>(k));
  }

  const size_t facets = run_.mesh.triangles.size();
  facet_appears_.resize(facets);
  facet_radius_.resize(facets);
  facet_samples_.resize(facets);
  for (size_t f = 0; f < facets; ++f) {
    const auto& t = run_.mesh.triangles[f];
    int64_t when = 0;
    for (int k = 0; k < 3; ++k) {
      const int v = t[k];
      auto it = appears.find(KeyOf(run_.mesh.vertices.at(v)));
      if (it == appears.end()) Fail("Replay: mesh vertex " + std::to_string(v) + " is not a sample");
      when = std::max(when, it->second);
      facet_samples_[f][k] = index.at(KeyOf(run_.mesh.vertices[v]));
    }
    // Smallest first, keeping the mesh's outward orientation.
    std::array<int, 3>& t3 = facet_samples_[f];
    std::rotate(t3.begin(), std::min_element(t3.begin(), t3.end()), t3.end());
    facet_appears_[f] = when;
    facet_radius_[f] =
        Circumradius(run_.mesh.vertices[t[0]], run_.mesh.vertices[t[1]], run_.mesh.vertices[t[2]]);
  }
  facets_by_appearance_.resize(facets);
  for (size_t f = 0; f < facets; ++f) facets_by_appearance_[f] = static_cast<int>(f);
  std::stable_sort(facets_by_appearance_.begin(), facets_by_appearance_.end(),
                   [this](int a, int b) { return facet_appears_[a] < facet_appears_[b]; });
  if (options.rerun_core) history_ = std::make_unique<ReplayHistory>(run_, options.max_recorded_steps);
}

std::string Replay::core_note() const {
  if (!history_) return "Del^v approximated from the final mesh, no Voronoi graph (the core is not re-run)";
  if (history_->available()) return "";
  return "Del^v approximated from the final mesh, no Voronoi graph: " + history_->problem();
}

bool Replay::Step() {
  if (at_end()) return false;
  ++position_;
  return true;
}

bool Replay::StepBack() {
  if (position_ == 0) return false;
  --position_;
  return true;
}

void Replay::Seek(int64_t position) { position_ = std::clamp<int64_t>(position, 0, size()); }

int64_t Replay::NextSamplePosition() const {
  for (int64_t p = position_ + 1; p <= size(); ++p) {
    if (run_.events.kind(p - 1) == TrajectoryEvent::Kind::kSample) return p;
  }
  return size();
}

ReplayState Replay::StateAt(int64_t position) const {
  if (position < 0 || position > size()) {
    throw std::invalid_argument("Replay::StateAt: position " + std::to_string(position) + " outside [0, " +
                                std::to_string(size()) + "]");
  }
  ReplayState s;
  s.position = position;
  s.event_count = size();
  s.samples = samples_before_[position];
  s.probes = probes_before_[position];
  s.moves = moves_before_[position];
  s.displacement = displacement_before_[position];
  const int64_t locate = last_locate_before_[position];
  if (locate >= 0) {
    const EventView e = run_.events[locate];
    s.has_device = true;
    s.device = e.kind == TrajectoryEvent::Kind::kMove ? e.path.back() : e.origin;
  }
  const int64_t probe = last_probe_before_[position];
  if (probe >= 0) {
    const EventView e = run_.events[probe];
    Beam b;
    b.origin = e.origin;
    b.hit = e.result.hit;
    double range = e.result.distance;
    if (!b.hit) {
      range = 0.0;
      if (run_.scenario) {
        const Scenario& sc = *run_.scenario;
        range = sc.device.max_range > 0.0 ? sc.device.max_range
                                          : 2.0 * sc.probe.omega.Inflated(sc.probe.standoff).CircumRadius();
      }
      if (!(range > 0.0)) range = 1.0;
    }
    b.end = b.hit ? e.result.point : Vec3(e.origin + range * e.dir);
    b.event = probe;
    s.beam = b;
  }
  if (position > 0 && run_.events.kind(position - 1) == TrajectoryEvent::Kind::kMove) {
    s.current_path.assign(run_.events.path(position - 1).begin(), run_.events.path(position - 1).end());
  }
  if (history_ && history_->StateAt(position, &s.facets, &s.voronoi, &s.core_position)) {
    s.core_exact = true;
  } else {
    for (int f : facets_by_appearance_) {
      if (facet_appears_[f] > position) break;
      ShownFacet shown;
      shown.samples = facet_samples_[f];
      shown.radius = facet_radius_[f];
      shown.bad = facet_bad(f);
      s.facets.push_back(shown);
    }
    std::sort(s.facets.begin(), s.facets.end(),
              [](const ShownFacet& a, const ShownFacet& b) { return a.samples < b.samples; });
  }
  for (const ShownFacet& f : s.facets) s.bad_facets += f.bad ? 1 : 0;
  return s;
}

std::vector<CostPoint> Replay::CostCurve() const {
  std::vector<CostPoint> curve;
  for (int64_t p = 1; p <= size(); ++p) {
    if (run_.events.kind(p - 1) != TrajectoryEvent::Kind::kSample) continue;
    curve.push_back({p, samples_before_[p], probes_before_[p], displacement_before_[p]});
  }
  return curve;
}

std::vector<int64_t> Replay::ParsePositions(const std::string& list) const {
  std::vector<int64_t> out;
  std::string item;
  std::istringstream in(list);
  const std::string allowed = " (allowed: integers in [0, " + std::to_string(size()) + "], last, end)";
  while (std::getline(in, item, ',')) {
    while (!item.empty() && item.front() == ' ') item.erase(item.begin());
    while (!item.empty() && item.back() == ' ') item.pop_back();
    if (item == "last" || item == "end") {
      out.push_back(size());
      continue;
    }
    size_t used = 0;
    long long value = -1;
    try {
      value = std::stoll(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (item.empty() || used != item.size()) throw std::invalid_argument("event \"" + item + "\"" + allowed);
    if (value < 0 || value > size()) throw std::invalid_argument("event " + item + " is out of range" + allowed);
    out.push_back(value);
  }
  if (out.empty()) throw std::invalid_argument("empty event list" + allowed);
  return out;
}

void Replay::CheckInvariants() const {
  const int64_t n = size();
  if (position_ < 0 || position_ > n) Fail("Replay: position " + std::to_string(position_) + " outside [0, N]");
  if (static_cast<int64_t>(samples_before_.size()) != n + 1) Fail("Replay: prefix arrays have the wrong size");
  for (int64_t p = 0; p < n; ++p) {
    if (samples_before_[p + 1] < samples_before_[p] || probes_before_[p + 1] < probes_before_[p] ||
        moves_before_[p + 1] < moves_before_[p] || displacement_before_[p + 1] < displacement_before_[p]) {
      Fail("Replay: prefix counts decrease at position " + std::to_string(p));
    }
  }
  if (samples_before_[n] != static_cast<int64_t>(run_.samples.size()))
    Fail("Replay: samples at the end differ from samples.xyz");
  for (size_t f = 0; f < facet_appears_.size(); ++f) {
    if (facet_appears_[f] < 1 || facet_appears_[f] > n) Fail("Replay: facet " + std::to_string(f) + " never appears");
  }
}

void Playback::Faster() { speed_ = std::min(kMaxSpeed, 2.0 * speed_); }
void Playback::Slower() { speed_ = std::max(kMinSpeed, 0.5 * speed_); }

int64_t Playback::Advance(double dt) {
  if (!(dt >= 0.0)) throw std::invalid_argument("Playback::Advance: dt must be >= 0 [s]");
  if (!playing_) return 0;
  carry_ += dt * speed_;
  const double whole = std::floor(carry_);
  carry_ -= whole;
  return static_cast<int64_t>(whole);
}

}  // namespace shapeprobe::sim
