// The only view the core has of the world: a point probe that moves along free polylines and casts rays.
// Implementations: sim/analytic_device (exact, implicit surfaces) and sim/mujoco_device (gantry in MuJoCo).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/geometry.h"

namespace shapeprobe {

/// Result of one physical ray. Invariant: when hit, point == origin + distance * dir and
/// 0 <= distance <= max_range.
struct RayHit {
  bool hit = false;       ///< false: nothing within the device's max range
  double distance = 0.0;  ///< [m], valid when hit
  Vec3 point = Vec3::Zero();
};

/// Outcome of a move. A collision or a fault is an expected outcome, not an exception.
struct MoveReport {
  bool ok = true;
  std::string message;  ///< why the move stopped, when !ok
  /// With !ok: the head's proximity guard stopped the move before any contact (the device stands, free,
  /// where it stopped). The prober may then turn back; any other stop is a fault.
  bool blocked = false;
};

/// What a device is: position, motion along free polylines, rays.
/// Public methods check preconditions and delegate to the protected Do*() hooks.
class ProbeDevice {
 public:
  virtual ~ProbeDevice() = default;

  /// Current laser origin [m].
  const Vec3& position() const { return position_; }
  /// Largest distance a ray can report [m].
  double max_range() const { return DoMaxRange(); }
  /// Radius of the moving head around the laser origin [m]; 0 for a point probe.
  double head_radius() const { return DoHeadRadius(); }

  /// Places the device at `start` before a run (no motion is accounted).
  void Reset(const Vec3& start);
  /// Moves along `path`. @pre path.size() >= 1 and path.front() == position() to 1e-9 [m].
  /// On failure the device stays where it stopped (position() tells) and the report says why.
  /// @throws std::invalid_argument when the precondition is violated.
  MoveReport Move(const Polyline& path);
  /// Casts a ray from position() along `dir`. @pre |dir| == 1 to 1e-9.
  /// @throws std::invalid_argument when the precondition is violated.
  RayHit Cast(const Vec3& dir);
  /// What the device measured about itself (contacts, clearance, hit checks) as stable "name" -> value
  /// pairs for the run's metrics; empty for a device that measures nothing.
  std::vector<std::pair<std::string, double>> Report() const { return DoReport(); }

 protected:
  virtual void DoReset(const Vec3& start) {}
  /// Executes the move; returns where the device actually is afterwards via *reached.
  virtual MoveReport DoMove(const Polyline& path, Vec3* reached) = 0;
  virtual RayHit DoCast(const Vec3& origin, const Vec3& dir) = 0;
  virtual double DoMaxRange() const = 0;
  virtual double DoHeadRadius() const { return 0.0; }
  virtual std::vector<std::pair<std::string, double>> DoReport() const { return {}; }

 private:
  Vec3 position_ = Vec3::Zero();
};

}  // namespace shapeprobe
