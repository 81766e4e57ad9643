#include "sim/mujoco/mujoco_device.h"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iterator>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <unistd.h>

#include "sim/mesh_io.h"
#include "sim/mujoco/mesh_raycaster.h"
#include "sim/tessellate.h"
#include "sim/yaml_checked.h"

namespace shapeprobe::sim {
namespace {

using Clock = std::chrono::steady_clock;

constexpr double kPoseTolerance = 1e-9;       // [m] laser origin vs commanded origin
constexpr double kDirectionTolerance = 1e-9;  // [-] 1 - cos(angle) between laser axis and commanded direction
// The tessellation's bounding ball: Omega's circumscribed ball grown by this factor (S strictly inside).
constexpr double kTessellationBallGrowth = 1.05;
constexpr int64_t kMujocoStlMaxFaces = 200000;  // MuJoCo 2.2.2's STL reader: "between 1 and 200000" faces

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

[[noreturn]] void Fail(const std::string& what) {
  std::fprintf(stderr, "shapeprobe internal error (sim/mujoco device): %s\n", what.c_str());
  std::abort();
}

std::string Format(const Vec3& v) {
  std::ostringstream s;
  s << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return s.str();
}

}  // namespace

// ---- ground truth ----------------------------------------------------------------------------------------

struct MujocoDevice::Truth {
  virtual ~Truth() = default;
  /// Error [m] of a reported hit at origin + t dir; nullopt when the truth says there is no hit at all.
  virtual std::optional<double> HitError(const Vec3& origin, const Vec3& dir, double t) const = 0;
  /// Exact truths also answer whether a ray hits within t_max (to check misses).
  virtual bool exact() const { return false; }
  virtual bool Hits(const Vec3& origin, const Vec3& dir, double t_max) const { return false; }
};

namespace {

class ImplicitTruthImpl : public MujocoDevice::Truth {
 public:
  ImplicitTruthImpl(std::shared_ptr<const ImplicitShape> shape, const Vec3& offset)
      : shape_(std::move(shape)), offset_(offset) {}
  std::optional<double> HitError(const Vec3& origin, const Vec3& dir, double t) const override {
    const Vec3 p = origin + t * dir - offset_;
    const double g = shape_->Gradient(p).norm();
    const double f = std::abs(shape_->Value(p));
    return g > 0.0 ? f / g : INFINITY;
  }

 private:
  std::shared_ptr<const ImplicitShape> shape_;
  Vec3 offset_;
};

class PrimitiveTruthImpl : public MujocoDevice::Truth {
 public:
  explicit PrimitiveTruthImpl(const SceneObject& o) : object_(o) {}
  std::optional<double> HitError(const Vec3& origin, const Vec3& dir, double t) const override {
    const Vec3 p = origin + t * dir - object_.pos;
    const auto& s = object_.size;
    switch (object_.kind) {
      case SceneObject::Kind::kSphere:
        return std::abs(p.norm() - s[0]);
      case SceneObject::Kind::kEllipsoid: {
        const Vec3 a(s[0], s[1], s[2]);
        const double f = p.cwiseQuotient(a).squaredNorm() - 1.0;
        const Vec3 grad = 2.0 * p.cwiseQuotient(a.cwiseProduct(a));
        return std::abs(f) / grad.norm();
      }
      case SceneObject::Kind::kCapsule: {
        const Vec3 axis_point(0.0, 0.0, std::clamp(p.z(), -s[1], s[1]));
        return std::abs((p - axis_point).norm() - s[0]);
      }
      case SceneObject::Kind::kMesh:
        break;
    }
    Fail("primitive truth for a mesh object");
  }

 private:
  SceneObject object_;
};

class MeshTruthImpl : public MujocoDevice::Truth {
 public:
  explicit MeshTruthImpl(TriMesh mesh) : caster_(std::move(mesh)) {}
  std::optional<double> HitError(const Vec3& origin, const Vec3& dir, double t) const override {
    const std::optional<double> exact = caster_.Cast(origin, dir, INFINITY);
    if (!exact) return std::nullopt;
    return std::abs(*exact - t);
  }
  bool exact() const override { return true; }
  bool Hits(const Vec3& origin, const Vec3& dir, double t_max) const override {
    return caster_.Cast(origin, dir, t_max).has_value();
  }

 private:
  MeshRaycaster caster_;
};

}  // namespace

std::shared_ptr<const MujocoDevice::Truth> MujocoDevice::ImplicitTruth(std::shared_ptr<const ImplicitShape> shape,
                                                                       const Vec3& offset) {
  if (!shape) throw std::invalid_argument("MujocoDevice::ImplicitTruth: null shape");
  return std::make_shared<ImplicitTruthImpl>(std::move(shape), offset);
}

std::shared_ptr<const MujocoDevice::Truth> MujocoDevice::PrimitiveTruth(const SceneObject& object) {
  if (object.kind == SceneObject::Kind::kMesh) {
    throw std::invalid_argument("MujocoDevice::PrimitiveTruth: object '" + object.name + "' is a mesh");
  }
  return std::make_shared<PrimitiveTruthImpl>(object);
}

std::shared_ptr<const MujocoDevice::Truth> MujocoDevice::MeshTruth(TriMesh world_mesh) {
  return std::make_shared<MeshTruthImpl>(std::move(world_mesh));
}

// ---- the device -----------------------------------------------------------------------------------------

void MujocoDeviceOptions::Validate(double head_radius) const {
  auto fail = [](const std::string& field, double value, const std::string& allowed) {
    std::ostringstream msg;
    msg << "MujocoDeviceOptions." << field << " = " << value << " (allowed: " << allowed << ")";
    throw std::invalid_argument(msg.str());
  };
  if (!(max_range > 0.0) || !std::isfinite(max_range)) fail("max_range", max_range, "> 0 [m], finite");
  if (!(step >= 0.0) || step > 0.5 * head_radius) {
    fail("step", step, "0 (half the head radius) or in (0, head_radius / 2 = " + std::to_string(0.5 * head_radius) +
                           "] [m]");
  }
  const double effective_step = step > 0.0 ? step : 0.5 * head_radius;
  if (!(guard == 0.0 || (guard >= effective_step && std::isfinite(guard)))) {
    fail("guard", guard, "0 (no guard) or finite and >= the pose step " + std::to_string(effective_step) + " [m]");
  }
}

MujocoDevice::MujocoDevice(MujocoWorld world, std::vector<std::shared_ptr<const Truth>> truths,
                           const MujocoDeviceOptions& options)
    : world_(std::move(world)), truths_(std::move(truths)), options_(options) {
  options_.Validate(world_.layout().head_radius);
  if (!truths_.empty() && truths_.size() != world_.objects().size()) {
    throw std::invalid_argument("MujocoDevice: " + std::to_string(truths_.size()) + " ground truths for " +
                                std::to_string(world_.objects().size()) + " objects");
  }
  truths_.resize(world_.objects().size());
  step_ = options_.step > 0.0 ? options_.step : 0.5 * world_.layout().head_radius;
  stats_.clearance_range = world_.layout().clearance_range;
  if (options_.guard > stats_.clearance_range) {
    throw std::invalid_argument("MujocoDeviceOptions.guard = " + std::to_string(options_.guard) +
                                " exceeds the clearance range " + std::to_string(stats_.clearance_range) +
                                " m, where gaps are measured");
  }
  stats_.min_clearance = stats_.clearance_range;
  stats_.collision_pieces = world_.collision_pieces();
  stats_.collision_tolerance = world_.collision_tolerance();
  if (options_.dynamic) {
    const double tolerance = options_.dynamic_options.tracking_tolerance > 0.0
                                 ? options_.dynamic_options.tracking_tolerance
                                 : 0.25 * world_.layout().head_radius;
    if (options_.guard > 0.0 && !(options_.guard > tolerance)) {
      throw std::invalid_argument("MujocoDeviceOptions.guard = " + std::to_string(options_.guard) +
                                  " must exceed the dynamic tracking tolerance " + std::to_string(tolerance) +
                                  " m: the executed motion may stray that far from the swept plan");
    }
    dynamic_ = std::make_unique<DynamicExecutor>(&world_, options_.dynamic_options);
  }
}

MujocoDevice::~MujocoDevice() = default;

std::vector<std::pair<std::string, double>> MujocoDevice::Metrics() const {
  const MujocoDeviceStats& s = stats_;
  auto d = [](int64_t v) { return static_cast<double>(v); };
  std::vector<std::pair<std::string, double>> out = {
      {"mujoco.moves", d(s.moves)},
      {"mujoco.poses", d(s.poses)},
      {"mujoco.motion_length", s.motion_length},
      {"mujoco.contacts", d(s.contacts)},
      {"mujoco.guarded_stops", d(s.guarded_stops)},
      {"mujoco.piece_only_contacts", d(s.piece_only_contacts)},
      {"mujoco.min_clearance", s.min_clearance},
      {"mujoco.clearance_range", s.clearance_range},
      {"mujoco.casts", d(s.casts)},
      {"mujoco.hits", d(s.hits)},
      {"mujoco.self_occlusions", d(s.self_occlusions)},
      {"mujoco.foreign_hits", d(s.foreign_hits)},
      {"mujoco.verified_hits", d(s.verified_hits)},
      {"mujoco.max_hit_disagreement", s.max_hit_disagreement},
      {"mujoco.truth_mismatches", d(s.truth_mismatches)},
      {"mujoco.collision_pieces", static_cast<double>(s.collision_pieces)},
      {"mujoco.collision_tolerance", s.collision_tolerance},
      {"mujoco.collision_slots", static_cast<double>(world_.collision_slots())},
      {"mujoco.slot_fills", d(world_.slot_fills())},
      {"mujoco.slot_overflows", d(world_.slot_overflows())},
      {"mujoco.slot_checks", d(world_.slot_checks())},
      {"mujoco.step", step_},
      {"mujoco.time.move_s", s.move_time_s},
      {"mujoco.time.cast_s", s.cast_time_s},
      {"mujoco.time.verify_s", s.verify_time_s},
      {"mujoco.time.build_s", s.build_time_s},
  };
  if (dynamic_) {
    const DynamicStats& ds = dynamic_->stats();
    out.insert(out.end(), {{"mujoco.robot_time_s", ds.robot_time_s},
                           {"mujoco.dynamic.steps", d(ds.steps)},
                           {"mujoco.dynamic.tracking_error_max", ds.tracking_error_max},
                           {"mujoco.dynamic.tracking_error_rms", ds.tracking_error_rms()},
                           {"mujoco.dynamic.angle_tracking_error_max", ds.angle_tracking_error_max},
                           {"mujoco.dynamic.path_deviation_max", ds.path_deviation_max},
                           {"mujoco.dynamic.settle_time_s", ds.settle_time_s},
                           {"mujoco.dynamic.reorientation_time_s", ds.reorientation_time_s},
                           {"mujoco.dynamic.bandwidth_hz", dynamic_->bandwidth_hz()},
                           {"mujoco.dynamic.tracking_tolerance", dynamic_->tracking_tolerance()},
                           {"mujoco.dynamic.read_origin_error_max", ds.read_origin_error_max},
                           {"mujoco.dynamic.read_angle_error_max", ds.read_angle_error_max},
                           {"mujoco.time.dynamic_s", ds.wall_time_s}});
  }
  return out;
}

ContactSummary MujocoDevice::PoseAndCollide(const Vec3& p) {
  world_.SetOrigin(p);
  Vec3 actual;
  const ContactSummary contact = world_.PoseCollide(&actual);  // the scene's kinematics only where it collides
  if ((actual - p).norm() > kPoseTolerance * (1.0 + p.norm())) {
    Fail("laser origin " + Format(actual) + " differs from the commanded " + Format(p));
  }
  ++stats_.poses;
  if (contact.contacts == 0 && contact.mujoco_contacts > 0) ++stats_.piece_only_contacts;
  if (contact.near > 0) stats_.min_clearance = std::min(stats_.min_clearance, contact.min_distance);
  return contact;
}

void MujocoDevice::DoReset(const Vec3& start) {
  const std::string why = world_.Unreachable(start);
  if (!why.empty()) throw std::invalid_argument("MujocoDevice::Reset: " + why);
  pending_fault_.clear();
  const ContactSummary contact = PoseAndCollide(start);
  if (contact.contacts > 0) {
    ++stats_.contacts;
    pending_fault_ = "the head starts in contact with object '" + world_.objects()[contact.contact_object].name +
                     "' at " + Format(start);
  }
  TakeMujocoWarnings();  // none expected; a warning here would be reported by the next move's checks
  if (dynamic_) {
    dynamic_->Reset();
    if (pending_fault_.empty() && !dynamic_->infeasible().empty()) {
      pending_fault_ = "dynamic mode: " + dynamic_->infeasible();
    }
  }
}

MoveReport MujocoDevice::DoMove(const Polyline& path, Vec3* reached) {
  const Clock::time_point start = Clock::now();
  ++stats_.moves;
  struct Timer {
    Clock::time_point start;
    double* total;
    ~Timer() { *total += SecondsSince(start); }
  } timer{start, &stats_.move_time_s};

  if (!pending_fault_.empty()) {
    *reached = position();
    return {false, "device fault: " + pending_fault_};
  }
  if (dynamic_) return DynamicMove(path, reached);
  Vec3 current = path.front();
  double gap = 0.0;  // a lower bound of the head's gap at `current`; unknown (0) at the start of a move
  for (size_t i = 1; i < path.size(); ++i) {
    const Vec3 a = path[i - 1], b = path[i];
    const double length = (b - a).norm();
    double t = 0.0;
    while (t < length) {
      // Conservative advancement: moving by d changes the exact gap by at most d, so the head may advance by
      // gap - guard before its gap can fall below the guard (gap: measured to the collision pieces, which
      // enclose the surface, or the clearance range when no object is within it); never by less than one
      // pose step, the spacing the guard's argument needs.
      t = std::min(length, t + std::max(step_, gap - options_.guard));
      const Vec3 p = t >= length ? b : Vec3(a + (b - a) * (t / length));
      const std::string why = world_.Unreachable(p);
      if (!why.empty()) {
        *reached = current;
        return {false, "device fault: " + why + " (segment " + std::to_string(i) + " of " +
                           std::to_string(path.size() - 1) + ")"};
      }
      const double seen = stats_.min_clearance;
      const ContactSummary contact = PoseAndCollide(p);
      if (options_.guard > 0.0 && contact.near > 0 && contact.min_distance < options_.guard) {
        ++stats_.guarded_stops;
        // The rejected pose is never executed: the run reports the executed motion's clearance, as the
        // dynamic mode's look-ahead does (line casts' guarded hops reported ~0 with zero contacts).
        stats_.min_clearance = seen;
        PoseAndCollide(current);  // back to the last pose outside the guard (a pose checked already)
        *reached = current;
        std::ostringstream msg;
        msg << "guard: the head would come within " << contact.min_distance << " m of object '"
            << world_.objects()[contact.object].name << "' at " << Format(p) << " (guard " << options_.guard
            << " m), segment " << i << " of " << path.size() - 1 << " of the move";
        return {false, msg.str(), true};
      }
      stats_.motion_length += (p - current).norm();
      current = p;
      gap = contact.near > 0 ? contact.min_distance : stats_.clearance_range;
      std::vector<std::string> warnings = TakeMujocoWarnings();
      if (!warnings.empty()) {
        *reached = current;
        return {false, "device fault: MuJoCo warning at " + Format(p) + ": " + warnings.front()};
      }
      if (contact.contacts > 0) {
        ++stats_.contacts;
        *reached = current;
        std::ostringstream msg;
        msg << "device fault: head-object contact: the head (radius " << world_.layout().head_radius
            << " m) touches object '" << world_.objects()[contact.contact_object].name
            << "' with the laser origin at " << Format(p) << " (exact gap to the surface " << contact.min_distance
            << " m), segment " << i << " of " << path.size() - 1
            << " of the move";
        return {false, msg.str()};
      }
    }
  }
  *reached = current;
  return {};
}

std::optional<Vec3> MujocoDevice::GuardStop(const Polyline& path, std::string* why) {
  mjModel* m = world_.model().model();
  mjData* d = world_.model().data();
  const std::vector<mjtNum> saved(d->qpos, d->qpos + m->nq);
  const double min_clearance = stats_.min_clearance;
  std::optional<Vec3> stop;
  Vec3 current = path.front();
  double gap = 0.0;
  for (size_t i = 1; i < path.size() && !stop; ++i) {
    const Vec3 a = path[i - 1], b = path[i];
    const double length = (b - a).norm();
    for (double t = 0.0; t < length && !stop;) {
      t = std::min(length, t + std::max(step_, gap - options_.guard));
      const Vec3 p = t >= length ? b : Vec3(a + (b - a) * (t / length));
      const ContactSummary contact = PoseAndCollide(p);
      if (contact.near > 0 && contact.min_distance < options_.guard) {
        std::ostringstream msg;
        msg << "guard (look-ahead): the head would come within " << contact.min_distance << " m of object '"
            << world_.objects()[contact.object].name << "' at " << Format(p) << " (guard " << options_.guard
            << " m), segment " << i << " of " << path.size() - 1 << " of the move";
        *why = msg.str();
        stop = current;
      }
      current = p;
      gap = contact.near > 0 ? contact.min_distance : stats_.clearance_range;
    }
  }
  std::copy(saved.begin(), saved.end(), d->qpos);
  world_.UpdateKinematics();
  stats_.min_clearance = min_clearance;  // the executed motion's clearance is what the run reports
  return stop;
}

MoveReport MujocoDevice::DynamicMove(const Polyline& path, Vec3* reached) {
  for (size_t i = 1; i < path.size(); ++i) {
    const std::string why = world_.Unreachable(path[i]);
    if (!why.empty()) {
      *reached = path.front();
      return {false, "device fault: " + why + " (vertex " + std::to_string(i) + " of the move)"};
    }
  }
  // Guard look-ahead: the robot executes only the part of the plan that keeps the guard. It tracks the plan
  // within the tracking tolerance (at most a quarter of the head radius, below the guard of half of it), so
  // the executed motion keeps a positive gap.
  std::string guard_why;
  const std::optional<Vec3> stop = options_.guard > 0.0 ? GuardStop(path, &guard_why) : std::nullopt;
  const Polyline execute = stop ? ExecutedPrefix(path, *stop) : path;
  if (stop) ++stats_.guarded_stops;
  if (execute.size() >= 2 && PathLength(execute) > 0.0) {
    const ExecutionReport run = dynamic_->Move(execute);
    stats_.poses += run.poses;
    stats_.piece_only_contacts += run.piece_only_contacts;
    stats_.motion_length += run.length;
    stats_.min_clearance = std::min(stats_.min_clearance, run.min_clearance);
    if (run.contact.contacts > 0) ++stats_.contacts;
    if (!run.ok) {
      *reached = run.origin;
      return {false, "device fault: " + run.fault};
    }
  }
  *reached = execute.back();  // settled within DynamicOptions::settle_position of it
  if (stop) return {false, guard_why, true};
  return {};
}

RayHit MujocoDevice::DoCast(const Vec3& origin, const Vec3& dir) {
  const Clock::time_point start = Clock::now();
  double pose_tolerance = kPoseTolerance * (1.0 + origin.norm());
  if (dynamic_) {
    // Settled within the settle tolerances; a failure is reported by the next move (a cast has no fault).
    const ExecutionReport run = dynamic_->Orient(dir);
    stats_.poses += run.poses;
    stats_.min_clearance = std::min(stats_.min_clearance, run.min_clearance);
    if (run.contact.contacts > 0) ++stats_.contacts;
    if (!run.ok) {
      if (pending_fault_.empty()) pending_fault_ = run.fault;
      stats_.cast_time_s += SecondsSince(start);
      return RayHit{};
    }
    pose_tolerance = std::sqrt(3.0) * dynamic_->options().settle_position + kPoseTolerance * (1.0 + origin.norm());
  } else {
    world_.SetDirection(dir);
    world_.UpdateKinematics();
  }
  const Vec3 actual_origin = world_.LaserOrigin();
  const Vec3 actual_dir = world_.LaserDirection();
  if ((actual_origin - origin).norm() > pose_tolerance) {
    Fail("turning the head moved the laser origin from " + Format(origin) + " to " + Format(actual_origin));
  }
  if (1.0 - actual_dir.dot(dir) > kDirectionTolerance) {
    Fail("laser axis " + Format(actual_dir) + " differs from the commanded direction " + Format(dir));
  }
  // Dynamic mode: the reading of the commanded ray, attributed to it because the head settled within the
  // stated tolerance of it (DynamicExecutor::ReadAtCommandedPose says why; it checks and records the residual).
  const LaserReading reading = dynamic_ ? dynamic_->ReadAtCommandedPose() : world_.Read();
  std::vector<std::string> warnings = TakeMujocoWarnings();
  if (!warnings.empty()) throw MujocoError("MuJoCo warning during a cast: " + warnings.front());
  ++stats_.casts;
  if (reading.first_hit == LaserReading::FirstHit::kRobot) ++stats_.self_occlusions;
  if (reading.first_hit == LaserReading::FirstHit::kOther) ++stats_.foreign_hits;

  RayHit hit;
  if (reading.object_distance >= 0.0 && reading.object_distance <= options_.max_range) {
    hit.hit = true;
    hit.distance = reading.object_distance;
    hit.point = origin + hit.distance * dir;
    ++stats_.hits;
  }
  stats_.cast_time_s += SecondsSince(start);

  const Clock::time_point verify_start = Clock::now();
  Verify(origin, dir, reading);
  stats_.verify_time_s += SecondsSince(verify_start);
  return hit;
}

void MujocoDevice::Verify(const Vec3& origin, const Vec3& dir, const LaserReading& reading) {
  if (reading.object >= 0) {
    const Truth* truth = truths_[reading.object].get();
    if (truth == nullptr) return;
    const std::optional<double> error = truth->HitError(origin, dir, reading.object_distance);
    if (!error) {
      ++stats_.truth_mismatches;
      return;
    }
    ++stats_.verified_hits;
    stats_.max_hit_disagreement = std::max(stats_.max_hit_disagreement, *error);
    return;
  }
  for (const auto& truth : truths_) {
    if (truth && truth->exact() && truth->Hits(origin, dir, options_.max_range)) {
      ++stats_.truth_mismatches;
      return;
    }
  }
}

// ---- building from a scenario ---------------------------------------------------------------------------

namespace {

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw MeshIoError(path + ": cannot open");
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// A binary STL's size is 84 + 50 * (triangle count in bytes 80..83); anything else (ASCII STL) is converted.
bool IsBinaryStl(const std::string& path) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec || size < 84) return false;
  std::ifstream in(path, std::ios::binary);
  char header[84];
  if (!in.read(header, 84)) return false;
  uint32_t count = 0;
  for (int i = 0; i < 4; ++i) count |= static_cast<uint32_t>(static_cast<unsigned char>(header[80 + i])) << (8 * i);
  return size == 84 + 50ull * count;
}

// Binary STL bytes of `mesh`, through sim/mesh_io's writer and a temporary file.
std::string StlBytes(const TriMesh& mesh) {
  static std::atomic<int> counter{0};
  const std::filesystem::path tmp = std::filesystem::temp_directory_path() /
                                    ("shapeprobe_mesh_" + std::to_string(::getpid()) + "_" +
                                     std::to_string(counter++) + ".stl");
  struct Remove {
    std::filesystem::path path;
    ~Remove() {
      std::error_code ec;
      std::filesystem::remove(path, ec);
    }
  } remove{tmp};
  WriteBinaryStl(mesh, tmp.string());
  return ReadBytes(tmp.string());
}

TriMesh Placed(TriMesh mesh, double scale, const Vec3& pos) {
  for (Vec3& v : mesh.vertices) v = scale * v + pos;
  return mesh;
}

}  // namespace

std::unique_ptr<ProbeDevice> MakeMujocoDevice(const Scenario& scenario) {
  const Clock::time_point start = Clock::now();
  const std::string where = scenario.path.empty() ? scenario.name : scenario.path;
  if (scenario.world.type != WorldSpec::Type::kMujoco) {
    throw std::invalid_argument(where + ": world.type: MakeMujocoDevice needs a mujoco world");
  }
  const MujocoWorldSpec& mj = scenario.world.mujoco;
  if (mj.mode != "kinematic" && mj.mode != "dynamic") {
    throw std::invalid_argument(where + ": world.mujoco.mode: '" + mj.mode + "' (allowed: kinematic, dynamic)");
  }
  if (!(scenario.device.head_radius > 0.0)) {
    throw std::invalid_argument(where + ": device.head_radius: must be > 0 [m] in a MuJoCo world (the head is a "
                                        "sphere that must not touch the objects)");
  }
  const ProbeOptions& probe = scenario.probe;

  // The device options first: a bad step, guard or clearance range fails before any object is built (a
  // tessellation takes seconds).
  MujocoDeviceOptions options;
  // Same default as the analytic world (apps/device_factory.cc): the diameter of the standoff shell.
  options.max_range = scenario.device.max_range > 0.0 ? scenario.device.max_range
                                                      : 2.0 * probe.omega.Inflated(probe.standoff).CircumRadius();
  options.step = mj.step;
  // The proximity guard at one pose step: no pose between two checks can touch (issue 5).
  options.guard = mj.guard >= 0.0 ? mj.guard : mj.step > 0.0 ? mj.step : 0.5 * scenario.device.head_radius;
  options.dynamic = mj.mode == "dynamic";
  if (!mj.velocity_limits.empty()) {
    options.dynamic_options.limits.velocity = Eigen::Map<const Eigen::VectorXd>(mj.velocity_limits.data(), 5);
    options.dynamic_options.limits.acceleration = Eigen::Map<const Eigen::VectorXd>(mj.acceleration_limits.data(), 5);
  }
  if (options.step > 0.5 * scenario.device.head_radius) {
    throw std::invalid_argument(where + ": world.mujoco.step: " + std::to_string(options.step) +
                                " exceeds half the head radius (" + std::to_string(0.5 * scenario.device.head_radius) +
                                " m): the head could pass through a thin part between two checks");
  }
  const double pose_step = options.step > 0.0 ? options.step : 0.5 * scenario.device.head_radius;
  if (options.guard > 0.0 && options.guard < pose_step) {
    throw std::invalid_argument(where + ": world.mujoco.guard: " + std::to_string(options.guard) +
                                " is below the pose step (" + std::to_string(pose_step) +
                                " m): a pose between two checks could touch; use 0 (no guard) or >= the step");
  }
  if (mj.clearance_range > 0.0 && !(mj.clearance_range >= options.guard)) {
    throw std::invalid_argument(where + ": world.mujoco.clearance_range: " + std::to_string(mj.clearance_range) +
                                " is below the guard (" + std::to_string(options.guard) +
                                " m): gaps are measured only within it; use 0 (sixteen head radii) or >= the guard");
  }

  SceneSpec spec;
  spec.name = where;
  spec.gantry.omega = probe.omega;
  spec.gantry.standoff = probe.standoff;
  spec.gantry.head_radius = scenario.device.head_radius;
  spec.gantry.clearance_range = mj.clearance_range;
  spec.actuators = mj.mode == "dynamic";

  std::shared_ptr<const ImplicitShape> world_shape;
  if (scenario.world.has_shape) world_shape = ImplicitShape::Compile(scenario.world.shape);

  std::vector<std::shared_ptr<const MujocoDevice::Truth>> truths;
  for (size_t i = 0; i < mj.objects.size(); ++i) {
    const MujocoObjectSpec& o = mj.objects[i];
    SceneObject s;
    s.name = o.name;
    s.pos = o.pos;
    s.size = o.size;
    s.source = where + ": world.mujoco.objects[" + std::to_string(i) + "] '" + o.name + "'";
    std::shared_ptr<const MujocoDevice::Truth> truth;
    if (o.type == "sphere" || o.type == "ellipsoid" || o.type == "capsule") {
      s.kind = o.type == "sphere"      ? SceneObject::Kind::kSphere
               : o.type == "ellipsoid" ? SceneObject::Kind::kEllipsoid
                                       : SceneObject::Kind::kCapsule;
      truth = world_shape ? MujocoDevice::ImplicitTruth(world_shape, Vec3::Zero()) : MujocoDevice::PrimitiveTruth(s);
    } else if (o.type == "mesh") {
      s.kind = SceneObject::Kind::kMesh;
      s.source += " (file " + o.file + ")";
      const std::string ext = Lower(std::filesystem::path(o.file).extension().string());
      if (ext != ".obj" && ext != ".stl" && ext != ".off" && ext != ".ply") {
        throw std::invalid_argument(s.source + ": unsupported mesh format '" + ext +
                                    "' (allowed: .obj, .stl, .off, .ply)");
      }
      const bool direct = ext == ".obj" || (ext == ".stl" && IsBinaryStl(o.file));
      std::optional<TriMesh> file_mesh;
      if (direct) {
        s.mesh_file = std::filesystem::absolute(o.file).lexically_normal().string();
        s.scale = o.scale;
      } else {
        file_mesh = ReadMesh(o.file);
        s.mesh_file = "shapeprobe_object" + std::to_string(i) + ".stl";
        s.scale = 1.0;
        spec.files.push_back({s.mesh_file, StlBytes(Placed(*file_mesh, o.scale, Vec3::Zero()))});
      }
      if (world_shape) {
        truth = MujocoDevice::ImplicitTruth(world_shape, Vec3::Zero());
      } else {
        if (!file_mesh) file_mesh = ReadMesh(o.file);
        truth = MujocoDevice::MeshTruth(Placed(*file_mesh, o.scale, o.pos));
      }
    } else if (o.type == "tessellate") {
      s.kind = SceneObject::Kind::kMesh;
      std::shared_ptr<const ImplicitShape> shape = ImplicitShape::Compile(o.shape);
      TessellateOptions t;
      t.bounding_center = probe.omega.center - o.pos;
      t.bounding_radius = kTessellationBallGrowth * probe.omega.CircumRadius();
      t.radius_bound = o.resolution;
      t.distance_bound = o.resolution;
      std::vector<Vec3> seeds;
      for (const InteriorPoint& ip : probe.interior_points) {
        if (shape->Value(ip.point - o.pos) <= 0.0) seeds.push_back(ip.point - o.pos);
      }
      if (seeds.empty()) {
        throw std::invalid_argument(s.source + ": no interior point lies inside this object's shape (the "
                                               "tessellation needs one per component)");
      }
      t.max_triangles = kMujocoStlMaxFaces;
      TessellateResult mesh;
      try {
        mesh = TessellateImplicit([&shape](const Vec3& p) { return shape->Value(p); }, seeds, t);
      } catch (const TessellationTooFine& e) {
        std::ostringstream msg;
        msg << s.source << ": resolution " << internal::FormatDouble(o.resolution) << " gives "
            << (e.estimated() ? "about " : "") << std::llround(e.triangles()) << " triangles (surface area "
            << std::setprecision(3) << e.area() << " m^2), more than MuJoCo reads from an STL file ("
            << kMujocoStlMaxFaces << "): use a resolution >= " << internal::FormatDouble(e.finest_radius_bound());
        throw std::invalid_argument(msg.str());
      }
      s.mesh_file = "shapeprobe_object" + std::to_string(i) + ".stl";
      s.source += " (tessellated at resolution " + internal::FormatDouble(o.resolution) + " m)";
      spec.files.push_back({s.mesh_file, StlBytes(mesh.mesh)});
      truth = MujocoDevice::ImplicitTruth(shape, o.pos);
    } else {
      throw std::invalid_argument(s.source + ": unknown object type '" + o.type + "'");
    }
    spec.objects.push_back(std::move(s));
    truths.push_back(std::move(truth));
  }

  auto device = std::make_unique<MujocoDevice>(MujocoWorld(spec), std::move(truths), options);
  device->set_build_time(SecondsSince(start));
  return device;
}

}  // namespace shapeprobe::sim
