// The probe device of the MuJoCo world (issue 5): the gantry of mujoco_world.h executing the core's moves
// and casts, kinematic mode.
//
// Move: the laser origin follows the polyline in poses at most `step` apart (default half the head radius),
// with mj_kinematics + mj_collision at each pose; the first head-object contact stops the move with a
// fault and the device stays at that pose. The head's margin turns near-contacts into gap readings: the
// minimum clearance (capped at the clearance range; measured to the collision pieces, which enclose the
// surface, so it never overestimates).
// Cast: pan and tilt point the laser along the requested direction (the axes meet at the laser origin, so
// the origin does not move: checked), the rangefinder is read, and the answer comes from a ray masked to
// object geoms. The rangefinder cannot be masked (it sees the gantry's own links); a reading that met the
// robot or any non-object first is never the answer: it is counted (`self_occlusions`, `foreign_hits`)
// and the object ray answers. Every hit is checked against ground truth (the analytic shape when the
// object came from one: |f| / |grad f| at the hit; otherwise an exact double-precision ray against the
// file's triangles).
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/probe_device.h"
#include "sim/implicit_shape.h"
#include "sim/mujoco/dynamic_executor.h"
#include "sim/mujoco/mujoco_world.h"
#include "sim/scenario.h"

namespace shapeprobe::sim {

struct MujocoDeviceOptions {
  double max_range = 1.0;  ///< [m], > 0
  double step = 0.0;       ///< kinematic pose step [m]; 0: half the head radius; at most half the head radius
  /// Kinematic mode: the head's proximity guard [m]. A move stops, free, at the last pose before one whose
  /// exact gap to an object is below the guard, and reports MoveReport::blocked (the prober turns back).
  /// 0: no guard (such a move runs on to the first contact, a device fault). Must be >= the step, so that
  /// no pose between two checks can touch; at most the clearance range, where gaps are measured.
  double guard = 0.0;
  /// Dynamic mode (issue 6, sim/mujoco/dynamic_executor.h): moves and casts tracked in MuJoCo's dynamics;
  /// the world needs SceneSpec::actuators. Metrics add robot time (mujoco.robot_time_s) and tracking.
  bool dynamic = false;
  DynamicOptions dynamic_options;
  /// @throws std::invalid_argument naming the field and its allowed range.
  void Validate(double head_radius) const;
};

/// What the device has done since construction. Lengths [m], times [s].
struct MujocoDeviceStats {
  int64_t moves = 0;              ///< Move() calls
  int64_t poses = 0;              ///< kinematic poses checked for contact
  double motion_length = 0.0;     ///< executed path length of the laser origin [m]
  int64_t contacts = 0;           ///< poses where the head touched or penetrated an object (each stops a move)
  int64_t guarded_stops = 0;      ///< kinematic moves the guard stopped before any contact
  int64_t piece_only_contacts = 0;  ///< free poses where a collision piece (not the surface) touched the head
  /// Smallest head-object gap of the executed motion [m] (a pose the guard rejects is not executed).
  double min_clearance = std::numeric_limits<double>::infinity();
  double clearance_range = 0.0;   ///< gaps above this are not measured: min_clearance <= clearance_range [m]
  int64_t casts = 0;              ///< rays cast
  int64_t hits = 0;               ///< casts that hit an object within max range
  int64_t self_occlusions = 0;    ///< casts whose beam met the gantry itself first (rangefinder ignored)
  int64_t foreign_hits = 0;       ///< casts whose beam met a non-object, non-robot geom first
  int64_t verified_hits = 0;      ///< hits checked against ground truth
  double max_hit_disagreement = 0.0;  ///< largest hit error against ground truth [m]
  int64_t truth_mismatches = 0;   ///< casts where MuJoCo and the exact mesh ray disagree on hit / miss
  int collision_pieces = 0;       ///< convex collision pieces of the mesh objects
  double collision_tolerance = 0.0;  ///< their largest slab width [m]
  double move_time_s = 0.0;       ///< wall time in moves (kinematics + collision) [s]
  double cast_time_s = 0.0;       ///< wall time in casts (orientation, rangefinder, object ray) [s]
  double verify_time_s = 0.0;     ///< wall time of the ground-truth checks [s]
  double build_time_s = 0.0;      ///< wall time to build the scene (meshes, decomposition, compile) [s]
};

class MujocoDevice : public ProbeDevice {
 public:
  /// A ground-truth checker per object of `world` (same order); objects without one are not checked.
  struct Truth;
  MujocoDevice(MujocoWorld world, std::vector<std::shared_ptr<const Truth>> truths,
               const MujocoDeviceOptions& options);
  ~MujocoDevice() override;

  const MujocoDeviceStats& stats() const { return stats_; }
  /// The stats as "mujoco.<name>" -> value pairs for metrics.json (stable names).
  std::vector<std::pair<std::string, double>> Metrics() const;
  MujocoWorld& world() { return world_; }
  const MujocoDeviceOptions& options() const { return options_; }
  double step() const { return step_; }
  /// The dynamic-mode executor; null in kinematic mode.
  const DynamicExecutor* dynamic() const { return dynamic_.get(); }

  /// Ground truth for an implicit shape: disagreement = |f| / |grad f| at the hit, f evaluated at p - offset.
  static std::shared_ptr<const Truth> ImplicitTruth(std::shared_ptr<const ImplicitShape> shape,
                                                    const Vec3& offset);
  /// Ground truth for a primitive (exact closed forms).
  static std::shared_ptr<const Truth> PrimitiveTruth(const SceneObject& object);
  /// Ground truth for a triangle mesh in the world frame: exact ray, disagreement = |t_mujoco - t_exact|.
  static std::shared_ptr<const Truth> MeshTruth(TriMesh world_mesh);

  /// Set when the scene was built (MakeMujocoDevice fills it in).
  void set_build_time(double seconds) { stats_.build_time_s = seconds; }

 protected:
  void DoReset(const Vec3& start) override;
  MoveReport DoMove(const Polyline& path, Vec3* reached) override;
  RayHit DoCast(const Vec3& origin, const Vec3& dir) override;
  double DoMaxRange() const override { return options_.max_range; }
  double DoHeadRadius() const override { return world_.layout().head_radius; }
  std::vector<std::pair<std::string, double>> DoReport() const override { return Metrics(); }

 private:
  /// Poses the head at `p`, collides; returns the contact summary and records clearance.
  ContactSummary PoseAndCollide(const Vec3& p);
  MoveReport DynamicMove(const Polyline& path, Vec3* reached);
  /// Dynamic mode's guard look-ahead: sweeps `path` kinematically (conservative advancement, as a kinematic
  /// move) and returns the last pose outside the guard when one further would enter it (*why says where);
  /// nullopt when the whole path keeps the guard. Leaves the physical state as it found it.
  std::optional<Vec3> GuardStop(const Polyline& path, std::string* why);
  void Verify(const Vec3& origin, const Vec3& dir, const LaserReading& reading);

  MujocoWorld world_;
  std::vector<std::shared_ptr<const Truth>> truths_;
  MujocoDeviceOptions options_;
  double step_ = 0.0;
  std::string pending_fault_;  // set by Reset at a pose in contact (or a failed dynamic cast); reported by the next Move
  std::unique_ptr<DynamicExecutor> dynamic_;
  MujocoDeviceStats stats_;
};

/// Builds the MuJoCo world of `scenario` (world.type must be mujoco) and its device: primitives as MuJoCo
/// geoms, OBJ and binary STL meshes by path, OFF / PLY / ASCII STL converted to binary STL in memory,
/// `tessellate` objects meshed with the CGAL surface mesher at their resolution. Ground truth: the object's
/// own shape (tessellate), else world.shape when given, else the primitive or the file's triangles.
/// The returned device is a MujocoDevice (dynamic_cast to read stats() / Metrics()).
/// @throws std::invalid_argument on scenario values the MuJoCo world cannot use (naming the field);
///         MujocoError / MeshIoError naming the file that failed to load.
std::unique_ptr<ProbeDevice> MakeMujocoDevice(const Scenario& scenario);

/// The version of the MuJoCo library loaded at run time, "major.minor.patch" (e.g. "2.2.2").
std::string MujocoVersion();

}  // namespace shapeprobe::sim
