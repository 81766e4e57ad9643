// A device with no world: it answers every ray from a recorded probe log (the probe events of a run's
// trajectory), in order. Because the core is deterministic, re-running a scenario against it reproduces the
// run exactly (shared/DESIGN.md, "Run directory"): costs and mesh, bitwise.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/prober.h"
#include "sim/event_log.h"

namespace shapeprobe::sim {

/// One recorded ray: origin, unit direction, the answer.
struct LoggedProbe {
  Vec3 origin = Vec3::Zero();
  Vec3 dir = Vec3::Zero();
  RayHit result;
};

/// The probe events of a trajectory, in order.
std::vector<LoggedProbe> ProbeLog(const std::vector<TrajectoryEvent>& trajectory);
std::vector<LoggedProbe> ProbeLog(const EventLog& trajectory);

/// Where each move of a trajectory ended, in order (a move the head's guard stopped ends short of its path).
std::vector<Vec3> MoveEnds(const std::vector<TrajectoryEvent>& trajectory);
std::vector<Vec3> MoveEnds(const EventLog& trajectory);

class ReplayDevice : public ProbeDevice {
 public:
  /// @param max_range [m] the recorded device's range (the core checks it against Omega).
  ReplayDevice(std::vector<LoggedProbe> log, double max_range, double head_radius = 0.0);

  /// Replays guarded stops (MoveReport::blocked) too: move k ends at ends[k] (MoveEnds of the recorded
  /// trajectory); where that is not the requested path's end, the move reports a guarded stop there.
  void SetMoveEnds(std::vector<Vec3> ends) { move_ends_ = std::move(ends); }

  /// Rays answered so far.
  int64_t answered() const { return next_; }
  /// Moves executed so far (each is one move event of the recorded trajectory).
  int64_t moved() const { return moves_; }
  /// Rays in the log.
  int64_t log_size() const { return static_cast<int64_t>(log_.size()); }
  /// True once a ray was asked that the log does not hold (a different origin or direction, or past its
  /// end): the replay diverged and every later answer is a miss.
  bool diverged() const { return diverged_; }
  const std::string& divergence() const { return divergence_; }

 protected:
  MoveReport DoMove(const Polyline& path, Vec3* reached) override;
  RayHit DoCast(const Vec3& origin, const Vec3& dir) override;
  double DoMaxRange() const override { return max_range_; }
  double DoHeadRadius() const override { return head_radius_; }

 private:
  std::vector<LoggedProbe> log_;
  std::vector<Vec3> move_ends_;
  double max_range_;
  double head_radius_;
  int64_t next_ = 0;
  int64_t moves_ = 0;
  bool diverged_ = false;
  std::string divergence_;
};

}  // namespace shapeprobe::sim
