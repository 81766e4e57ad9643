// The MuJoCo scene: a laser gantry (x/y rails, z column, pan and tilt about the laser origin) around static
// objects, generated as MJCF in code (models/README.md documents the layout; models/gantry_unit_ball.xml is
// one generated instance to open in mujoco-simulate). MujocoWorld owns the compiled scene and answers
// pose, contact and ray questions; MujocoDevice (mujoco_device.h) turns them into a ProbeDevice.
//
// Geom roles and filters (shared/notes/mujoco-2.2.2.md, "Collisions", "Rays and the rangefinder"):
//   group 1  objects: primitives, and the real triangle meshes that rays hit   contype 0, conaffinity 2 (prims)
//   group 2  the head sphere around the laser origin                           contype 2, conaffinity 0
//   group 3  robot links (rails, bridge, carriage, column, yoke)               contype 0, conaffinity 0
//   group 4  collision pieces of mesh objects (alpha 0: invisible to rays)     contype 0, conaffinity 2
// So the head collides with objects and only with objects; a ray masked to group 1 sees objects only.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/mesh.h"
#include "sim/mujoco/convex_decomposition.h"
#include "sim/mujoco/mujoco_model.h"

namespace shapeprobe::sim {

/// What the gantry must reach: the standoff shell around Omega, plus a margin.
struct GantrySpec {
  Omega omega;
  double standoff = 0.1;          ///< [m], > 0
  double head_radius = 0.01;      ///< radius of the head sphere [m], > 0
  double workspace_margin = 0.0;  ///< [m]; 0: 5% of (Omega's circumradius + standoff)
  double clearance_range = 0.0;   ///< gaps below it are measured [m]; 0: sixteen head radii
  /// @throws std::invalid_argument naming the field and its allowed range.
  void Validate() const;
};

/// The gantry's dimensions as generated. Joint values x, y, z = laser origin - omega.center.
struct GantryLayout {
  Vec3 center = Vec3::Zero();       ///< laser origin at zero joint values [m]
  Vec3 workspace_lo = Vec3::Zero(); ///< reachable box of the laser origin [m]
  Vec3 workspace_hi = Vec3::Zero();
  double rail_half_width = 0.0;     ///< [m]
  double rail_height = 0.0;         ///< z of the x rails and the bridge [m]
  double head_radius = 0.0;         ///< [m]
  double clearance_range = 0.0;     ///< [m]
};

/// Computes the layout (resolving the 0 defaults of `spec`).
GantryLayout MakeGantryLayout(const GantrySpec& spec);

/// One object of the scene, resolved: primitive sizes checked, mesh files readable by MuJoCo.
struct SceneObject {
  enum class Kind { kSphere, kEllipsoid, kCapsule, kMesh };
  std::string name;
  Kind kind = Kind::kSphere;
  std::vector<double> size;  ///< MuJoCo geom size [m]: sphere {r}, ellipsoid {a,b,c}, capsule {r, half length}
  Vec3 pos = Vec3::Zero();   ///< [m]
  std::string mesh_file;     ///< kMesh: absolute path of an OBJ or binary STL, or a SceneSpec::files name
  double scale = 1.0;        ///< kMesh: uniform scale of the file's vertices
  std::string source;        ///< names the object for messages ("scenario.yaml: object 'mug' (file ...)")
};

struct SceneSpec {
  std::string name = "scene";          ///< for messages (the scenario file)
  GantrySpec gantry;
  std::vector<SceneObject> objects;    ///< at least one
  std::vector<MemoryFile> files;       ///< in-memory meshes (converted OFF/PLY, tessellations)
  /// Flatness of the collision pieces of mesh objects [m]; 0: max(head radius, 0.02 Omega's circumradius).
  /// It only sets how many pieces MuJoCo tests (contact is decided on the exact triangles).
  double decomposition_tolerance = 0.0;
  /// Dynamic mode (issue 6): a motor (gear 1, unlimited) on each gantry joint. Off: the MJCF is unchanged.
  bool actuators = false;
};

/// Role of a geom in the scene.
enum class GeomRole { kObject, kHead, kRobot, kCollisionPiece, kOther };

/// Head-object proximity at the current pose.
/// MuJoCo collides the head with the object geoms: primitives, and for meshes the convex pieces that enclose
/// the surface (so MuJoCo misses no contact, but a piece may touch the head up to its slab width away from
/// the surface). Every object geom within the clearance range is then measured exactly: the distance from
/// the laser origin to the primitive or to the mesh triangles of the piece, minus the head radius. Contact
/// is an exact gap <= 0; every exact contact must also be a MuJoCo contact (checked, always on).
struct ContactSummary {
  int contacts = 0;                 ///< object geoms at exact gap <= 0
  int contact_object = -1;          ///< object index of the first contact, -1 when none
  int mujoco_contacts = 0;          ///< object geoms MuJoCo reports touching the head (>= contacts > 0)
  int near = 0;                     ///< object geoms within the clearance range of the head
  double min_distance = INFINITY;   ///< smallest exact gap [m] (negative: penetration); inf when near == 0
  int object = -1;                  ///< object index of the smallest gap, -1 when near == 0
};

/// One laser reading at the current pose.
struct LaserReading {
  enum class FirstHit { kNothing, kObject, kRobot, kOther };
  double sensor = -1.0;         ///< the rangefinder's value [m], -1: miss
  FirstHit first_hit = FirstHit::kNothing;  ///< what the physical beam meets first (the sensor's target)
  std::string first_hit_geom;   ///< its geom name, "" when nothing
  double object_distance = -1;  ///< distance to the nearest object along the beam [m], -1: none
  int object = -1;              ///< object index hit, -1: none
};

/// The compiled scene. Not copyable.
class MujocoWorld {
 public:
  /// Generates the MJCF, compiles it (twice when there are mesh objects: once to read their triangles as
  /// MuJoCo has them, once with their collision pieces).
  /// @throws MujocoError naming the scene and the file MuJoCo failed on; std::invalid_argument on bad specs.
  explicit MujocoWorld(const SceneSpec& spec);
  MujocoWorld(const MujocoWorld&) = delete;
  MujocoWorld& operator=(const MujocoWorld&) = delete;
  MujocoWorld(MujocoWorld&&) noexcept;
  MujocoWorld& operator=(MujocoWorld&&) noexcept;
  ~MujocoWorld();

  const std::string& mjcf() const { return mjcf_; }
  const GantryLayout& layout() const { return layout_; }
  const std::vector<SceneObject>& objects() const { return objects_; }
  /// World-frame triangles of mesh object i as MuJoCo stores them (float vertices); empty for primitives.
  const TriMesh& object_mesh(int i) const { return object_meshes_.at(i); }
  /// Collision pieces of all mesh objects and their largest slab width [m] (0 without meshes).
  int collision_pieces() const { return collision_pieces_; }
  double collision_tolerance() const { return collision_tolerance_; }

  /// Why `origin` is out of the gantry's reach ("" when reachable): names the joint and its range.
  std::string Unreachable(const Vec3& origin) const;
  /// Sets the x, y, z joints so the laser origin is at `origin` [m]. @pre Unreachable(origin) is empty.
  void SetOrigin(const Vec3& origin);
  /// Sets pan and tilt so the laser points along the unit vector `dir`; pan is kept when dir is vertical.
  void SetDirection(const Vec3& dir);
  /// Forward kinematics of the current joint values (mj_kinematics).
  void UpdateKinematics();
  /// Laser origin and direction after UpdateKinematics() [m].
  Vec3 LaserOrigin() const;
  Vec3 LaserDirection() const;
  /// Contacts of the head with objects at the current kinematics (mj_collision). With many collision pieces
  /// (kSlotMinPieces) MuJoCo collides a second model instead: the same gantry and primitives, and mesh geom
  /// slots that take, copied field by field from this model, the pieces whose bounding spheres come within
  /// reach of the head (MuJoCo 2.2.2 works on every geom of a model on every call: 268 us a pose over the
  /// mug's 3910 pieces). Pieces left out cannot touch the head or its clearance sphere (their bounding
  /// spheres are farther than both radii and margins), so the contacts are the same; every
  /// kSlotCheckPeriod-th call is checked against this model (a difference aborts: an internal error).
  /// @pre UpdateKinematics() (or mj_step1) since the joints last changed: the scene's frames are those of qpos.
  ContactSummary Collide();
  /// Collide() at the current joint values without UpdateKinematics() first: the kinematics it needs are computed
  /// (with slots the slot model's; the scene's only when it collides the scene), the laser origin there is
  /// written to *laser_origin. The scene's frames may be left stale: UpdateKinematics() before reading them
  /// (LaserOrigin, Read). The scene's mj_kinematics was 44 us of a mug pose's ~200.
  ContactSummary PoseCollide(Vec3* laser_origin);
  /// Collide() on this model's every piece (what the slots are checked against).
  ContactSummary CollideWithEveryPiece();
  /// Slot model: its slots (0: none, every call collides this model), how often the slots were filled
  /// again, how often more pieces were in reach than slots (this model collided), and checks made.
  int collision_slots() const;
  int64_t slot_fills() const;
  int64_t slot_overflows() const;
  int64_t slot_checks() const;
  /// Casts the object-only ray and the ray at everything else (robot) at the current kinematics; their
  /// nearest hit is what the rangefinder reads, which is checked against the rangefinder itself every
  /// 32nd read (always-on).
  LaserReading Read();

  GeomRole role(int geom) const { return geom_role_.at(geom); }
  /// Signed distance from p to the surface of the object that geom `geom` belongs to [m]: the primitive,
  /// or for a collision piece the mesh triangles it covers. @pre geom is an object or piece geom.
  double SurfaceDistance(int geom, const Vec3& p) const;
  MujocoModel& model() { return model_; }

 private:
  std::string mjcf_;
  GantryLayout layout_;
  std::vector<SceneObject> objects_;
  std::vector<TriMesh> object_meshes_;
  std::vector<Decomposition> pieces_;  // per object; empty for primitives
  int collision_pieces_ = 0;
  double collision_tolerance_ = 0.0;
  MujocoModel model_;
  std::vector<GeomRole> geom_role_;   // (ngeom)
  std::vector<int> geom_object_;      // (ngeom) object index, -1: none
  std::vector<int> geom_piece_;       // (ngeom) collision piece index within its object, -1: none
  struct Slots;                       // Collide()'s slot model (mujoco_world.cc); null below kSlotMinPieces
  std::unique_ptr<Slots> slots_;
  void BuildSlots(const SceneSpec& spec);
  ContactSummary CollideAt(bool scene_current, Vec3* laser_origin);
  // The contacts in d->contact as this model's geoms (to_full: a geom of d's model -> this model's, -1: none).
  template <typename ToFull>
  ContactSummary Summarize(const mjData_* d, int head, int clearance, const Vec3& centre, ToFull to_full) const;
  std::array<int, 5> qpos_adr_{};     // x, y, z, pan, tilt
  int head_geom_ = -1;       // the head sphere, margin 0: contact
  int clearance_geom_ = -1;  // the same sphere with the clearance margin: candidates for the gap
  int head_body_ = -1;
  int laser_site_ = -1;
  int range_sensor_adr_ = -1;
  int64_t reads_ = 0;
};

/// The MJCF of a scene without collision pieces (what MujocoWorld compiles first), for models/ and tests.
std::string GantryMjcf(const SceneSpec& spec);

}  // namespace shapeprobe::sim
