#include "sim/mujoco/mujoco_world.h"

#include "sim/mujoco/exact_distance.h"

#include <mujoco/mujoco.h>

#include <cctype>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iomanip>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <unordered_map>

namespace shapeprobe::sim {
namespace {

constexpr double kDefaultMarginFraction = 0.05;   // workspace margin / (circumradius + standoff)
constexpr double kRailHalfWidthFraction = 0.02;   // rail half width / largest workspace half size
// Clearance range / head radius. A kinematic move advances by the gap measured within this range (less the
// guard) from pose to pose: 4 -> 16 took the MuJoCo scenarios' poses from 79 k / 601 k / 1030 k to 29 k / 143 k /
// 257 k (torus, ellipsoid, two spheres; move time 3.10 / 0.86 / 1.83 s -> 0.90 / 0.21 / 0.47 s), costs unchanged;
// at 32 the torus's 420 pieces make each pose dearer (1.03 s).
constexpr double kDefaultClearanceFactor = 16.0;
constexpr double kDefaultPieceFactor = 1.0;       // decomposition tolerance / head radius
constexpr double kDefaultPieceScale = 0.02;       // decomposition tolerance / Omega's circumradius (lower bound)
constexpr double kReachTolerance = 1e-12;         // [m] slack on joint ranges (round-off of p - center)
constexpr double kSensorAgreement = 1e-12;        // [m] rangefinder vs object ray on the same target
constexpr int kBaseContactCapacity = 1000;        // nconmax beyond the collision pieces
constexpr int kSensorCheckPeriod = 32;            // every this many reads, the rangefinder itself is read
constexpr int kSlotMinPieces = 2 * 1024;          // fewer pieces: Collide() collides the scene itself
// Collide()'s slot model (mujoco_world.h): kSlots piece geoms, used from 2 kSlots pieces on (below, the slot
// model's own per-geom work would eat the gain). Measured on the mug at 0.006 (3910 pieces, 161 926 poses):
// 512 slots overflowed (more pieces in reach, the scene collided) on a quarter of the fills, 1024 never; 1024 slots
// filled again when the head moved a quarter of the clearance range took the moves from 68.5 to 32.2 s (199
// us a pose, against 423; first 20 s of the run: 190 us), a tenth of it 181 us, half of it with 2048 slots 216 us.
constexpr int kSlots = 1024;
constexpr int kSlotCheckPeriod = 1024;            // every this many slot collisions, the scene's is compared

enum Joint { kX = 0, kY, kZ, kPan, kTilt };
constexpr const char* kJointNames[5] = {"x", "y", "z", "pan", "tilt"};

[[noreturn]] void Fail(const std::string& what) {
  std::fprintf(stderr, "shapeprobe internal error (sim/mujoco): %s\n", what.c_str());
  std::abort();
}

std::string XmlEscape(const std::string& s) {
  std::string out;
  for (char ch : s) {
    switch (ch) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out += ch;
    }
  }
  return out;
}

// Geom and asset names: the object's index plus its name restricted to [A-Za-z0-9_-].
std::string ObjectTag(int index, const std::string& name) {
  std::string tag = "obj" + std::to_string(index);
  if (!name.empty()) tag += "_";
  for (char ch : name) tag += (std::isalnum(static_cast<unsigned char>(ch)) || ch == '-') ? ch : '_';
  return tag;
}

std::string V(const Vec3& v) {
  std::ostringstream s;
  s << std::setprecision(17) << v.x() << ' ' << v.y() << ' ' << v.z();
  return s.str();
}

std::string N(double x) {
  std::ostringstream s;
  s << std::setprecision(17) << x;
  return s.str();
}

void ValidateObject(const SceneObject& o, const std::string& scene) {
  auto fail = [&](const std::string& what) {
    throw std::invalid_argument(scene + ": " + (o.source.empty() ? "object '" + o.name + "'" : o.source) +
                                ": " + what);
  };
  size_t expected = 0;
  switch (o.kind) {
    case SceneObject::Kind::kSphere: expected = 1; break;
    case SceneObject::Kind::kEllipsoid: expected = 3; break;
    case SceneObject::Kind::kCapsule: expected = 2; break;
    case SceneObject::Kind::kMesh: expected = 0; break;
  }
  if (o.kind != SceneObject::Kind::kMesh) {
    if (o.size.size() != expected) {
      fail("size needs " + std::to_string(expected) + " values, got " + std::to_string(o.size.size()));
    }
    for (double s : o.size) {
      if (!(s > 0.0) || !std::isfinite(s)) fail("size values must be > 0 [m], got " + N(s));
    }
  } else {
    if (o.mesh_file.empty()) fail("mesh object without a file");
    if (!(o.scale > 0.0) || !std::isfinite(o.scale)) fail("scale must be > 0, got " + N(o.scale));
  }
  if (!o.pos.allFinite()) fail("pos is not finite");
}

// Below 1 mm the head's sphere (and the yoke sized from it) is too light for MuJoCo (at 0.3 mm: "inertia
// must have positive eigenvalues"): the pan and tilt bodies then weigh what a 1 mm water sphere does.
// Larger heads take their inertia from their geoms, as before.
std::string HeadInertial(double r) {
  constexpr double kMinRadius = 1e-3;  // [m]
  if (r >= kMinRadius) return "";
  const double mass = 1000.0 * 4.0 / 3.0 * std::numbers::pi * kMinRadius * kMinRadius * kMinRadius;
  const double inertia = 0.4 * mass * kMinRadius * kMinRadius;
  std::ostringstream x;
  x << std::setprecision(17) << "              <inertial pos=\"0 0 0\" mass=\"" << mass << "\" diaginertia=\""
    << inertia << ' ' << inertia << ' ' << inertia << "\"/>\n";
  return x.str();
}

// The scene's MJCF. `pieces[i]` are the collision pieces of object i (empty for primitives / pass 1). With
// `slots` > 0, MujocoWorld::Collide()'s slot model: no mesh object's visual mesh nor its pieces' geoms, but the
// pieces' meshes and `slots` world geoms slot0.. (class collision_piece) that Collide() points at pieces.
std::string SceneMjcf(const SceneSpec& spec, const GantryLayout& g, const std::vector<Decomposition>& pieces,
                      int slots = 0) {
  int piece_count = 0;
  for (const Decomposition& d : pieces) piece_count += static_cast<int>(d.pieces.size());
  if (slots > 0) piece_count = 2 * slots;  // a piece may touch the head and its clearance sphere
  const Vec3& c = g.center;
  const Vec3& lo = g.workspace_lo;
  const Vec3& hi = g.workspace_hi;
  const double w = g.rail_half_width;
  const double r = g.head_radius;
  const double H = g.rail_height;
  const double yoke_bottom = 1.5 * r;             // above the head sphere
  const double column_bottom = yoke_bottom + 2.0 * r + w;
  const double column_top = H + 2.0 * w - lo.z();  // reaches the carriage at the lowest z
  const double pi = std::numbers::pi;

  std::ostringstream x;
  x << std::setprecision(17);
  x << "<mujoco model=\"shapeprobe_gantry\">\n"
    << "  <!-- Generated by sim/mujoco/mujoco_world.cc (see models/README.md). Laser origin at zero joint values: ("
    << V(c) << "). -->\n"
    << "  <compiler angle=\"radian\"/>\n"
    << "  <option timestep=\"0.002\"/>\n"
    << "  <size nconmax=\"" << kBaseContactCapacity + piece_count << "\"/>\n"
    << "  <visual><global offwidth=\"1920\" offheight=\"1080\"/></visual>\n"
    << "  <default>\n"
    << "    <default class=\"robot\"><geom group=\"3\" contype=\"0\" conaffinity=\"0\" rgba=\"0.55 0.58 0.62 1\"/></default>\n"
    << "    <default class=\"object\"><geom group=\"1\" contype=\"0\" conaffinity=\"2\" rgba=\"0.85 0.65 0.45 1\"/></default>\n"
    << "    <default class=\"object_visual\"><geom type=\"mesh\" group=\"1\" contype=\"0\" conaffinity=\"0\" rgba=\"0.85 0.65 0.45 1\"/></default>\n"
    << "    <default class=\"collision_piece\"><geom type=\"mesh\" group=\"4\" contype=\"0\" conaffinity=\"2\" rgba=\"0.3 0.6 0.9 0\"/></default>\n"
    << "  </default>\n";

  x << "  <asset>\n";
  for (size_t i = 0; i < spec.objects.size(); ++i) {
    const SceneObject& o = spec.objects[i];
    if (o.kind != SceneObject::Kind::kMesh) continue;
    const std::string tag = ObjectTag(static_cast<int>(i), o.name);
    if (slots == 0)
      x << "    <mesh name=\"" << tag << "\" file=\"" << XmlEscape(o.mesh_file) << "\" scale=\"" << o.scale << ' '
        << o.scale << ' ' << o.scale << "\"/>\n";
    if (i < pieces.size()) {
      for (size_t k = 0; k < pieces[i].pieces.size(); ++k) {
        x << "    <mesh name=\"" << tag << "_piece" << k << "\" vertex=\"";
        for (const Vec3& v : pieces[i].pieces[k].vertices) x << V(v) << ' ';
        x << "\"/>\n";
      }
    }
  }
  x << "  </asset>\n";

  x << "  <worldbody>\n"
    << "    <light pos=\"" << V(Vec3(c.x(), c.y(), H + 10 * w)) << "\" dir=\"0 0 -1\" directional=\"true\"/>\n"
    << "    <geom name=\"rail_x_left\" class=\"robot\" type=\"box\" pos=\""
    << V(Vec3(0.5 * (lo.x() + hi.x()), lo.y() - 2 * w, H)) << "\" size=\""
    << V(Vec3(0.5 * (hi.x() - lo.x()) + 2 * w, w, w)) << "\"/>\n"
    << "    <geom name=\"rail_x_right\" class=\"robot\" type=\"box\" pos=\""
    << V(Vec3(0.5 * (lo.x() + hi.x()), hi.y() + 2 * w, H)) << "\" size=\""
    << V(Vec3(0.5 * (hi.x() - lo.x()) + 2 * w, w, w)) << "\"/>\n";

  for (size_t i = 0; i < spec.objects.size(); ++i) {
    const SceneObject& o = spec.objects[i];
    const std::string tag = ObjectTag(static_cast<int>(i), o.name);
    switch (o.kind) {
      case SceneObject::Kind::kSphere:
      case SceneObject::Kind::kEllipsoid:
      case SceneObject::Kind::kCapsule: {
        const char* type = o.kind == SceneObject::Kind::kSphere      ? "sphere"
                           : o.kind == SceneObject::Kind::kEllipsoid ? "ellipsoid"
                                                                     : "capsule";
        x << "    <geom name=\"" << tag << "\" class=\"object\" type=\"" << type << "\" pos=\"" << V(o.pos)
          << "\" size=\"";
        for (double s : o.size) x << s << ' ';
        x << "\"/>\n";
        break;
      }
      case SceneObject::Kind::kMesh:
        if (slots > 0) break;
        x << "    <geom name=\"" << tag << "\" class=\"object_visual\" mesh=\"" << tag << "\" pos=\"" << V(o.pos)
          << "\"/>\n";
        if (i < pieces.size()) {
          // In the world body: MuJoCo 2.2.2's broad phase prunes world geoms one by one, while every pair of
          // static child bodies would be tested geom by geom (measured: 1.3 ms per pose for 2000 pieces in
          // 128 bodies).
          for (size_t k = 0; k < pieces[i].pieces.size(); ++k) {
            x << "    <geom name=\"" << tag << "_piece" << k << "\" class=\"collision_piece\" mesh=\"" << tag
              << "_piece" << k << "\"/>\n";
          }
        }
        break;
    }
  }
  if (slots > 0) {
    std::string first_piece;
    for (size_t i = 0; i < spec.objects.size() && first_piece.empty(); ++i)
      if (i < pieces.size() && !pieces[i].pieces.empty())
        first_piece = ObjectTag(static_cast<int>(i), spec.objects[i].name) + "_piece0";
    for (int k = 0; k < slots; ++k)
      x << "    <geom name=\"slot" << k << "\" class=\"collision_piece\" mesh=\"" << first_piece << "\"/>\n";
  }

  // Every moving body's frame sits at the laser origin at zero joint values: x, y, z = origin - center.
  x << "    <body name=\"gantry_x\" pos=\"" << V(c) << "\">\n"
    << "      <joint name=\"x\" type=\"slide\" axis=\"1 0 0\" limited=\"true\" range=\"" << lo.x() - c.x() << ' '
    << hi.x() - c.x() << "\"/>\n"
    << "      <geom name=\"bridge\" class=\"robot\" type=\"box\" pos=\""
    << V(Vec3(0, 0.5 * (lo.y() + hi.y()) - c.y(), H - c.z())) << "\" size=\""
    << V(Vec3(w, 0.5 * (hi.y() - lo.y()) + 3 * w, w)) << "\"/>\n"
    << "      <body name=\"gantry_y\">\n"
    << "        <joint name=\"y\" type=\"slide\" axis=\"0 1 0\" limited=\"true\" range=\"" << lo.y() - c.y() << ' '
    << hi.y() - c.y() << "\"/>\n"
    << "        <geom name=\"carriage\" class=\"robot\" type=\"box\" pos=\"" << V(Vec3(0, 0, H - c.z() - 2 * w))
    << "\" size=\"" << V(Vec3(2 * w, 2 * w, w)) << "\"/>\n"
    << "        <body name=\"gantry_z\">\n"
    << "          <joint name=\"z\" type=\"slide\" axis=\"0 0 1\" limited=\"true\" range=\"" << lo.z() - c.z()
    << ' ' << hi.z() - c.z() << "\"/>\n"
    << "          <geom name=\"column\" class=\"robot\" type=\"capsule\" size=\"" << 0.75 * w << "\" fromto=\"0 0 "
    << column_bottom << " 0 0 " << column_top << "\"/>\n"
    << "          <body name=\"pan\">\n"
    << "            <joint name=\"pan\" type=\"hinge\" axis=\"0 0 1\" limited=\"true\" range=\"" << -pi << ' ' << pi
    << "\"/>\n"
    << HeadInertial(r)
    << "            <geom name=\"yoke\" class=\"robot\" type=\"capsule\" size=\"" << 0.5 * r << "\" fromto=\"0 0 "
    << yoke_bottom << " 0 0 " << column_bottom << "\"/>\n"
    << "            <body name=\"tilt\">\n"
    << "              <joint name=\"tilt\" type=\"hinge\" axis=\"0 1 0\" limited=\"true\" range=\"" << -pi / 2 << ' '
    << pi / 2 << "\"/>\n"
    << HeadInertial(r)
    << "              <geom name=\"head\" type=\"sphere\" size=\"" << r << "\" group=\"2\" contype=\"2\" "
    << "conaffinity=\"0\" rgba=\"0.9 0.2 0.2 0.6\"/>\n"
    << "              <geom name=\"head_clearance\" type=\"sphere\" size=\"" << r << "\" group=\"2\" "
    << "contype=\"2\" conaffinity=\"0\" density=\"0\" margin=\"" << g.clearance_range << "\" gap=\"" << g.clearance_range
    << "\" rgba=\"0 0 0 0\"/>\n"
    << "              <site name=\"laser\" zaxis=\"1 0 0\" size=\"" << 0.2 * r << "\" rgba=\"1 0 0 1\"/>\n"
    << "            </body>\n"
    << "          </body>\n"
    << "        </body>\n"
    << "      </body>\n"
    << "    </body>\n"
    << "  </worldbody>\n";
  if (spec.actuators) {
    x << "  <actuator>\n";
    for (const char* joint : kJointNames) x << "    <motor name=\"" << joint << "\" joint=\"" << joint << "\"/>\n";
    x << "  </actuator>\n";
  }
  x << "  <sensor><rangefinder name=\"laser_range\" site=\"laser\"/></sensor>\n"
    << "</mujoco>\n";
  return x.str();
}

// Compiles the scene; a MuJoCo error that names one of our geoms or meshes is re-thrown naming the object
// and its file (MuJoCo's message says "Object name = obj3_mug_piece12, ..." but not which file that was).
MujocoModel LoadScene(const std::string& xml, const SceneSpec& spec, const std::string& stage) {
  try {
    return MujocoModel::Load(xml, spec.name + stage, spec.files);
  } catch (const MujocoError& e) {
    const std::string message = e.what();
    for (size_t i = 0; i < spec.objects.size(); ++i) {
      const SceneObject& o = spec.objects[i];
      const std::string tag = ObjectTag(static_cast<int>(i), o.name);
      const size_t at = message.find("name = " + tag);
      if (at == std::string::npos) continue;
      const char next = at + 7 + tag.size() < message.size() ? message[at + 7 + tag.size()] : ',';
      if (next != ',' && next != '_') continue;  // obj1 must not match obj10
      const std::string what = next == '_' ? "a convex collision piece of " : "";
      const std::string source = o.source.empty() ? "object '" + o.name + "'" : o.source;
      throw MujocoError(what + source + (o.mesh_file.empty() ? "" : " (mesh file " + o.mesh_file + ")") +
                        ": " + message);
    }
    throw;
  }
}

}  // namespace

void GantrySpec::Validate() const {
  auto fail = [](const std::string& field, double value, const std::string& allowed) {
    std::ostringstream msg;
    msg << "GantrySpec." << field << " = " << value << " (allowed: " << allowed << ")";
    throw std::invalid_argument(msg.str());
  };
  if (!omega.center.allFinite()) throw std::invalid_argument("GantrySpec.omega.center is not finite");
  if (omega.kind == Omega::Kind::kBall && !(omega.radius > 0.0)) fail("omega.radius", omega.radius, "> 0 [m]");
  if (omega.kind == Omega::Kind::kBox && !(omega.half_extent.minCoeff() > 0.0)) {
    fail("omega.half_extent", omega.half_extent.minCoeff(), "> 0 [m] on every axis");
  }
  if (!(standoff > 0.0) || !std::isfinite(standoff)) fail("standoff", standoff, "> 0 [m]");
  if (!(head_radius > 0.0) || !std::isfinite(head_radius)) fail("head_radius", head_radius, "> 0 [m]");
  if (!(workspace_margin >= 0.0)) fail("workspace_margin", workspace_margin, ">= 0 [m]");
  if (!(clearance_range >= 0.0) || !std::isfinite(clearance_range)) fail("clearance_range", clearance_range, ">= 0 [m], finite");
}

GantryLayout MakeGantryLayout(const GantrySpec& spec) {
  spec.Validate();
  GantryLayout g;
  g.center = spec.omega.center;
  const double circum = spec.omega.CircumRadius();
  const double margin =
      spec.workspace_margin > 0.0 ? spec.workspace_margin : kDefaultMarginFraction * (circum + spec.standoff);
  const Vec3 half = (spec.omega.kind == Omega::Kind::kBall ? Vec3::Constant(spec.omega.radius)
                                                           : spec.omega.half_extent) +
                    Vec3::Constant(spec.standoff + margin);
  g.workspace_lo = g.center - half;
  g.workspace_hi = g.center + half;
  g.rail_half_width = kRailHalfWidthFraction * half.maxCoeff();
  g.head_radius = spec.head_radius;
  g.rail_height = g.workspace_hi.z() + 4.0 * g.rail_half_width + 4.0 * spec.head_radius;
  g.clearance_range = spec.clearance_range > 0.0 ? spec.clearance_range : kDefaultClearanceFactor * spec.head_radius;
  return g;
}

std::string GantryMjcf(const SceneSpec& spec) { return SceneMjcf(spec, MakeGantryLayout(spec.gantry), {}); }


MujocoWorld::MujocoWorld(const SceneSpec& spec) : layout_(MakeGantryLayout(spec.gantry)), objects_(spec.objects) {
  InstallMujocoHandlers();
  if (spec.objects.empty()) throw std::invalid_argument(spec.name + ": the MuJoCo world has no objects");
  bool has_mesh = false;
  for (const SceneObject& o : spec.objects) {
    ValidateObject(o, spec.name);
    has_mesh = has_mesh || o.kind == SceneObject::Kind::kMesh;
  }
  if (!(spec.decomposition_tolerance >= 0.0)) {
    throw std::invalid_argument(spec.name + ": decomposition tolerance must be >= 0 [m], got " +
                                N(spec.decomposition_tolerance));
  }

  mjcf_ = SceneMjcf(spec, layout_, {});
  model_ = LoadScene(mjcf_, spec, "");
  object_meshes_.assign(spec.objects.size(), TriMesh{});
  if (has_mesh) {
    // Pass 1: the mesh triangles exactly as MuJoCo stores them, in the world frame.
    mjModel* m = model_.model();
    mjData* d = model_.data();
    mj_kinematics(m, d);
    for (size_t i = 0; i < spec.objects.size(); ++i) {
      if (spec.objects[i].kind != SceneObject::Kind::kMesh) continue;
      const std::string tag = ObjectTag(static_cast<int>(i), spec.objects[i].name);
      const int geom = mj_name2id(m, mjOBJ_GEOM, tag.c_str());
      const int mesh = m->geom_dataid[geom];
      Eigen::Map<const Eigen::Matrix<mjtNum, 3, 3, Eigen::RowMajor>> rot(d->geom_xmat + 9 * geom);
      Eigen::Map<const Eigen::Matrix<mjtNum, 3, 1>> pos(d->geom_xpos + 3 * geom);
      TriMesh& out = object_meshes_[i];
      const int vadr = m->mesh_vertadr[mesh];
      for (int v = 0; v < m->mesh_vertnum[mesh]; ++v) {
        const float* p = m->mesh_vert + 3 * (vadr + v);
        out.vertices.push_back(pos + rot * Vec3(p[0], p[1], p[2]));
      }
      const int fadr = m->mesh_faceadr[mesh];
      for (int f = 0; f < m->mesh_facenum[mesh]; ++f) {
        const int* t = m->mesh_face + 3 * (fadr + f);
        out.triangles.push_back({t[0], t[1], t[2]});
      }
    }
    // Pass 2: the same scene plus the convex collision pieces of every mesh object.
    DecompositionOptions options;
    options.tolerance = spec.decomposition_tolerance > 0.0
                            ? spec.decomposition_tolerance
                            : std::max(kDefaultPieceFactor * layout_.head_radius,
                                       kDefaultPieceScale * spec.gantry.omega.CircumRadius());
    pieces_.assign(spec.objects.size(), Decomposition{});
    for (size_t i = 0; i < spec.objects.size(); ++i) {
      const SceneObject& o = spec.objects[i];
      if (o.kind != SceneObject::Kind::kMesh) continue;
      try {
        pieces_[i] = DecomposeSurface(object_meshes_[i], options);
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument((o.source.empty() ? "object '" + o.name + "'" : o.source) + " (mesh file " +
                                    o.mesh_file + "): no collision geometry: " + e.what());
      }
      collision_pieces_ += static_cast<int>(pieces_[i].pieces.size());
      collision_tolerance_ = std::max(collision_tolerance_, pieces_[i].max_slab_width);
    }
    mjcf_ = SceneMjcf(spec, layout_, pieces_);
    model_ = LoadScene(mjcf_, spec, " (with collision pieces)");
  }

  mjModel* m = model_.model();
  m->opt.disableflags |= mjDSBL_SENSOR;  // the rangefinder is read on demand in Read()
  // Parent-child filtering is moot here (only the head collides, only with static objects) and costs half
  // of mj_collision on a scene of many pieces (measured: 40 vs 19 us for 420 pieces).
  m->opt.disableflags |= mjDSBL_FILTERPARENT;
  geom_role_.assign(m->ngeom, GeomRole::kOther);
  geom_object_.assign(m->ngeom, -1);
  geom_piece_.assign(m->ngeom, -1);
  for (int geom = 0; geom < m->ngeom; ++geom) {
    const int group = m->geom_group[geom];
    geom_role_[geom] = group == 1   ? GeomRole::kObject
                       : group == 2 ? GeomRole::kHead
                       : group == 3 ? GeomRole::kRobot
                       : group == 4 ? GeomRole::kCollisionPiece
                                    : GeomRole::kOther;
  }
  for (size_t i = 0; i < spec.objects.size(); ++i) {
    const std::string tag = ObjectTag(static_cast<int>(i), spec.objects[i].name);
    for (int geom = 0; geom < m->ngeom; ++geom) {
      const char* name = m->names + m->name_geomadr[geom];
      const std::string_view n(name);
      if (n == tag) geom_object_[geom] = static_cast<int>(i);
      if (n.starts_with(tag + "_piece")) {
        geom_object_[geom] = static_cast<int>(i);
        geom_piece_[geom] = std::stoi(std::string(n.substr(tag.size() + 6)));
      }
    }
  }
  for (int j = 0; j < 5; ++j) {
    const int id = mj_name2id(m, mjOBJ_JOINT, kJointNames[j]);
    if (id < 0) Fail(std::string("gantry joint '") + kJointNames[j] + "' missing from the generated MJCF");
    qpos_adr_[j] = m->jnt_qposadr[id];
  }
  head_geom_ = mj_name2id(m, mjOBJ_GEOM, "head");
  clearance_geom_ = mj_name2id(m, mjOBJ_GEOM, "head_clearance");
  head_body_ = mj_name2id(m, mjOBJ_BODY, "tilt");
  laser_site_ = mj_name2id(m, mjOBJ_SITE, "laser");
  const int sensor = mj_name2id(m, mjOBJ_SENSOR, "laser_range");
  if (head_geom_ < 0 || clearance_geom_ < 0 || head_body_ < 0 || laser_site_ < 0 || sensor < 0) Fail("gantry head elements missing");
  range_sensor_adr_ = m->sensor_adr[sensor];
  mj_kinematics(m, model_.data());
  const char* no_slots = std::getenv("SHAPEPROBE_NO_SLOTS");  // =1: off (measurements)
  if (collision_pieces_ >= kSlotMinPieces && !(no_slots != nullptr && std::string(no_slots) == "1")) BuildSlots(spec);
}

std::string MujocoWorld::Unreachable(const Vec3& origin) const {
  const mjModel* m = model_.model();
  const Vec3 q = origin - layout_.center;
  for (int j = 0; j < 3; ++j) {
    const int id = mj_name2id(m, mjOBJ_JOINT, kJointNames[j]);
    const double lo = m->jnt_range[2 * id], hi = m->jnt_range[2 * id + 1];
    if (!std::isfinite(q[j]) || q[j] < lo - kReachTolerance || q[j] > hi + kReachTolerance) {
      std::ostringstream msg;
      msg << "laser origin (" << origin.transpose() << ") is out of the gantry's reach: joint " << kJointNames[j]
          << " = " << q[j] << " m outside [" << lo << ", " << hi << "] m";
      return msg.str();
    }
  }
  return "";
}

void MujocoWorld::SetOrigin(const Vec3& origin) {
  mjData* d = model_.data();
  const Vec3 q = origin - layout_.center;
  for (int j = 0; j < 3; ++j) d->qpos[qpos_adr_[j]] = q[j];
}

void MujocoWorld::SetDirection(const Vec3& dir) {
  // Laser direction = Rz(pan) Ry(tilt) e_x = (cos(tilt) cos(pan), cos(tilt) sin(pan), -sin(tilt)).
  mjData* d = model_.data();
  const double horizontal = std::hypot(dir.x(), dir.y());
  if (horizontal > 0.0) d->qpos[qpos_adr_[kPan]] = std::atan2(dir.y(), dir.x());
  d->qpos[qpos_adr_[kTilt]] = std::atan2(-dir.z(), horizontal);
}

void MujocoWorld::UpdateKinematics() { mj_kinematics(model_.model(), model_.data()); }

Vec3 MujocoWorld::LaserOrigin() const {
  const mjtNum* p = model_.data()->site_xpos + 3 * laser_site_;
  return Vec3(p[0], p[1], p[2]);
}

Vec3 MujocoWorld::LaserDirection() const {
  const mjtNum* r = model_.data()->site_xmat + 9 * laser_site_;
  return Vec3(r[2], r[5], r[8]);  // third column: the site's +z, the rangefinder's axis
}

double MujocoWorld::SurfaceDistance(int geom, const Vec3& p) const {
  const int object = geom_object_[geom];
  const SceneObject& o = objects_[object];
  switch (o.kind) {
    case SceneObject::Kind::kSphere:
      return (p - o.pos).norm() - o.size[0];
    case SceneObject::Kind::kEllipsoid:
      return PointEllipsoidDistance(p - o.pos, Vec3(o.size[0], o.size[1], o.size[2]));
    case SceneObject::Kind::kCapsule:
      return PointCapsuleDistance(p - o.pos, o.size[0], o.size[1]);
    case SceneObject::Kind::kMesh:
      break;
  }
  const int piece = geom_piece_[geom];
  if (piece < 0) Fail("a mesh object's collision geom " + std::to_string(geom) + " is not a piece");
  const TriMesh& mesh = object_meshes_[object];
  double best = INFINITY;
  for (int t : pieces_[object].pieces[piece].triangles) {
    const auto& tri = mesh.triangles[t];
    best = std::min(best, PointTriangleDistance(p, mesh.vertices[tri[0]], mesh.vertices[tri[1]],
                                                mesh.vertices[tri[2]]));
  }
  return best;
}

// ---- Collide() and its slot model ----------------------------------------------------------------------

struct MujocoWorld::Slots {
  MujocoModel model;
  int first = -1;                  // slot0's geom id in the slot model (the slots are consecutive)
  int head = -1, clearance = -1;   // the head's geoms in the slot model
  int laser = -1;                  // the laser site in the slot model
  std::array<int, 5> qpos_adr{};   // the gantry's joints in the slot model
  std::vector<int> full_of;        // (slot model ngeom) the scene's geom it stands for, -1: none
  // Every collision piece of the scene: geom id, bounding-sphere centre, reach (its bounding radius plus the
  // head's and clearance sphere's with their margins: no contact beyond it), mesh id in the slot model.
  std::vector<int> piece_geom;
  std::vector<Vec3> centre;
  std::vector<double> reach;
  std::vector<int> mesh;
  double max_reach = 0.0;
  double cell = 1.0;                                      // grid of the pieces' centres
  std::unordered_map<int64_t, std::vector<int>> grid;    // cell -> indices into piece_geom
  double slack = 0.0;  // the slots hold every piece in reach of any head centre within `slack` of `at`
  Vec3 at = Vec3::Zero();
  bool filled = false;
  int64_t calls = 0, fills = 0, overflows = 0, checks = 0;

  int64_t Key(int64_t x, int64_t y, int64_t z) const {
    constexpr int64_t off = int64_t{1} << 20, mask = (int64_t{1} << 21) - 1;
    return (((x + off) & mask) << 42) | (((y + off) & mask) << 21) | ((z + off) & mask);
  }
  int64_t Cell(double v) const { return static_cast<int64_t>(std::floor(v / cell)); }
};

namespace {

// Slot geom `slot` of `small` becomes geom `g` of `full`, field by field (its mesh: `mesh` of `small`, the same
// vertices compiled the same way), so MuJoCo collides it as it would g.
void CopyGeom(const mjModel* full, int g, mjModel* small, int slot, int mesh) {
  small->geom_type[slot] = full->geom_type[g];
  small->geom_contype[slot] = full->geom_contype[g];
  small->geom_conaffinity[slot] = full->geom_conaffinity[g];
  small->geom_condim[slot] = full->geom_condim[g];
  small->geom_bodyid[slot] = full->geom_bodyid[g];
  small->geom_dataid[slot] = mesh;
  small->geom_matid[slot] = full->geom_matid[g];
  small->geom_group[slot] = full->geom_group[g];
  small->geom_priority[slot] = full->geom_priority[g];
  small->geom_sameframe[slot] = full->geom_sameframe[g];
  small->geom_solmix[slot] = full->geom_solmix[g];
  std::copy_n(full->geom_solref + mjNREF * g, mjNREF, small->geom_solref + mjNREF * slot);
  std::copy_n(full->geom_solimp + mjNIMP * g, mjNIMP, small->geom_solimp + mjNIMP * slot);
  std::copy_n(full->geom_size + 3 * g, 3, small->geom_size + 3 * slot);
  small->geom_rbound[slot] = full->geom_rbound[g];
  std::copy_n(full->geom_pos + 3 * g, 3, small->geom_pos + 3 * slot);
  std::copy_n(full->geom_quat + 4 * g, 4, small->geom_quat + 4 * slot);
  std::copy_n(full->geom_friction + 3 * g, 3, small->geom_friction + 3 * slot);
  small->geom_margin[slot] = full->geom_margin[g];
  small->geom_gap[slot] = full->geom_gap[g];
  std::copy_n(full->geom_fluid + mjNFLUID * g, mjNFLUID, small->geom_fluid + mjNFLUID * slot);
  std::copy_n(full->geom_rgba + 4 * g, 4, small->geom_rgba + 4 * slot);
}

}  // namespace

void MujocoWorld::BuildSlots(const SceneSpec& spec) {
  mjModel* m = model_.model();
  mjData* d = model_.data();
  auto s = std::make_unique<Slots>();
  s->model = LoadScene(SceneMjcf(spec, layout_, pieces_, kSlots), spec, " (collision slots)");
  mjModel* sm = s->model.model();
  sm->opt.disableflags |= mjDSBL_SENSOR | mjDSBL_FILTERPARENT;  // as the scene's (its parent filter is moot)
  if (m->nuser_geom != sm->nuser_geom) Fail("the collision slot model's geom user data differs from the scene's");
  s->first = mj_name2id(sm, mjOBJ_GEOM, "slot0");
  s->head = mj_name2id(sm, mjOBJ_GEOM, "head");
  s->clearance = mj_name2id(sm, mjOBJ_GEOM, "head_clearance");
  s->laser = mj_name2id(sm, mjOBJ_SITE, "laser");
  if (s->first < 0 || s->head < 0 || s->clearance < 0 || s->laser < 0) Fail("collision slot model: geoms missing");
  for (int k = 0; k < kSlots; ++k)
    if (mj_name2id(sm, mjOBJ_GEOM, ("slot" + std::to_string(k)).c_str()) != s->first + k)
      Fail("collision slot model: the slots are not consecutive geoms");
  for (int j = 0; j < 5; ++j) {
    const int joint = mj_name2id(sm, mjOBJ_JOINT, kJointNames[j]);
    if (joint < 0) Fail(std::string("collision slot model: joint ") + kJointNames[j] + " missing");
    s->qpos_adr[j] = sm->jnt_qposadr[joint];
  }
  // Every other geom of the slot model is the scene's geom of the same name (the gantry, the primitives).
  s->full_of.assign(sm->ngeom, -1);
  for (int g = 0; g < sm->ngeom; ++g) {
    if (g >= s->first && g < s->first + kSlots) continue;
    const char* name = sm->names + sm->name_geomadr[g];
    if (name[0] != '\0') s->full_of[g] = mj_name2id(m, mjOBJ_GEOM, name);
  }
  const double head_reach =
      std::max(m->geom_rbound[head_geom_] + m->geom_margin[head_geom_],
               m->geom_rbound[clearance_geom_] + m->geom_margin[clearance_geom_]);
  mj_kinematics(m, d);
  for (int g = 0; g < m->ngeom; ++g) {
    if (geom_role_[g] != GeomRole::kCollisionPiece) continue;
    const char* mesh_name = m->names + m->name_meshadr[m->geom_dataid[g]];
    const int mesh = mj_name2id(sm, mjOBJ_MESH, mesh_name);
    if (mesh < 0) Fail(std::string("collision slot model: mesh ") + mesh_name + " missing");
    s->piece_geom.push_back(g);
    s->centre.emplace_back(d->geom_xpos[3 * g], d->geom_xpos[3 * g + 1], d->geom_xpos[3 * g + 2]);
    // Rounding of the distances below is far under this 1e-9 relative slack.
    s->reach.push_back((m->geom_rbound[g] + head_reach + m->geom_margin[g]) * (1.0 + 1e-9) + 1e-12);
    s->mesh.push_back(mesh);
    s->max_reach = std::max(s->max_reach, s->reach.back());
  }
  // The slots are filled for a head centre and hold for any centre within `slack` of it: a quarter of the
  // clearance range (a kinematic pose advances by at most the measured gap less the guard).
  s->slack = 0.25 * layout_.clearance_range;
  s->cell = std::max(s->max_reach + s->slack, 1e-6);
  for (size_t i = 0; i < s->centre.size(); ++i) {
    const Vec3& c = s->centre[i];
    s->grid[s->Key(s->Cell(c.x()), s->Cell(c.y()), s->Cell(c.z()))].push_back(static_cast<int>(i));
  }
  slots_ = std::move(s);
}

// Here, where Slots is complete (unique_ptr's deleter needs it).
MujocoWorld::MujocoWorld(MujocoWorld&&) noexcept = default;
MujocoWorld& MujocoWorld::operator=(MujocoWorld&&) noexcept = default;
MujocoWorld::~MujocoWorld() = default;

int MujocoWorld::collision_slots() const { return slots_ ? kSlots : 0; }
int64_t MujocoWorld::slot_fills() const { return slots_ ? slots_->fills : 0; }
int64_t MujocoWorld::slot_overflows() const { return slots_ ? slots_->overflows : 0; }
int64_t MujocoWorld::slot_checks() const { return slots_ ? slots_->checks : 0; }

template <typename ToFull>
ContactSummary MujocoWorld::Summarize(const mjData* d, int head, int clearance, const Vec3& centre,
                                      ToFull to_full) const {
  ContactSummary out;
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& c = d->contact[i];
    const bool is_head = c.geom1 == head || c.geom2 == head;
    const bool is_clearance = c.geom1 == clearance || c.geom2 == clearance;
    if (!is_head && !is_clearance) continue;
    const int other = to_full((c.geom1 == head || c.geom1 == clearance) ? c.geom2 : c.geom1);
    if (other < 0 || geom_object_[other] < 0) {
      Fail("the head collided with geom " + std::to_string(other) + ", which is not an object (filters broken)");
    }
    if (is_head) {
      ++out.mujoco_contacts;
      continue;
    }
    ++out.near;
    const double gap = SurfaceDistance(other, centre) - layout_.head_radius;
    const int object = geom_object_[other];
    // Whatever the order of MuJoCo's contacts (the slot model lists them in its own): the smallest object
    // index among the contacts, and among the smallest gaps.
    if (gap <= 0.0) {
      ++out.contacts;
      if (out.contact_object < 0 || object < out.contact_object) out.contact_object = object;
    }
    if (gap < out.min_distance || (gap == out.min_distance && object < out.object)) {
      out.min_distance = gap;
      out.object = object;
    }
  }
  // MuJoCo's verdict on the enclosing pieces must include every exact contact (the pieces cover the surface).
  if (out.contacts > 0 && out.mujoco_contacts == 0) {
    std::ostringstream msg;
    msg << "exact contact (gap " << out.min_distance << " m) at (" << centre.transpose()
        << ") that MuJoCo's collision pieces missed";
    Fail(msg.str());
  }
  return out;
}

ContactSummary MujocoWorld::CollideWithEveryPiece() {
  mjModel* m = model_.model();
  mjData* d = model_.data();
  mj_collision(m, d);
  return Summarize(d, head_geom_, clearance_geom_, LaserOrigin(), [](int g) { return g; });
}

ContactSummary MujocoWorld::Collide() { return CollideAt(true, nullptr); }

ContactSummary MujocoWorld::PoseCollide(Vec3* laser_origin) { return CollideAt(false, laser_origin); }

ContactSummary MujocoWorld::CollideAt(bool scene_current, Vec3* laser_origin) {
  const auto every_piece = [&]() {
    if (!scene_current) UpdateKinematics();
    scene_current = true;
    if (laser_origin != nullptr) *laser_origin = LaserOrigin();
    return CollideWithEveryPiece();
  };
  if (!slots_) return every_piece();
  Slots& s = *slots_;
  mjModel* sm = s.model.model();
  mjData* sd = s.model.data();
  const mjData* d = model_.data();
  for (int j = 0; j < 5; ++j) sd->qpos[s.qpos_adr[j]] = d->qpos[qpos_adr_[j]];
  mj_kinematics(sm, sd);
  const Vec3 centre(sd->site_xpos[3 * s.laser], sd->site_xpos[3 * s.laser + 1], sd->site_xpos[3 * s.laser + 2]);
  const Vec3 head(sd->geom_xpos[3 * s.head], sd->geom_xpos[3 * s.head + 1], sd->geom_xpos[3 * s.head + 2]);
  if (laser_origin != nullptr) *laser_origin = centre;  // the scene's at these joints (the same gantry)
  if (!s.filled || (head - s.at).norm() > s.slack) {
    // Every piece in reach of a head centre within `slack` of this one, in the scene's geom order.
    std::vector<int> in_reach;
    const int64_t cx = s.Cell(head.x()), cy = s.Cell(head.y()), cz = s.Cell(head.z());
    for (int64_t x = cx - 1; x <= cx + 1; ++x)
      for (int64_t y = cy - 1; y <= cy + 1; ++y)
        for (int64_t z = cz - 1; z <= cz + 1; ++z) {
          const auto it = s.grid.find(s.Key(x, y, z));
          if (it == s.grid.end()) continue;
          for (int i : it->second)
            if ((s.centre[i] - head).norm() <= s.reach[i] + s.slack) in_reach.push_back(i);
        }
    std::sort(in_reach.begin(), in_reach.end());
    if (static_cast<int>(in_reach.size()) > kSlots) {
      ++s.overflows;
      s.filled = false;
      return every_piece();
    }
    const mjModel* m = model_.model();
    for (int k = 0; k < kSlots; ++k) {
      const int slot = s.first + k;
      if (k < static_cast<int>(in_reach.size())) {
        const int i = in_reach[static_cast<size_t>(k)];
        CopyGeom(m, s.piece_geom[i], sm, slot, s.mesh[i]);
        s.full_of[slot] = s.piece_geom[i];
      } else {
        sm->geom_contype[slot] = 0;
        sm->geom_conaffinity[slot] = 0;
        s.full_of[slot] = -1;
      }
    }
    mj_kinematics(sm, sd);  // the slots' frames
    s.at = head;
    s.filled = true;
    ++s.fills;
  }
  mj_collision(sm, sd);
  const ContactSummary out =
      Summarize(sd, s.head, s.clearance, centre, [&s](int g) { return s.full_of[static_cast<size_t>(g)]; });
  if (++s.calls % kSlotCheckPeriod == 0) {
    ++s.checks;
    const Vec3 slot_origin = centre;
    const ContactSummary every = every_piece();
    if (!(LaserOrigin() == slot_origin)) Fail("the collision slot model's laser origin differs from the scene's");
    if (every.contacts != out.contacts || every.contact_object != out.contact_object ||
        every.mujoco_contacts != out.mujoco_contacts || every.near != out.near ||
        !(every.min_distance == out.min_distance) || every.object != out.object) {
      std::ostringstream msg;
      msg << "the collision slots' contacts at (" << centre.transpose() << ") differ from the scene's: near "
          << out.near << " / " << every.near << ", MuJoCo contacts " << out.mujoco_contacts << " / "
          << every.mujoco_contacts << ", smallest gap " << out.min_distance << " / " << every.min_distance;
      Fail(msg.str());
    }
  }
  return out;
}

LaserReading MujocoWorld::Read() {
  mjModel* m = model_.model();
  mjData* d = model_.data();
  LaserReading out;
  const mjtNum* origin = d->site_xpos + 3 * laser_site_;
  const Vec3 dir_v = LaserDirection();
  const mjtNum dir[3] = {dir_v.x(), dir_v.y(), dir_v.z()};
  // Group 1: objects only (their triangle meshes and primitives). Groups 0, 3, 5: everything else the beam
  // can meet (robot links; group 2 is the head's own body, excluded; group 4 pieces are alpha 0).
  const mjtByte objects_only[mjNGROUP] = {0, 1, 0, 0, 0, 0};
  const mjtByte non_objects[mjNGROUP] = {1, 0, 0, 1, 0, 1};
  int geom = -1;
  out.object_distance = mj_ray(m, d, origin, dir, objects_only, 1, head_body_, &geom);
  if (out.object_distance >= 0.0) {
    if (geom < 0 || geom_role_[geom] != GeomRole::kObject || geom_object_[geom] < 0) {
      Fail("the object-only ray returned geom " + std::to_string(geom) + ", which is not an object");
    }
    out.object = geom_object_[geom];
  }
  int other = -1;
  const double other_distance = mj_ray(m, d, origin, dir, non_objects, 1, head_body_, &other);
  const bool other_first = other_distance >= 0.0 && (out.object_distance < 0.0 || other_distance < out.object_distance);
  if (other_first) {
    out.sensor = other_distance;
    out.first_hit = geom_role_[other] == GeomRole::kRobot ? LaserReading::FirstHit::kRobot
                                                          : LaserReading::FirstHit::kOther;
    out.first_hit_geom = m->names + m->name_geomadr[other];
  } else {
    out.sensor = out.object_distance;
    out.first_hit = out.object_distance < 0.0 ? LaserReading::FirstHit::kNothing : LaserReading::FirstHit::kObject;
    if (geom >= 0) out.first_hit_geom = m->names + m->name_geomadr[geom];
  }
  // The rangefinder itself must read exactly what the two rays say the beam meets first (checked
  // periodically: it costs one more unmasked ray through every mesh).
  if (reads_++ % kSensorCheckPeriod == 0) {
    m->opt.disableflags &= ~mjDSBL_SENSOR;
    mj_sensorPos(m, d);
    m->opt.disableflags |= mjDSBL_SENSOR;
    const double sensor = d->sensordata[range_sensor_adr_];
    const bool agree = (sensor < 0.0 && out.sensor < 0.0) ||
                       (sensor >= 0.0 && std::abs(sensor - out.sensor) <= kSensorAgreement * (1.0 + sensor));
    if (!agree) {
      std::ostringstream msg;
      msg << "rangefinder read " << sensor << " m but the object / non-object rays give " << out.sensor << " m";
      Fail(msg.str());
    }
  }
  return out;
}

}  // namespace shapeprobe::sim
