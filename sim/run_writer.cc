#include "sim/run_writer.h"

#include <pthread.h>

#include <cerrno>
#include <csignal>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string_view>

#include "core/mesh.h"
#include "shapeprobe/version.h"
#include "sim/mesh_io.h"

namespace shapeprobe::sim {

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

const char* MotionName(TrajectoryEvent::Motion m) {
  switch (m) {
    case TrajectoryEvent::Motion::kInitialization: return "initialization";
    case TrajectoryEvent::Motion::kPositioning: return "positioning";
    case TrajectoryEvent::Motion::kDetection: return "detection";
  }
  return "?";
}

void AppendDouble(std::string* out, double v) {
  if (!std::isfinite(v)) {
    *out += "null";  // JSON has no inf/nan; ReadTrajectory rejects it
    return;
  }
  if (v == 0.0 && std::signbit(v)) {
    *out += "-0.0";  // "-0" would read back as the integer 0 and lose the sign
    return;
  }
  // The shortest text that reads back as the same double (std::to_chars' guarantee), several times faster than
  // "%.17g" (the chair at 0.05 writes 1.1 GB of trajectory).
  char buffer[32];
  const std::to_chars_result r = std::to_chars(buffer, buffer + sizeof buffer, v);
  out->append(buffer, r.ptr);
}

void AppendVec(std::string* out, const Vec3& v) {
  *out += '[';
  AppendDouble(out, v.x());
  *out += ',';
  AppendDouble(out, v.y());
  *out += ',';
  AppendDouble(out, v.z());
  *out += ']';
}

// A FILE* that reports write errors with the file's name.
class OutFile {
 public:
  explicit OutFile(const std::string& path) : path_(path), f_(std::fopen(path.c_str(), "wb")) {
    if (f_ == nullptr) throw std::runtime_error(path + ": cannot write (" + std::strerror(errno) + ")");
  }
  ~OutFile() {
    if (f_ != nullptr) std::fclose(f_);
  }
  void Write(const std::string& s) {
    if (std::fwrite(s.data(), 1, s.size(), f_) != s.size())
      throw std::runtime_error(path_ + ": write error (" + std::strerror(errno) + ")");
  }
  void Close() {
    const int rc = std::fclose(f_);
    f_ = nullptr;
    if (rc != 0) throw std::runtime_error(path_ + ": write error (" + std::strerror(errno) + ")");
  }

 private:
  std::string path_;
  std::FILE* f_;
};

Json ScenarioJson(const Scenario& scenario) {
  if (!scenario.resolved_json.empty()) return Json::parse(scenario.resolved_json);
  return nullptr;
}

Json MetricsJson(const Scenario& scenario, const ProbeResult& result, const RunExtras& extras,
                 const MeshTopology& topo) {
  const Costs& c = result.costs;
  Json j;
  j["format"] = "shapeprobe-metrics";
  j["format_version"] = 1;
  j["name"] = scenario.name;
  j["status"] = RunStatusName(result, extras);
  j["message"] = extras.error.empty() ? result.message : extras.error;
  j["partial"] = IsPartialRun(result, extras);
  // Cut short by an exception: "prober", the samples, mesh and costs so far (an interruption, between two
  // steps); "trajectory", only the trajectory so far and the samples, rays and motion it holds (an internal
  // error).
  if (!extras.error.empty()) j["partial_outputs"] = extras.snapshot ? "prober" : "trajectory";
  j["certified"] = result.certified;
  j["stray_hits"] = extras.stray_hits;
  j["seed"] = scenario.probe.seed;
  j["epsilon"] = scenario.probe.epsilon;
  j["epsilon_s"] = scenario.probe.epsilon_s;
  j["samples"] = c.samples;
  j["facets"] = c.facets;
  j["probes"] = c.probes;
  j["probe_requests"] = c.probe_requests;
  j["displacement"] = Json{{"total", c.displacement_total},
                           {"detection", c.displacement_detection},
                           {"positioning", c.displacement_positioning}};
  j["voronoi_vertices_created"] = c.voronoi_vertices_created;
  j["roadmap_nodes"] = c.roadmap_nodes;
  j["clearance_samples"] = c.clearance_samples;
  j["guarded_stops"] = c.guarded_stops;
  j["shortcuts"] = c.shortcuts;
  j["line_answers"] = c.line_answers;
  j["manifold_samples"] = c.manifold_samples;
  j["manifold_rounds"] = c.manifold_rounds;
  j["reused_answers"] = c.reused_answers;
  j["deferred_sides"] = c.deferred_sides;
  j["closure_sides"] = c.closure_sides;
  j["answered_while_set_aside"] = c.answered_while_set_aside;
  j["far_searches"] = c.far_searches;
  j["far_cache_answers"] = c.far_cache_answers;
  j["final_edges"] = c.final_edges;
  j["unanswered_edges"] = c.unanswered_edges;
  j["time"] = Json{{"core_s", c.time_core_s},
                   {"device_s", c.time_device_s},
                   {"trajectory_s", extras.trajectory_s},
                   {"wall_s", extras.wall_time_s}};
  Json normalized;
  normalized["probes_per_sample"] = c.samples > 0 ? Json(double(c.probes) / double(c.samples)) : Json(nullptr);
  normalized["final_edges_per_sample"] =
      c.samples > 0 ? Json(double(c.final_edges) / double(c.samples)) : Json(nullptr);
  normalized["displacement_per_sample_epsilon"] =
      c.samples > 0 ? Json(c.displacement_total / (double(c.samples) * scenario.probe.epsilon)) : Json(nullptr);
  j["normalized"] = normalized;

  j["topology"] = Json{{"vertices", topo.vertices},
                       {"edges", topo.edges},
                       {"faces", topo.faces},
                       {"components", topo.components},
                       {"closed_manifold", topo.closed_manifold()},
                       {"consistently_oriented", topo.consistently_oriented()},
                       {"boundary_edges", topo.boundary_edges},
                       {"nonmanifold_edges", topo.nonmanifold_edges},
                       {"nonmanifold_vertices", topo.nonmanifold_vertices},
                       {"genus", topo.genus}};
  j["runs"] = result.runs;
  Json components = Json::array();
  for (const ComponentReport& r : result.components)
    components.push_back(Json{{"name", r.name},
                              {"meshed", r.meshed},
                              {"c1", r.c1},
                              {"c2", r.c2},
                              {"run", r.run},
                              {"samples", r.samples},
                              {"facets", r.facets},
                              {"genus", r.genus}});
  j["components"] = components;
  j["trajectory_events"] =
      result.trajectory.empty() ? result.trajectory_events : static_cast<int64_t>(result.trajectory.size());
  Json report = Json::object();
  for (const auto& [name, value] : extras.device_report) {
    if (std::isfinite(value)) report[name] = value;
    else report[name] = nullptr;
  }
  j["device_report"] = report;
  j["versions"] = Json{{"shapeprobe", SHAPEPROBE_VERSION},
                       {"cgal", SHAPEPROBE_CGAL_VERSION},
                       {"mujoco", extras.mujoco_version}};
  j["files"] = Json{{"mesh_ply", kMeshPlyFile},
                    {"mesh_off", kMeshOffFile},
                    {"samples", kSamplesFile},
                    {"trajectory", kTrajectoryFile}};
  j["scenario_file"] = scenario.path;
  j["scenario"] = ScenarioJson(scenario);
  return j;
}

// --- reading -------------------------------------------------------------------------------------------

[[noreturn]] void Bad(const std::string& where, const std::string& what) {
  throw std::runtime_error(where + ": " + what);
}

const Json& Field(const Json& j, const char* key, const std::string& where) {
  auto it = j.find(key);
  if (it == j.end()) Bad(where, std::string("missing key \"") + key + "\"");
  return *it;
}

double Number(const Json& j, const char* key, const std::string& where) {
  const Json& v = Field(j, key, where);
  if (!v.is_number()) Bad(where, std::string("\"") + key + "\" is not a number");
  return v.get<double>();
}

Vec3 Point(const Json& v, const std::string& what, const std::string& where) {
  if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() || !v[2].is_number())
    Bad(where, what + " is not an array of 3 numbers");
  return Vec3(v[0].get<double>(), v[1].get<double>(), v[2].get<double>());
}

Vec3 PointField(const Json& j, const char* key, const std::string& where) {
  return Point(Field(j, key, where), std::string("\"") + key + "\"", where);
}

TrajectoryEvent ParseEvent(const Json& j, const std::string& where) {
  if (!j.is_object()) Bad(where, "not a JSON object");
  const Json& kind = Field(j, "kind", where);
  if (!kind.is_string()) Bad(where, "\"kind\" is not a string");
  TrajectoryEvent e;
  const std::string k = kind.get<std::string>();
  if (k == "move") {
    e.kind = TrajectoryEvent::Kind::kMove;
    const Json& motion = Field(j, "motion", where);
    const std::string m = motion.is_string() ? motion.get<std::string>() : "";
    if (m == "initialization") e.motion = TrajectoryEvent::Motion::kInitialization;
    else if (m == "positioning") e.motion = TrajectoryEvent::Motion::kPositioning;
    else if (m == "detection") e.motion = TrajectoryEvent::Motion::kDetection;
    else Bad(where, "\"motion\" must be \"initialization\", \"positioning\" or \"detection\"");
    const Json& path = Field(j, "path", where);
    if (!path.is_array() || path.empty()) Bad(where, "\"path\" is not a non-empty array of points");
    for (size_t i = 0; i < path.size(); ++i) e.path.push_back(Point(path[i], "path[" + std::to_string(i) + "]", where));
  } else if (k == "probe") {
    e.kind = TrajectoryEvent::Kind::kProbe;
    e.origin = PointField(j, "origin", where);
    e.dir = PointField(j, "dir", where);
    const Json& hit = Field(j, "hit", where);
    if (!hit.is_boolean()) Bad(where, "\"hit\" is not true or false");
    e.result.hit = hit.get<bool>();
    e.result.distance = Number(j, "distance", where);
    e.result.point = PointField(j, "point", where);
  } else if (k == "sample") {
    e.kind = TrajectoryEvent::Kind::kSample;
    e.origin = PointField(j, "point", where);
    e.radius = Number(j, "radius", where);
  } else {
    Bad(where, "unknown kind \"" + k + "\" (allowed: move, probe, sample)");
  }
  return e;
}

// The lines TrajectoryEventJson writes, read without building a JSON tree (ten times faster: a viewer reads
// millions). Returns false for anything else (other spacing or key order, a bad line), which the general
// parser then reads or rejects with its message. Numbers follow JSON's grammar and are read by
// std::from_chars, which rounds as strtod (the general parser's) does: the same bits.
class CanonicalLine {
 public:
  explicit CanonicalLine(std::string_view s) : s_(s) {}
  bool Parse(TrajectoryEvent* e) {
    if (!Lit("{\"kind\":\"")) return false;
    if (Lit("move\",\"motion\":\"")) {
      e->kind = TrajectoryEvent::Kind::kMove;
      if (Lit("initialization\"")) e->motion = TrajectoryEvent::Motion::kInitialization;
      else if (Lit("positioning\"")) e->motion = TrajectoryEvent::Motion::kPositioning;
      else if (Lit("detection\"")) e->motion = TrajectoryEvent::Motion::kDetection;
      else return false;
      if (!Lit(",\"path\":[")) return false;
      do {
        Vec3 p;
        if (!Point(&p)) return false;
        e->path.push_back(p);
      } while (Lit(","));
      return Lit("]}") && End();
    }
    if (Lit("probe\",\"origin\":")) {
      e->kind = TrajectoryEvent::Kind::kProbe;
      if (!Point(&e->origin) || !Lit(",\"dir\":") || !Point(&e->dir) || !Lit(",\"hit\":")) return false;
      if (Lit("true")) e->result.hit = true;
      else if (Lit("false")) e->result.hit = false;
      else return false;
      return Lit(",\"distance\":") && Number(&e->result.distance) && Lit(",\"point\":") &&
             Point(&e->result.point) && Lit("}") && End();
    }
    if (Lit("sample\",\"point\":")) {
      e->kind = TrajectoryEvent::Kind::kSample;
      return Point(&e->origin) && Lit(",\"radius\":") && Number(&e->radius) && Lit("}") && End();
    }
    return false;
  }

 private:
  bool Lit(std::string_view t) {
    if (s_.substr(at_, t.size()) != t) return false;
    at_ += t.size();
    return true;
  }
  bool End() const { return at_ == s_.size(); }
  // JSON: -?(0|[1-9][0-9]*)(\.[0-9]+)?([eE][+-]?[0-9]+)?
  bool Number(double* v) {
    const size_t start = at_;
    const auto digit = [&] { return at_ < s_.size() && s_[at_] >= '0' && s_[at_] <= '9'; };
    const auto digits = [&] {
      if (!digit()) return false;
      while (digit()) ++at_;
      return true;
    };
    if (at_ < s_.size() && s_[at_] == '-') ++at_;
    if (at_ < s_.size() && s_[at_] == '0') ++at_;
    else if (!digits()) return false;
    if (at_ < s_.size() && s_[at_] == '.') {
      ++at_;
      if (!digits()) return false;
    }
    if (at_ < s_.size() && (s_[at_] == 'e' || s_[at_] == 'E')) {
      ++at_;
      if (at_ < s_.size() && (s_[at_] == '+' || s_[at_] == '-')) ++at_;
      if (!digits()) return false;
    }
    const std::from_chars_result r = std::from_chars(s_.data() + start, s_.data() + at_, *v);
    return r.ec == std::errc() && r.ptr == s_.data() + at_ && std::isfinite(*v);
  }
  bool Point(Vec3* p) {
    return Lit("[") && Number(&p->x()) && Lit(",") && Number(&p->y()) && Lit(",") && Number(&p->z()) && Lit("]");
  }
  std::string_view s_;
  size_t at_ = 0;
};

}  // namespace

bool IsPartialRun(const ProbeResult& result, const RunExtras& extras) {
  return !extras.error.empty() || result.status != RunStatus::kConverged;
}

std::string RunStatusName(const ProbeResult& result, const RunExtras& extras) {
  if (extras.error.empty()) return ToString(result.status);
  return extras.interrupted ? "interrupted" : "internal_error";
}

namespace {

// One trajectory.jsonl line appended to *s; E is a TrajectoryEvent or an EventView (the same fields).
template <typename E>
void AppendEventJson(std::string* s, const E& e) {
  switch (e.kind) {
    case TrajectoryEvent::Kind::kMove:
      *s += "{\"kind\":\"move\",\"motion\":\"";
      *s += MotionName(e.motion);
      *s += "\",\"path\":[";
      for (size_t i = 0; i < e.path.size(); ++i) {
        if (i > 0) *s += ',';
        AppendVec(s, e.path[i]);
      }
      *s += "]}";
      break;
    case TrajectoryEvent::Kind::kProbe:
      *s += "{\"kind\":\"probe\",\"origin\":";
      AppendVec(s, e.origin);
      *s += ",\"dir\":";
      AppendVec(s, e.dir);
      *s += e.result.hit ? ",\"hit\":true,\"distance\":" : ",\"hit\":false,\"distance\":";
      AppendDouble(s, e.result.distance);
      *s += ",\"point\":";
      AppendVec(s, e.result.point);
      *s += '}';
      break;
    case TrajectoryEvent::Kind::kSample:
      *s += "{\"kind\":\"sample\",\"point\":";
      AppendVec(s, e.origin);
      *s += ",\"radius\":";
      AppendDouble(s, e.radius);
      *s += '}';
      break;
  }
}

}  // namespace

std::string TrajectoryEventJson(const TrajectoryEvent& e) {
  std::string s;
  AppendEventJson(&s, e);
  return s;
}

void WriteTrajectory(const std::string& path, const std::vector<TrajectoryEvent>& events) {
  TrajectoryWriter out(path);
  for (const TrajectoryEvent& e : events) out.Add(e);
  out.Close();
}

bool PrepareRunDirectory(const std::string& dir) {
  std::error_code ec;
  const bool created = fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error(dir + ": cannot create the run directory (" + ec.message() + ")");
  std::vector<fs::path> earlier;
  for (const char* name : {kMetricsFile, kMeshPlyFile, kMeshOffFile, kSamplesFile, kTrajectoryFile, "scene.xml"})
    earlier.push_back(fs::path(dir) / name);
  // `render`'s scene.xml and its meshes (sim/mujoco/run_scene.cc: scene_reconstruction.stl, scene_object<N>.stl)
  // show the run they were drawn from; other files stay.
  earlier.push_back(fs::path(dir) / "scene_reconstruction.stl");
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    const std::string digits = name.size() > 16 ? name.substr(12, name.size() - 16) : "";
    if (name.starts_with("scene_object") && name.ends_with(".stl") && !digits.empty() &&
        digits.find_first_not_of("0123456789") == std::string::npos)
      earlier.push_back(entry.path());
  }
  for (const fs::path& f : earlier) {
    fs::remove(f, ec);
    if (ec) throw std::runtime_error(f.string() + ": cannot remove an earlier run's file (" + ec.message() + ")");
  }
  return created;
}

TrajectoryWriter::TrajectoryWriter(std::string path) : path_(std::move(path)), f_(std::fopen(path_.c_str(), "wb")) {
  if (f_ == nullptr) throw std::runtime_error(path_ + ": cannot write (" + std::strerror(errno) + ")");
  // The writer thread takes no stop signal (SIGINT, SIGTERM): the run's thread handles them.
  sigset_t stop, old;
  sigemptyset(&stop);
  sigaddset(&stop, SIGINT);
  sigaddset(&stop, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop, &old);
  try {
    worker_ = std::thread([this] { Work(); });
  } catch (...) {
    pthread_sigmask(SIG_SETMASK, &old, nullptr);
    std::fclose(f_);
    throw;
  }
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
}

TrajectoryWriter::~TrajectoryWriter() {
  Stop();
  if (f_ != nullptr) std::fclose(f_);
}

void TrajectoryWriter::Stop() {
  if (!worker_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(mu_);
    closing_ = true;
  }
  cv_.notify_all();
  worker_.join();
}

void TrajectoryWriter::Add(const TrajectoryEvent& event) {
  if (failed_flag_.load(std::memory_order_acquire)) ThrowFailed();
  if (f_ == nullptr) throw std::runtime_error(path_ + ": already closed");
  const auto t0 = std::chrono::steady_clock::now();
  pending_.push_back(event);
  ++events_;
  if (pending_.size() >= kBatchEvents) Submit();
  seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void TrajectoryWriter::ThrowFailed() {
  std::lock_guard<std::mutex> lock(mu_);
  throw std::runtime_error(failed_);
}

// Hands the pending batch to the writer thread, waiting while kMaxQueued batches are ahead of it (so that the
// memory held stays bounded when the disk is slower than the run). Throws the writer's first error.
void TrajectoryWriter::Submit() {
  std::unique_lock<std::mutex> lock(mu_);
  cv_.wait(lock, [this] { return queue_.size() < kMaxQueued || !failed_.empty(); });
  if (!failed_.empty()) throw std::runtime_error(failed_);
  queue_.push_back(std::move(pending_));
  if (!free_.empty()) {
    pending_ = std::move(free_.back());  // a written batch's storage, already touched
    free_.pop_back();
  } else {
    pending_ = EventLog(kBatchPoints);
  }
  lock.unlock();
  cv_.notify_all();
}

// The writer thread: formats each batch and writes it, in order. After a failed write nothing more is written
// (a retry would repeat the bytes that did go out): the error stands, and Add, Submit and Close throw it.
void TrajectoryWriter::Work() {
  std::string chunk;
  for (;;) {
    EventLog batch;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [this] { return !queue_.empty() || closing_; });
      if (queue_.empty()) return;
      batch = std::move(queue_.front());
      queue_.pop_front();
    }
    bool failed = failed_flag_.load(std::memory_order_acquire);
    if (!failed) {
      std::string what;
      try {
        chunk.clear();
        for (size_t i = 0; i < batch.size(); ++i) {
          AppendEventJson(&chunk, batch[i]);
          chunk += '\n';
        }
        if (std::fwrite(chunk.data(), 1, chunk.size(), f_) != chunk.size())
          what = path_ + ": write error (" + std::strerror(errno) + ")";
      } catch (const std::exception& e) {  // out of memory formatting: the caller's error, not std::terminate
        what = path_ + ": cannot format the trajectory (" + e.what() + ")";
      }
      if (!what.empty()) {
        std::lock_guard<std::mutex> lock(mu_);
        failed_ = what;
        failed_flag_.store(true, std::memory_order_release);
      }
    }
    batch.clear();
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (free_.size() < kMaxQueued) free_.push_back(std::move(batch));
    }
    cv_.notify_all();
  }
}

void TrajectoryWriter::Close() {
  if (f_ == nullptr) throw std::runtime_error(path_ + ": already closed");
  const auto t0 = std::chrono::steady_clock::now();
  std::string error;
  try {
    if (!pending_.empty()) Submit();
  } catch (const std::runtime_error& e) {
    error = e.what();
  }
  Stop();
  if (error.empty() && failed_flag_.load(std::memory_order_acquire)) error = failed_;
  const int rc = std::fclose(f_);
  f_ = nullptr;
  seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!error.empty()) throw std::runtime_error(error);
  if (rc != 0) throw std::runtime_error(path_ + ": write error (" + std::strerror(errno) + ")");
}

namespace {

// Reads trajectory.jsonl line by line into add(TrajectoryEvent&&).
template <typename Add>
void ReadTrajectoryLines(const std::string& path, Add add) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open the trajectory (" + std::strerror(errno) + ")");
  std::string line;
  int64_t number = 0;
  TrajectoryEvent fast;  // reused: its path keeps its capacity from line to line
  while (std::getline(in, line)) {
    ++number;
    fast.path.clear();
    fast.kind = TrajectoryEvent::Kind::kMove;
    fast.motion = TrajectoryEvent::Motion::kPositioning;
    fast.origin = fast.dir = Vec3::Zero();
    fast.result = RayHit{};
    fast.radius = 0.0;
    if (CanonicalLine(line).Parse(&fast)) {
      add(fast);
      continue;
    }
    const std::string where = path + ":" + std::to_string(number);
    if (line.empty()) Bad(where, "empty line (expected one JSON object per line)");
    Json j;
    try {
      j = Json::parse(line);
    } catch (const nlohmann::json::exception& e) {  // parse_error, and out_of_range for a number like 1e999
      Bad(where, std::string("not valid JSON (truncated or corrupt?): ") + e.what());
    }
    add(ParseEvent(j, where));
  }
  if (in.bad()) throw std::runtime_error(path + ": read error");
}

}  // namespace

std::vector<TrajectoryEvent> ReadTrajectory(const std::string& path) {
  std::vector<TrajectoryEvent> events;
  ReadTrajectoryLines(path, [&](const TrajectoryEvent& e) { events.push_back(e); });
  return events;
}

EventLog ReadEventLog(const std::string& path) {
  EventLog log;
  ReadTrajectoryLines(path, [&](const TrajectoryEvent& e) { log.push_back(e); });
  log.ShrinkToFit();
  return log;
}

MeshTopology WriteRunDirectory(const std::string& dir, const Scenario& scenario, const ProbeResult& result,
                               const RunExtras& extras) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error(dir + ": cannot create the run directory (" + ec.message() + ")");
  const fs::path d(dir);

  WritePly(result.mesh, (d / kMeshPlyFile).string());
  WriteOff(result.mesh, (d / kMeshOffFile).string());

  {
    OutFile out((d / kSamplesFile).string());
    std::string text;
    char buffer[96];
    for (const Vec3& p : result.samples) {
      std::snprintf(buffer, sizeof buffer, "%.17g %.17g %.17g\n", p.x(), p.y(), p.z());
      text += buffer;
    }
    out.Write(text);
    out.Close();
  }

  if (!extras.trajectory_written) WriteTrajectory((d / kTrajectoryFile).string(), result.trajectory);

  const MeshTopology topo = AnalyzeTopology(result.mesh);
  OutFile out((d / kMetricsFile).string());
  out.Write(MetricsJson(scenario, result, extras, topo).dump(2) + "\n");
  out.Close();
  return topo;
}

}  // namespace shapeprobe::sim
