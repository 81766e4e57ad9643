#include "sim/scenario.h"

#include <yaml-cpp/emitter.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "sim/implicit_shape.h"
#include "sim/mesh_io.h"
#include "sim/yaml_checked.h"

namespace shapeprobe::sim {

namespace {
std::string ComposeMessage(const std::string& where, const std::string& key_path, const std::string& problem,
                           const std::string& allowed) {
  std::string m = where;
  if (!key_path.empty()) m += (m.empty() ? "" : ": ") + key_path;
  m += (m.empty() ? "" : ": ") + problem;
  if (!allowed.empty()) m += " (allowed: " + allowed + ")";
  return m;
}
}  // namespace

ScenarioError::ScenarioError(std::string where, std::string key_path, const std::string& problem,
                             const std::string& allowed)
    : std::runtime_error(ComposeMessage(where, key_path, problem, allowed)),
      where_(std::move(where)),
      key_path_(std::move(key_path)) {}

namespace {

namespace fs = std::filesystem;
using internal::FormatDouble;
using internal::IndexPath;
using internal::JoinPath;
using internal::MapReader;
using internal::YamlNode;
using Json = nlohmann::ordered_json;

const std::vector<std::string> kTopKeys = {"name",   "seed",    "world",  "omega",    "standoff",
                                           "interior_points", "epsilon", "epsilon_s", "manifold",
                                           "device", "budgets", "strategy", "output"};

/// Default standoff as a fraction of Omega's circumradius.
constexpr double kDefaultStandoffFraction = 0.05;

std::string Join(const std::vector<std::string>& items) {
  std::string s;
  for (const auto& i : items) s += (s.empty() ? "" : ", ") + i;
  return s;
}

// --- overrides -----------------------------------------------------------------------------------------

struct PathSegment {
  std::string key;
  bool bracketed = false;  // written as [n]
};

std::vector<PathSegment> SplitOverridePath(const std::string& key, const std::string& where) {
  std::vector<PathSegment> segments;
  std::string current;
  auto flush = [&](size_t pos) {
    if (current.empty())
      throw ScenarioError(where, key, "empty segment at character " + std::to_string(pos + 1) + " of the key path",
                          "dotted keys such as omega.ball.radius or interior_points[0].point");
    segments.push_back({current, false});
    current.clear();
  };
  for (size_t i = 0; i < key.size(); ++i) {
    const char c = key[i];
    if (c == '.') {
      if (!(i > 0 && key[i - 1] == ']')) flush(i);
    } else if (c == '[') {
      if (!current.empty()) flush(i);
      const size_t close = key.find(']', i);
      const std::string index = close == std::string::npos ? "" : key.substr(i + 1, close - i - 1);
      if (index.empty() || index.find_first_not_of("0123456789") != std::string::npos)
        throw ScenarioError(where, key, "bad index at character " + std::to_string(i + 1) + " of the key path",
                            "[n] with n a non-negative integer");
      segments.push_back({index, true});
      i = close;
      if (i + 1 < key.size() && key[i + 1] != '.' && key[i + 1] != '[')
        throw ScenarioError(where, key, "expected '.' or '[' after ']'", "dotted keys such as interior_points[0].point");
    } else {
      current += c;
    }
  }
  if (!current.empty() || segments.empty() || (key.back() == '.')) flush(key.size());
  return segments;
}

void ApplyOverride(YamlNode* root, const std::string& text) {
  const std::string where = "--set " + text;
  const size_t eq = text.find('=');
  if (eq == std::string::npos || eq == 0)
    throw ScenarioError(where, "", "expected key.path=value", "e.g. --set epsilon=0.05 or --set omega.ball.radius=3");
  std::string key = text.substr(0, eq);
  while (!key.empty() && (key.back() == ' ' || key.back() == '\t')) key.pop_back();  // "epsilon = 0.3"
  while (!key.empty() && (key.front() == ' ' || key.front() == '\t')) key.erase(key.begin());
  if (key.empty())
    throw ScenarioError(where, "", "expected key.path=value", "e.g. --set epsilon=0.05 or --set omega.ball.radius=3");
  const std::vector<PathSegment> segments = SplitOverridePath(key, where);
  YamlNode value = internal::ParseYaml(text.substr(eq + 1), "", where);

  YamlNode* cur = root;
  std::string path;
  for (size_t i = 0; i < segments.size(); ++i) {
    const PathSegment& seg = segments[i];
    if (cur->kind == YamlNode::Kind::kNull) {
      cur->kind = YamlNode::Kind::kMap;
      cur->where = where;
    }
    YamlNode* child = nullptr;
    std::string child_path;
    if (cur->kind == YamlNode::Kind::kMap && !seg.bracketed) {
      child_path = JoinPath(path, seg.key);
      child = cur->Find(seg.key);
      if (child == nullptr) {
        YamlNode k;
        k.kind = YamlNode::Kind::kScalar;
        k.scalar = seg.key;
        k.where = where;
        YamlNode v;
        v.where = where;
        cur->entries.emplace_back(std::move(k), std::move(v));
        child = &cur->entries.back().second;
      }
    } else if (cur->kind == YamlNode::Kind::kSequence) {
      const size_t n = cur->items.size();
      if (seg.key.find_first_not_of("0123456789") != std::string::npos)
        throw ScenarioError(where, path, "is a sequence, so '" + seg.key + "' must be an index",
                            n == 0 ? "no index: the sequence is empty" : "0.." + std::to_string(n - 1));
      const size_t index = std::stoul(seg.key);
      child_path = IndexPath(path, index);
      if (index >= n)
        throw ScenarioError(where, child_path, "index out of range",
                            n == 0 ? "no index: the sequence is empty" : "0.." + std::to_string(n - 1));
      child = &cur->items[index];
    } else {
      throw ScenarioError(where, path.empty() ? key : path,
                          "is " + cur->Describe() + ", which has no " +
                              (seg.bracketed ? "index [" + seg.key + "]" : "key '" + seg.key + "'"));
    }
    cur = child;
    path = child_path;
  }
  *cur = std::move(value);
}

// --- reading the schema ----------------------------------------------------------------------------------

const char* kShapeAllowed = "a map with one of expr (with params), union, intersection, smooth_union";

ShapeSpec ReadShape(const YamlNode& node, const std::string& path, int depth = 0) {
  MapReader m(node, path, {"expr", "params", "union", "intersection", "smooth_union"});
  ShapeSpec spec;
  spec.where = node.where;
  std::vector<std::string> kinds;
  for (const char* k : {"expr", "union", "intersection", "smooth_union"})
    if (m.Has(k)) kinds.push_back(k);
  if (kinds.empty()) internal::Fail(node, path, "no shape given", kShapeAllowed);
  if (kinds.size() > 1)
    internal::Fail(*m.FindKey(kinds[1]), m.Child(kinds[1]), "conflicts with " + kinds[0] + ": a shape node has exactly one kind",
                   kShapeAllowed);
  if (m.Has("params") && kinds[0] != "expr")
    internal::Fail(*m.FindKey("params"), m.Child("params"), "only allowed next to expr");

  auto read_children = [&](const YamlNode& list, const std::string& list_path) {
    const auto& items = internal::ReadSequence(list, list_path, "a sequence of at least one shape");
    if (items.empty()) internal::Fail(list, list_path, "empty", "a sequence of at least one shape");
    for (size_t i = 0; i < items.size(); ++i) spec.children.push_back(ReadShape(items[i], IndexPath(list_path, i), depth + 1));
  };

  if (kinds[0] == "expr") {
    spec.op = ShapeSpec::Op::kExpr;
    spec.expr = internal::ReadString(*m.Find("expr"), m.Child("expr"),
                                     "a muparser formula in x, y, z and the params, f < 0 inside");
    // A formula given by --set is blamed there, not on the file's shape node.
    if (m.Find("expr")->where.rfind("--set ", 0) == 0) spec.where = m.Find("expr")->where;
    if (const YamlNode* params = m.Find("params")) {
      const std::string ppath = m.Child("params");
      if (params->kind != YamlNode::Kind::kMap && params->kind != YamlNode::Kind::kNull)
        internal::Fail(*params, ppath, "expected a map, got " + params->Describe(), "a map name: number");
      for (const auto& [k, v] : params->entries) {
        const std::string& name = k.scalar;
        const bool identifier = !name.empty() && (std::isalpha(static_cast<unsigned char>(name[0])) || name[0] == '_') &&
                                name.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_") ==
                                    std::string::npos;
        if (!identifier || name == "x" || name == "y" || name == "z")
          throw ScenarioError(k.where, JoinPath(ppath, name), "not a usable parameter name",
                              "identifiers [A-Za-z_][A-Za-z0-9_]* other than x, y, z");
        spec.params.emplace_back(name, internal::ReadNumber(v, JoinPath(ppath, name), "a number"));
      }
    }
  } else if (kinds[0] == "union" || kinds[0] == "intersection") {
    spec.op = kinds[0] == "union" ? ShapeSpec::Op::kUnion : ShapeSpec::Op::kIntersection;
    read_children(*m.Find(kinds[0]), m.Child(kinds[0]));
  } else {
    spec.op = ShapeSpec::Op::kSmoothUnion;
    MapReader su(*m.Find("smooth_union"), m.Child("smooth_union"), {"k", "of"});
    if (const YamlNode* k = su.Find("k")) spec.k = internal::ReadPositive(*k, su.Child("k"));
    read_children(su.Require("of", "a sequence of at least one shape"), su.Child("of"));
  }
  return spec;
}

Omega ReadOmega(const YamlNode& node, const std::string& path) {
  MapReader m(node, path, {"ball", "box"});
  const char* kAllowed = "exactly one of ball: {center, radius} or box: {min, max}";
  if (m.Has("ball") == m.Has("box")) {
    if (m.Has("ball")) internal::Fail(*m.FindKey("box"), m.Child("box"), "conflicts with ball", kAllowed);
    internal::Fail(node, path, "missing ball or box", kAllowed);
  }
  Omega omega;
  if (m.Has("ball")) {
    MapReader b(*m.Find("ball"), m.Child("ball"), {"center", "radius"});
    omega.kind = Omega::Kind::kBall;
    if (const YamlNode* c = b.Find("center")) omega.center = internal::ReadVec3(*c, b.Child("center"));
    omega.radius = internal::ReadPositive(b.Require("radius", "a number > 0 [m]"), b.Child("radius"));
  } else {
    MapReader b(*m.Find("box"), m.Child("box"), {"min", "max"});
    omega.kind = Omega::Kind::kBox;
    const Vec3 lo = internal::ReadVec3(b.Require("min", "[x, y, z] [m]"), b.Child("min"));
    const YamlNode& max_node = b.Require("max", "[x, y, z] [m], each > min");
    const Vec3 hi = internal::ReadVec3(max_node, b.Child("max"));
    for (int i = 0; i < 3; ++i)
      if (!(hi[i] > lo[i]))
        internal::Fail(max_node.items[i], IndexPath(b.Child("max"), i),
                       FormatDouble(hi[i]) + " is not greater than min[" + std::to_string(i) + "] = " + FormatDouble(lo[i]),
                       "max > min on every axis");
    omega.center = 0.5 * (lo + hi);
    omega.half_extent = 0.5 * (hi - lo);
  }
  return omega;
}

double CircumRadiusOf(const Omega& omega) {
  return omega.kind == Omega::Kind::kBall ? omega.radius : omega.half_extent.norm();
}

bool StrictlyInside(const Omega& omega, const Vec3& p) {
  if (omega.kind == Omega::Kind::kBall) return (p - omega.center).norm() < omega.radius;
  for (int i = 0; i < 3; ++i)
    if (!(std::abs(p[i] - omega.center[i]) < omega.half_extent[i])) return false;
  return true;
}

std::string DescribeOmega(const Omega& omega) {
  auto v = [](const Vec3& p) {
    std::string s = "[";
    s += FormatDouble(p.x()) + ", " + FormatDouble(p.y()) + ", " + FormatDouble(p.z()) + "]";
    return s;
  };
  if (omega.kind == Omega::Kind::kBall) return "ball center " + v(omega.center) + " radius " + FormatDouble(omega.radius);
  return "box min " + v(omega.center - omega.half_extent) + " max " + v(omega.center + omega.half_extent);
}

std::string ResolvePath(const fs::path& folder, const std::string& file) {
  fs::path p(file);
  if (p.is_relative()) p = folder / p;
  return p.lexically_normal().string();
}

MujocoObjectSpec ReadMujocoObject(const YamlNode& node, const std::string& path, const fs::path& folder) {
  MapReader m(node, path, {"name", "type", "size", "pos", "file", "scale", "shape", "resolution"});
  MujocoObjectSpec o;
  o.name = internal::ReadString(m.Require("name", "a unique name"), m.Child("name"), "a unique name");
  static constexpr const char* kTypes[] = {"sphere", "ellipsoid", "capsule", "mesh", "tessellate"};
  const size_t t = internal::ReadEnum(m.Require("type", "sphere, ellipsoid, capsule, mesh, tessellate"), m.Child("type"),
                                      {"sphere", "ellipsoid", "capsule", "mesh", "tessellate"});
  o.type = kTypes[t];
  auto only_for = [&](const char* key, std::initializer_list<size_t> types, const char* which) {
    const YamlNode* v = m.Find(key);
    if (v == nullptr) return false;
    for (size_t ok : types)
      if (ok == t) return true;
    internal::Fail(*m.FindKey(key), m.Child(key), std::string("not allowed for type ") + o.type,
                   std::string("only for type ") + which);
  };
  if (const YamlNode* p = m.Find("pos")) o.pos = internal::ReadVec3(*p, m.Child("pos"));
  static constexpr size_t kSizeCount[] = {1, 3, 2};
  static constexpr const char* kSizeMeaning[] = {"[radius] [m]", "[rx, ry, rz] [m]", "[radius, half_length] [m]"};
  if (t <= 2) {
    const std::string allowed = std::string(kSizeMeaning[t]) + ", each > 0";
    const YamlNode& s = m.Require("size", allowed);
    o.size = internal::ReadNumberList(s, m.Child("size"), allowed);
    if (o.size.size() != kSizeCount[t])
      internal::Fail(s, m.Child("size"),
                     "expected " + std::to_string(kSizeCount[t]) + " numbers for a " + o.type + ", got " +
                         std::to_string(o.size.size()),
                     allowed);
    for (size_t i = 0; i < o.size.size(); ++i)
      if (!(o.size[i] > 0.0)) internal::Fail(s.items[i], IndexPath(m.Child("size"), i), "out of range", allowed);
  } else {
    only_for("size", {0, 1, 2}, "sphere, ellipsoid, capsule");
  }
  if (t == 3) {
    const YamlNode& f = m.Require("file", "a mesh file (OBJ, STL, OFF, PLY) relative to the scenario's folder");
    o.file = ResolvePath(folder, internal::ReadString(f, m.Child("file"), "a mesh file path"));
    std::error_code ec;
    if (!fs::is_regular_file(o.file, ec))
      internal::Fail(f, m.Child("file"), "file not found: " + o.file, "an existing mesh file");
    if (const YamlNode* s = m.Find("scale")) o.scale = internal::ReadPositive(*s, m.Child("scale"));
  } else {
    only_for("file", {3}, "mesh");
    only_for("scale", {3}, "mesh");
  }
  if (t == 4) {
    o.shape = ReadShape(m.Require("shape", kShapeAllowed), m.Child("shape"));
    if (const YamlNode* r = m.Find("resolution")) o.resolution = internal::ReadPositive(*r, m.Child("resolution"));
  } else {
    only_for("shape", {4}, "tessellate");
    only_for("resolution", {4}, "tessellate");
  }
  return o;
}

// world.mujoco.limits: {velocity: [5 numbers > 0], acceleration: [5 numbers > 0]}, joints x, y, z, pan, tilt.
void ReadJointLimits(const YamlNode& node, const std::string& path, MujocoWorldSpec& mj) {
  MapReader m(node, path, {"velocity", "acceleration"});
  static constexpr int kJoints = 5;
  auto read = [&](const char* key, const char* units) {
    const std::string allowed = std::string("5 numbers > 0 for the joints x, y, z, pan, tilt ") + units;
    const YamlNode& list = m.Require(key, allowed);
    std::vector<double> values = internal::ReadNumberList(list, m.Child(key), allowed);
    if (values.size() != kJoints)
      internal::Fail(list, m.Child(key), "expected 5 numbers, got " + std::to_string(values.size()), allowed);
    const auto& items = internal::ReadSequence(list, m.Child(key), allowed);
    for (size_t j = 0; j < values.size(); ++j)
      if (!(values[j] > 0.0) || !std::isfinite(values[j]))
        internal::Fail(items[j], IndexPath(m.Child(key), j), "out of range: " + FormatDouble(values[j]), allowed);
    return values;
  };
  mj.velocity_limits = read("velocity", "[m/s, m/s, m/s, rad/s, rad/s]");
  mj.acceleration_limits = read("acceleration", "[m/s^2, m/s^2, m/s^2, rad/s^2, rad/s^2]");
}

WorldSpec ReadWorld(const YamlNode& node, const std::string& path, const fs::path& folder) {
  MapReader m(node, path, {"type", "shape", "reach", "mujoco"});
  WorldSpec w;
  if (const YamlNode* t = m.Find("type"))
    w.type = internal::ReadEnum(*t, m.Child("type"), {"analytic", "mujoco"}) == 0 ? WorldSpec::Type::kAnalytic
                                                                                  : WorldSpec::Type::kMujoco;
  if (w.type == WorldSpec::Type::kAnalytic) {
    w.shape = ReadShape(m.Require("shape", kShapeAllowed), m.Child("shape"));
    w.has_shape = true;
    if (m.Has("mujoco"))
      internal::Fail(*m.FindKey("mujoco"), m.Child("mujoco"), "not allowed for an analytic world", "only with type: mujoco");
  } else {
    if (const YamlNode* s = m.Find("shape")) {
      w.shape = ReadShape(*s, m.Child("shape"));
      w.has_shape = true;
    }
    MapReader mj(m.Require("mujoco", "a map with objects, mode, step, guard, clearance_range, limits"),
                 m.Child("mujoco"), {"mode", "step", "guard", "clearance_range", "objects", "limits"});
    if (const YamlNode* mode = mj.Find("mode"))
      w.mujoco.mode = internal::ReadEnum(*mode, mj.Child("mode"), {"kinematic", "dynamic"}) == 0 ? "kinematic" : "dynamic";
    if (const YamlNode* step = mj.Find("step")) w.mujoco.step = internal::ReadNonNegative(*step, mj.Child("step"));
    if (const YamlNode* guard = mj.Find("guard")) w.mujoco.guard = internal::ReadNonNegative(*guard, mj.Child("guard"));
    if (const YamlNode* range = mj.Find("clearance_range"))
      w.mujoco.clearance_range = internal::ReadNonNegative(*range, mj.Child("clearance_range"));
    if (const YamlNode* limits = mj.Find("limits")) ReadJointLimits(*limits, mj.Child("limits"), w.mujoco);
    const std::string allowed = "a sequence of at least one object {name, type, ...}";
    const YamlNode& objects = mj.Require("objects", allowed);
    const auto& items = internal::ReadSequence(objects, mj.Child("objects"), allowed);
    if (items.empty()) internal::Fail(objects, mj.Child("objects"), "empty", allowed);
    std::map<std::string, std::string> seen;
    for (size_t i = 0; i < items.size(); ++i) {
      const std::string opath = IndexPath(mj.Child("objects"), i);
      MujocoObjectSpec o = ReadMujocoObject(items[i], opath, folder);
      const YamlNode* name_node = items[i].Find("name");
      if (auto [it, fresh] = seen.emplace(o.name, name_node->where); !fresh)
        internal::Fail(*name_node, JoinPath(opath, "name"), "duplicate name '" + o.name + "' (first at " + it->second + ")",
                       "unique object names");
      w.mujoco.objects.push_back(std::move(o));
    }
  }
  if (const YamlNode* r = m.Find("reach")) w.reach = internal::ReadNonNegative(*r, m.Child("reach"));
  return w;
}

// --- the resolved scenario -------------------------------------------------------------------------------

Json VecJson(const Vec3& v) { return Json::array({v.x(), v.y(), v.z()}); }

Json ShapeJson(const ShapeSpec& s) {
  Json j = Json::object();
  auto children = [&] {
    Json list = Json::array();
    for (const auto& c : s.children) list.push_back(ShapeJson(c));
    return list;
  };
  switch (s.op) {
    case ShapeSpec::Op::kExpr: {
      j["expr"] = s.expr;
      Json params = Json::object();
      for (const auto& [k, v] : s.params) params[k] = v;
      if (!s.params.empty()) j["params"] = params;
      break;
    }
    case ShapeSpec::Op::kUnion:
      j["union"] = children();
      break;
    case ShapeSpec::Op::kIntersection:
      j["intersection"] = children();
      break;
    case ShapeSpec::Op::kSmoothUnion:
      j["smooth_union"] = Json{{"k", s.k}, {"of", children()}};
      break;
  }
  return j;
}

const char* ToName(RefineOrder o) { return o == RefineOrder::kLargestFirst ? "largest_first" : "nearest_within_factor"; }
const char* ToName(Planner p) { return p == Planner::kPaper ? "paper" : "shortest_known_free"; }
const char* ToName(CastFrom c) { return c == CastFrom::kVertex ? "vertex" : "line"; }
const char* ToName(UpdateOrder u) { return u == UpdateOrder::kCreation ? "creation" : "nearest"; }

Json ResolvedJson(const Scenario& s) {
  Json j;
  j["name"] = s.name;
  j["seed"] = s.probe.seed;
  Json world;
  world["type"] = s.world.type == WorldSpec::Type::kAnalytic ? "analytic" : "mujoco";
  if (s.world.has_shape) world["shape"] = ShapeJson(s.world.shape);
  world["reach"] = s.world.reach;
  if (s.world.type == WorldSpec::Type::kMujoco) {
    Json mj;
    mj["mode"] = s.world.mujoco.mode;
    mj["step"] = s.world.mujoco.step;
    if (s.world.mujoco.guard >= 0.0) mj["guard"] = s.world.mujoco.guard;  // -1: unset (the pose step)
    mj["clearance_range"] = s.world.mujoco.clearance_range;
    if (!s.world.mujoco.velocity_limits.empty())
      mj["limits"] = Json{{"velocity", s.world.mujoco.velocity_limits},
                          {"acceleration", s.world.mujoco.acceleration_limits}};
    Json objects = Json::array();
    for (const auto& o : s.world.mujoco.objects) {
      Json jo;
      jo["name"] = o.name;
      jo["type"] = o.type;
      if (!o.size.empty()) jo["size"] = o.size;
      jo["pos"] = VecJson(o.pos);
      if (o.type == "mesh") {
        jo["file"] = o.file;
        jo["scale"] = o.scale;
      }
      if (o.type == "tessellate") {
        jo["shape"] = ShapeJson(o.shape);
        jo["resolution"] = o.resolution;
      }
      objects.push_back(jo);
    }
    mj["objects"] = objects;
    world["mujoco"] = mj;
  }
  j["world"] = world;
  const Omega& om = s.probe.omega;
  if (om.kind == Omega::Kind::kBall)
    j["omega"] = Json{{"ball", Json{{"center", VecJson(om.center)}, {"radius", om.radius}}}};
  else
    j["omega"] = Json{{"box", Json{{"min", VecJson(om.center - om.half_extent)}, {"max", VecJson(om.center + om.half_extent)}}}};
  j["standoff"] = s.probe.standoff;
  Json points = Json::array();
  for (const auto& p : s.probe.interior_points) points.push_back(Json{{"name", p.name}, {"point", VecJson(p.point)}});
  j["interior_points"] = points;
  j["epsilon"] = s.probe.epsilon;
  j["epsilon_s"] = s.probe.epsilon_s;
  j["manifold"] = s.probe.manifold;
  j["device"] = Json{{"max_range", s.device.max_range}, {"head_radius", s.device.head_radius}};
  const Budgets& b = s.probe.budgets;
  j["budgets"] = Json{{"max_samples", b.max_samples},
                      {"max_probes", b.max_probes},
                      {"max_displacement", b.max_displacement},
                      {"max_wall_time_s", b.max_wall_time_s}};
  j["strategy"] = Json{{"order", ToName(s.probe.order)},
                       {"planner", ToName(s.probe.planner)},
                       {"order_factor", s.probe.order_factor},
                       {"cast_from", ToName(s.probe.cast_from)},
                       {"update_order", ToName(s.probe.update_order)},
                       {"reuse_lines", s.probe.reuse_lines},
                       {"ray_cost", s.probe.ray_cost},
                       {"defer_beyond", s.probe.defer_beyond},
                       {"serve_candidates", s.probe.serve_candidates}};
  j["output"] = Json{{"dir", s.output_dir}};
  return j;
}

void EmitYaml(YAML::Emitter& out, const Json& j) {
  switch (j.type()) {
    case Json::value_t::object:
      out << YAML::BeginMap;
      for (const auto& [k, v] : j.items()) {
        out << YAML::Key << k << YAML::Value;
        EmitYaml(out, v);
      }
      out << YAML::EndMap;
      break;
    case Json::value_t::array: {
      bool scalars = true;
      for (const auto& v : j) scalars = scalars && v.is_primitive();
      if (scalars) out << YAML::Flow;
      out << YAML::BeginSeq;
      for (const auto& v : j) EmitYaml(out, v);
      out << YAML::EndSeq;
      break;
    }
    case Json::value_t::string:
      out << YAML::DoubleQuoted << j.get<std::string>();
      break;
    case Json::value_t::boolean:
      out << (j.get<bool>() ? "true" : "false");
      break;
    case Json::value_t::number_float:
      out << FormatDouble(j.get<double>());
      break;
    case Json::value_t::number_unsigned:
      out << std::to_string(j.get<uint64_t>());
      break;
    case Json::value_t::number_integer:
      out << std::to_string(j.get<int64_t>());
      break;
    default:
      out << YAML::Null;
      break;
  }
}

// Assumptions A1 and A2 for the object of world.shape, as far as sampling tells (a scenario that broke them
// was accepted, and the tessellation of such an object never ended): f > 0 at 4000 points of Omega's boundary
// (S strictly inside Omega), f < 0 at every interior point (Section 6: one inside each component). A shape
// that does not compile is left to the world's construction, which names the formula's error.
void CheckObjectInOmega(const Scenario& s, const YamlNode& omega_node, const std::vector<const YamlNode*>& points) {
  std::shared_ptr<const ImplicitShape> shape;
  try {
    shape = ImplicitShape::Compile(s.world.shape);
  } catch (const std::exception&) {
    return;
  }
  const Omega& omega = s.probe.omega;
  for (const Vec3& d : FibonacciDirections(4000)) {
    const Vec3 q = omega.kind == Omega::Kind::kBall
                       ? Vec3(omega.center + omega.radius * d)
                       : Vec3(omega.center + (omega.half_extent.array() / d.array().abs()).minCoeff() * d);
    const double f = shape->Value(q);
    if (std::isnan(f))
      throw ScenarioError(s.world.shape.where, "world.shape",
                          "the formula is not a number at [" + FormatDouble(q.x()) + ", " + FormatDouble(q.y()) +
                              ", " + FormatDouble(q.z()) +
                              "] on omega's boundary (NaN: a square root or log of a negative value?)",
                          "a formula defined on all of omega, f > 0 on its boundary");
    if (!(f > 0.0))
      internal::Fail(omega_node, "omega",
                     "the object (world.shape) reaches omega's boundary at [" + FormatDouble(q.x()) + ", " +
                         FormatDouble(q.y()) + ", " + FormatDouble(q.z()) + "] (f = " + FormatDouble(f) + ")",
                     "an omega that holds the object strictly inside it (assumption A2)");
  }
  for (size_t i = 0; i < s.probe.interior_points.size(); ++i) {
    const double f = shape->Value(s.probe.interior_points[i].point);
    if (std::isnan(f))
      throw ScenarioError(s.world.shape.where, "world.shape",
                          "the formula is not a number at " + IndexPath("interior_points", i) +
                              ".point (NaN: a square root or log of a negative value?)",
                          "a formula defined on all of omega, f < 0 inside the object");
    if (!(f < 0.0))
      internal::Fail(*points[i], IndexPath("interior_points", i) + ".point",
                     "lies outside the object (world.shape: f = " + FormatDouble(f) + " >= 0)",
                     "a point inside a component of the object, f < 0 (Section 6)");
  }
}

// Assumption A2 for a MuJoCo world's objects, as far as sampling tells: 4000 points of each primitive's surface
// (axis-aligned at its pos: a sphere, an ellipsoid, a capsule along z) and every vertex of a mesh file (scaled,
// placed) strictly inside omega. A mesh file that does not read, or holds no triangle, is an error at its `file`
// (MuJoCo would report it against the generated scene, the raycaster without the file's name).
// How far p lies inside omega (its distance to omega's boundary; negative outside).
double DepthInOmega(const Omega& omega, const Vec3& p) {
  if (omega.kind == Omega::Kind::kBall) return omega.radius - (p - omega.center).norm();
  return (omega.half_extent - (p - omega.center).cwiseAbs()).minCoeff();
}

// Returns, per object, the least depth in omega of the points checked (infinity when none were).
std::vector<double> CheckMujocoObjectsInOmega(const Scenario& s, const YamlNode& world_node) {
  std::vector<double> depth(s.world.mujoco.objects.size(), std::numeric_limits<double>::infinity());
  const YamlNode* mujoco = world_node.Find("mujoco");
  const YamlNode* list = mujoco ? mujoco->Find("objects") : nullptr;
  const auto& objects = s.world.mujoco.objects;
  const Omega& omega = s.probe.omega;
  for (size_t i = 0; i < objects.size(); ++i) {
    const MujocoObjectSpec& o = objects[i];
    std::vector<Vec3> points;
    if (o.type == "sphere" || o.type == "ellipsoid" || o.type == "capsule") {
      const double a = o.size.empty() ? 0.0 : o.size[0];
      const Vec3 axes = o.type == "ellipsoid" && o.size.size() >= 3 ? Vec3(o.size[0], o.size[1], o.size[2])
                                                                    : Vec3(a, a, a);
      const double half = o.type == "capsule" && o.size.size() >= 2 ? o.size[1] : 0.0;
      for (const Vec3& d : FibonacciDirections(4000))
        points.push_back(o.pos + axes.cwiseProduct(d) + Vec3(0, 0, d.z() >= 0.0 ? half : -half));
    } else if (o.type == "mesh") {
      std::string problem;
      try {
        const TriMesh mesh = ReadMesh(o.file);
        if (mesh.triangles.empty()) problem = o.file + ": no triangles";
        for (const Vec3& v : mesh.vertices) points.push_back(o.scale * v + o.pos);
      } catch (const std::exception& e) {
        problem = e.what();
        // With world.shape as the truth an OBJ or STL goes to MuJoCo's own reader: its verdict, not ours.
        std::string ext = fs::path(o.file).extension().string();
        for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        if (s.world.has_shape && (ext == ".obj" || ext == ".stl")) continue;
      }
      if (!problem.empty()) {
        const std::string key = IndexPath("world.mujoco.objects", i) + ".file";
        const char* allowed = "a mesh file (OBJ, STL, OFF, PLY) of triangles";
        const YamlNode* file = list != nullptr && list->kind == YamlNode::Kind::kSequence && i < list->items.size()
                                   ? list->items[i].Find("file")
                                   : nullptr;
        if (file != nullptr) internal::Fail(*file, key, problem, allowed);
        throw ScenarioError(s.path, key, problem, allowed);
      }
    }
    for (const Vec3& q : points) {
      depth[i] = std::min(depth[i], DepthInOmega(omega, q));
      if (StrictlyInside(omega, q)) continue;
      const std::string key = IndexPath("world.mujoco.objects", i);
      const std::string problem = "'" + o.name + "' reaches beyond omega (" + DescribeOmega(omega) + ") at [" +
                                  FormatDouble(q.x()) + ", " + FormatDouble(q.y()) + ", " + FormatDouble(q.z()) + "]";
      const char* allowed = "objects strictly inside omega (assumption A2)";
      if (list != nullptr && list->kind == YamlNode::Kind::kSequence && i < list->items.size())
        internal::Fail(list->items[i], key, problem, allowed);
      throw ScenarioError(s.path, key, problem, allowed);
    }
  }
  return depth;
}

// Section 6 for a MuJoCo world without world.shape: each interior point inside one of its objects, where that is
// decidable here (primitives, tessellated shapes); with a mesh file among the objects the world's construction
// decides (its first ray from the point).
void CheckMujocoInteriorPoints(const Scenario& s, const std::vector<const YamlNode*>& points) {
  const auto& objects = s.world.mujoco.objects;
  std::vector<std::shared_ptr<const ImplicitShape>> shapes(objects.size());
  for (size_t k = 0; k < objects.size(); ++k) {
    if (objects[k].type == "mesh") return;
    if (objects[k].type != "tessellate") continue;
    try {
      shapes[k] = ImplicitShape::Compile(objects[k].shape);
    } catch (const std::exception&) {
      return;  // the world's construction names the formula's error
    }
  }
  const auto inside = [&](size_t k, const Vec3& p) {
    const MujocoObjectSpec& o = objects[k];
    const Vec3 q = p - o.pos;
    if (o.type == "tessellate") return shapes[k]->Value(q) <= 0.0;  // as the tessellation's seeds
    if (o.size.empty()) return false;
    if (o.type == "sphere") return q.norm() < o.size[0];
    if (o.type == "ellipsoid" && o.size.size() >= 3)
      return q.cwiseQuotient(Vec3(o.size[0], o.size[1], o.size[2])).squaredNorm() < 1.0;
    if (o.type == "capsule" && o.size.size() >= 2)  // along z, half-length size[1]
      return Vec3(q.x(), q.y(), q.z() - std::clamp(q.z(), -o.size[1], o.size[1])).norm() < o.size[0];
    return true;  // a shape this check does not know: not blamed
  };
  for (size_t i = 0; i < s.probe.interior_points.size() && i < points.size(); ++i) {
    const Vec3& p = s.probe.interior_points[i].point;
    bool found = false;
    for (size_t k = 0; k < objects.size() && !found; ++k) found = inside(k, p);
    if (found) continue;
    std::string names;
    for (const MujocoObjectSpec& o : objects) names += (names.empty() ? "" : ", ") + o.name + " (" + o.type + ")";
    internal::Fail(*points[i], IndexPath("interior_points", i) + ".point", "lies in no object of the world: " + names,
                   "a point inside one of world.mujoco.objects (Section 6)");
  }
}

// A MuJoCo world's pose step, guard and clearance range against each other and the head (the device checks
// them again, without the file's lines): the step at most half the head radius, the guard 0 or at least the
// step, the clearance range 0 or at least the guard.
void CheckMujocoSteps(const Scenario& s, const YamlNode& world_node) {
  const MujocoWorldSpec& mj = s.world.mujoco;
  const YamlNode* node = world_node.Find("mujoco");
  const auto fail = [&](const char* key, const std::string& problem, const std::string& allowed) {
    const std::string path = std::string("world.mujoco.") + key;
    if (const YamlNode* n = node != nullptr ? node->Find(key) : nullptr) internal::Fail(*n, path, problem, allowed);
    throw ScenarioError(s.path, path, problem, allowed);
  };
  const double half_head = 0.5 * s.device.head_radius;
  if (mj.step > half_head)
    fail("step", FormatDouble(mj.step) + " exceeds half the head radius (" + FormatDouble(half_head) +
                     " m): the head could pass through a thin part between two checks",
         "0 (half the head radius) or at most half of device.head_radius");
  const double pose_step = mj.step > 0.0 ? mj.step : half_head;
  const double guard = mj.guard >= 0.0 ? mj.guard : pose_step;
  if (guard > 0.0 && guard < pose_step)
    fail("guard", FormatDouble(guard) + " is below the pose step (" + FormatDouble(pose_step) +
                      " m): a pose between two checks could touch",
         "0 (no guard) or at least the pose step");
  if (mj.clearance_range > 0.0 && !(mj.clearance_range >= guard))
    fail("clearance_range", FormatDouble(mj.clearance_range) + " is below the guard (" + FormatDouble(guard) +
                                " m): gaps are measured only within it",
         "0 (sixteen head radii) or at least the guard");
  if (mj.clearance_range == 0.0 && guard > 16.0 * s.device.head_radius)  // the device's default range
    fail("guard", FormatDouble(guard) + " exceeds the clearance range, sixteen head radii (" +
                      FormatDouble(16.0 * s.device.head_radius) + " m), where gaps are measured",
         "at most the clearance range (world.mujoco.clearance_range)");
  // Dynamic mode: the executed motion strays up to the tracking tolerance (a quarter head radius) from the plan.
  if (mj.mode == "dynamic" && guard > 0.0 && !(guard > 0.25 * s.device.head_radius))
    fail("guard", FormatDouble(guard) + " does not exceed the dynamic tracking tolerance (" +
                      FormatDouble(0.25 * s.device.head_radius) + " m, a quarter of the head radius)",
         "0 (no guard) or more than a quarter of device.head_radius");
}

Scenario Interpret(const YamlNode& root, const std::string& path) {
  const fs::path file(path);
  const fs::path folder = fs::absolute(file).parent_path();
  MapReader top(root, "", kTopKeys);
  Scenario s;
  s.path = path;

  static constexpr const char* kNameChars = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.";
  // Without `name`: the file's stem, each character outside the name's alphabet replaced by '_' ("my torus.yaml"
  // names runs/my_torus).
  s.name = file.stem().string();
  for (char& c : s.name)
    if (std::strchr(kNameChars, c) == nullptr || c == '\0') c = '_';
  if (s.name.empty() || s.name == "." || s.name == "..") s.name = "scenario";
  if (const YamlNode* n = top.Find("name")) {
    const char* kAllowed = "letters, digits, '_', '-', '.' (it names the output folder)";
    s.name = internal::ReadString(*n, "name", kAllowed);
    if (s.name.find_first_not_of(kNameChars) != std::string::npos || s.name == "." || s.name == "..")
      internal::Fail(*n, "name", "\"" + s.name + "\" is not a usable name", kAllowed);
  }
  if (const YamlNode* n = top.Find("seed")) s.probe.seed = internal::ReadUint64(*n, "seed");

  const YamlNode& world_node = top.Require("world", "a map with type, shape, reach, mujoco");
  s.world = ReadWorld(world_node, "world", folder);
  const YamlNode& omega_node = top.Require("omega", "ball: {center, radius} or box: {min, max}");
  s.probe.omega = ReadOmega(omega_node, "omega");
  const Omega& omega = s.probe.omega;

  s.probe.standoff = kDefaultStandoffFraction * CircumRadiusOf(omega);
  if (const YamlNode* n = top.Find("standoff")) s.probe.standoff = internal::ReadPositive(*n, "standoff");

  std::vector<const YamlNode*> point_nodes;
  {
    const std::string allowed = "a sequence of at least one {name, point}, one per component, inside omega";
    const YamlNode& list = top.Require("interior_points", allowed);
    const auto& items = internal::ReadSequence(list, "interior_points", allowed);
    if (items.empty()) internal::Fail(list, "interior_points", "empty", allowed);
    std::map<std::string, std::string> seen;
    for (size_t i = 0; i < items.size(); ++i) {
      const std::string ipath = IndexPath("interior_points", i);
      MapReader m(items[i], ipath, {"name", "point"});
      InteriorPoint p;
      const YamlNode& name = m.Require("name", "a unique name");
      p.name = internal::ReadString(name, m.Child("name"), "a unique name");
      if (auto [it, fresh] = seen.emplace(p.name, name.where); !fresh)
        internal::Fail(name, m.Child("name"), "duplicate name '" + p.name + "' (first at " + it->second + ")",
                       "unique names");
      const YamlNode& point = m.Require("point", "[x, y, z] inside omega [m]");
      p.point = internal::ReadVec3(point, m.Child("point"));
      if (!StrictlyInside(omega, p.point))
        internal::Fail(point, m.Child("point"), "lies outside omega (" + DescribeOmega(omega) + ")",
                       "a point in the interior of omega");
      s.probe.interior_points.push_back(std::move(p));
      point_nodes.push_back(&point);
    }
  }
  if (s.world.has_shape) CheckObjectInOmega(s, omega_node, point_nodes);
  std::vector<double> object_depth;  // MuJoCo objects' least depth in omega (the head's check below)
  if (s.world.type == WorldSpec::Type::kMujoco) {
    object_depth = CheckMujocoObjectsInOmega(s, world_node);
    if (!s.world.has_shape) CheckMujocoInteriorPoints(s, point_nodes);
  }

  s.probe.epsilon = internal::ReadPositive(top.Require("epsilon", "a number > 0 [m]"), "epsilon");
  const YamlNode& eps_s = top.Require("epsilon_s", "a number > 0 [m], at most world.reach when that is given");
  s.probe.epsilon_s = internal::ReadPositive(eps_s, "epsilon_s");
  if (s.world.reach > 0.0 && s.probe.epsilon_s > s.world.reach)
    internal::Fail(eps_s, "epsilon_s",
                   FormatDouble(s.probe.epsilon_s) + " exceeds world.reach = " + FormatDouble(s.world.reach) +
                       " (epsilon_s is a lower bound on the reach, assumption A3)",
                   "0 < epsilon_s <= world.reach");
  if (const YamlNode* n = top.Find("manifold")) s.probe.manifold = internal::ReadBool(*n, "manifold");

  if (const YamlNode* n = top.Find("device")) {
    MapReader m(*n, "device", {"max_range", "head_radius"});
    if (const YamlNode* v = m.Find("max_range")) {
      s.device.max_range = internal::ReadNonNegative(*v, m.Child("max_range"));
      // The prober needs rays across the standoff shell (the device is built with this range).
      const double needed = 2.0 * s.probe.omega.Inflated(s.probe.standoff).CircumRadius();
      if (s.device.max_range > 0.0 && s.device.max_range < needed)
        internal::Fail(*v, m.Child("max_range"),
                       FormatDouble(s.device.max_range) + " m is shorter than the standoff shell's diameter " +
                           FormatDouble(needed) + " m: rays across omega could not be answered",
                       "0 (that diameter) or >= " + FormatDouble(needed));
    }
    if (const YamlNode* v = m.Find("head_radius"))
      s.device.head_radius = internal::ReadNonNegative(*v, m.Child("head_radius"));
  }
  if (s.world.type == WorldSpec::Type::kMujoco) {
    const YamlNode* device = top.Find("device");
    const YamlNode* head = device != nullptr ? device->Find("head_radius") : nullptr;
    if (!(s.device.head_radius > 0.0)) {
      const std::string problem = "must be > 0 [m] in a MuJoCo world (the head is a sphere that collides)";
      const char* allowed = "a radius > 0, e.g. 0.001";
      if (head != nullptr) internal::Fail(*head, "device.head_radius", problem, allowed);
      throw ScenarioError(s.path, "device.head_radius", problem + " (not given)", allowed);
    }
    // The head starts and travels on the standoff shell: an object nearer to omega's boundary than the head
    // radius less the standoff touches it there (a device fault at the run's first pose).
    for (size_t i = 0; i < object_depth.size(); ++i) {
      if (!(object_depth[i] + s.probe.standoff <= s.device.head_radius)) continue;
      char within[32];
      std::snprintf(within, sizeof within, "%.3g", std::max(0.0, object_depth[i]));
      const std::string problem =
          FormatDouble(s.device.head_radius) + " m reaches object '" + s.world.mujoco.objects[i].name +
          "' from the standoff shell: it comes within " + within + " m of omega's boundary and the standoff is " +
          FormatDouble(s.probe.standoff) + " m";
      const std::string allowed = "a radius below the standoff plus each object's distance to omega's boundary";
      if (head != nullptr) internal::Fail(*head, "device.head_radius", problem, allowed);
      throw ScenarioError(s.path, "device.head_radius", problem, allowed);
    }
    CheckMujocoSteps(s, world_node);
  }
  if (const YamlNode* n = top.Find("budgets")) {
    MapReader m(*n, "budgets", {"max_samples", "max_probes", "max_displacement", "max_wall_time_s"});
    Budgets& b = s.probe.budgets;
    if (const YamlNode* v = m.Find("max_samples")) {
      b.max_samples = internal::ReadNonNegativeInt(*v, m.Child("max_samples"));
      if (b.max_samples > 0 && b.max_samples < kInitialSamples)
        internal::Fail(*v, m.Child("max_samples"), std::to_string(b.max_samples) + " is below the initial construction's 4 samples",
                       "0 (unlimited) or an integer >= 4");
    }
    if (const YamlNode* v = m.Find("max_probes")) b.max_probes = internal::ReadNonNegativeInt(*v, m.Child("max_probes"));
    if (const YamlNode* v = m.Find("max_displacement"))
      b.max_displacement = internal::ReadNonNegative(*v, m.Child("max_displacement"));
    if (const YamlNode* v = m.Find("max_wall_time_s"))
      b.max_wall_time_s = internal::ReadNonNegative(*v, m.Child("max_wall_time_s"));
  }
  if (const YamlNode* n = top.Find("strategy")) {
    MapReader m(*n, "strategy", StrategyKeys());
    if (const YamlNode* v = m.Find("reuse_lines")) s.probe.reuse_lines = internal::ReadBool(*v, m.Child("reuse_lines"));
    if (const YamlNode* v = m.Find("order"))
      s.probe.order = internal::ReadEnum(*v, m.Child("order"), {"largest_first", "nearest_within_factor"}) == 0
                          ? RefineOrder::kLargestFirst
                          : RefineOrder::kNearestWithinFactor;
    if (const YamlNode* v = m.Find("planner"))
      s.probe.planner = internal::ReadEnum(*v, m.Child("planner"), {"paper", "shortest_known_free"}) == 0
                            ? Planner::kPaper
                            : Planner::kShortestKnownFree;
    if (const YamlNode* v = m.Find("order_factor")) {
      const char* kAllowed = "a number >= 1";
      s.probe.order_factor = internal::ReadNumber(*v, m.Child("order_factor"), kAllowed);
      if (!(s.probe.order_factor >= 1.0)) internal::Fail(*v, m.Child("order_factor"), v->scalar + " is out of range", kAllowed);
    }
    if (const YamlNode* v = m.Find("cast_from")) {
      s.probe.cast_from =
          internal::ReadEnum(*v, m.Child("cast_from"), {"vertex", "line"}) == 0 ? CastFrom::kVertex : CastFrom::kLine;
      if (s.probe.cast_from == CastFrom::kLine && s.probe.planner != Planner::kShortestKnownFree)
        internal::Fail(*v, m.Child("cast_from"), "line needs strategy.planner: shortest_known_free",
                       "vertex, or line with planner shortest_known_free");
    }
    if (const YamlNode* v = m.Find("update_order"))
      s.probe.update_order = internal::ReadEnum(*v, m.Child("update_order"), {"creation", "nearest"}) == 0
                                 ? UpdateOrder::kCreation
                                 : UpdateOrder::kNearestFirst;
    if (const YamlNode* v = m.Find("ray_cost")) {
      const char* kAllowed = "a number >= 0 (epsilons of motion one extra ray is worth, with cast_from: line)";
      s.probe.ray_cost = internal::ReadNumber(*v, m.Child("ray_cost"), kAllowed);
      if (!(s.probe.ray_cost >= 0.0) || !std::isfinite(s.probe.ray_cost))
        internal::Fail(*v, m.Child("ray_cost"), v->scalar + " is out of range", kAllowed);
    }
    if (const YamlNode* v = m.Find("defer_beyond")) {
      const char* kAllowed = "a number >= 0 (epsilons; 0: off), > 0 only with planner shortest_known_free";
      s.probe.defer_beyond = internal::ReadNumber(*v, m.Child("defer_beyond"), kAllowed);
      if (!(s.probe.defer_beyond >= 0.0) || !std::isfinite(s.probe.defer_beyond))
        internal::Fail(*v, m.Child("defer_beyond"), v->scalar + " is out of range", kAllowed);
      if (s.probe.defer_beyond > 0.0 && s.probe.planner != Planner::kShortestKnownFree)
        internal::Fail(*v, m.Child("defer_beyond"), "> 0 needs strategy.planner: shortest_known_free", kAllowed);
    }
    if (const YamlNode* v = m.Find("serve_candidates")) {
      const std::string allowed = "an integer from 1 to " + std::to_string(kMaxServeCandidates) +
                                  " (set-aside sides compared by their hop, with cast_from: line)";
      const double x = internal::ReadNumber(*v, m.Child("serve_candidates"), allowed);
      if (!(x >= 1.0 && x <= kMaxServeCandidates) || x != std::floor(x))
        internal::Fail(*v, m.Child("serve_candidates"), v->scalar + " is out of range", allowed);
      s.probe.serve_candidates = static_cast<int>(x);
    }
  }
  s.output_dir = (fs::current_path() / "runs" / s.name).lexically_normal().string();
  if (const YamlNode* n = top.Find("output")) {
    MapReader m(*n, "output", {"dir"});
    if (const YamlNode* v = m.Find("dir"))
      s.output_dir = ResolvePath(folder, internal::ReadString(*v, m.Child("dir"), "a folder, relative to the scenario's folder"));
  }
  return s;
}

}  // namespace

const std::vector<std::string>& StrategyKeys() {
  static const std::vector<std::string> keys = {"order",    "planner",      "order_factor", "cast_from",
                                                "reuse_lines", "ray_cost", "defer_beyond", "update_order",
                                                "serve_candidates"};
  return keys;
}

Scenario LoadScenario(const std::string& path, const std::vector<std::string>& overrides) {
  const std::string text = internal::ReadTextFile(path);
  YamlNode root = internal::ParseYaml(text, path);
  if (root.kind == YamlNode::Kind::kNull)
    throw ScenarioError(path + ":1:1", "", "the scenario is empty",
                        "a map with at least world, omega, interior_points, epsilon, epsilon_s");
  if (root.kind != YamlNode::Kind::kMap)
    throw ScenarioError(root.where, "", "expected a map at the top level, got " + root.Describe(),
                        "a map with keys " + Join(kTopKeys));
  for (const auto& o : overrides) ApplyOverride(&root, o);
  Scenario s = Interpret(root, path);
  const Json resolved = ResolvedJson(s);
  s.resolved_json = resolved.dump(2);
  YAML::Emitter out;
  EmitYaml(out, resolved);
  s.resolved_yaml = std::string(out.c_str()) + "\n";
  return s;
}

}  // namespace shapeprobe::sim
