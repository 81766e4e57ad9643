#include "sim/replay_device.h"

#include <sstream>

namespace shapeprobe::sim {

std::vector<LoggedProbe> ProbeLog(const std::vector<TrajectoryEvent>& trajectory) {
  std::vector<LoggedProbe> log;
  for (const TrajectoryEvent& e : trajectory)
    if (e.kind == TrajectoryEvent::Kind::kProbe) log.push_back({e.origin, e.dir, e.result});
  return log;
}

ReplayDevice::ReplayDevice(std::vector<LoggedProbe> log, double max_range, double head_radius)
    : log_(std::move(log)), max_range_(max_range), head_radius_(head_radius) {}

MoveReport ReplayDevice::DoMove(const Polyline& path, Vec3* reached) {
  *reached = path.back();
  ++moves_;
  return MoveReport{};
}

RayHit ReplayDevice::DoCast(const Vec3& origin, const Vec3& dir) {
  if (!diverged_) {
    if (next_ >= static_cast<int64_t>(log_.size())) {
      diverged_ = true;
      divergence_ = "ray " + std::to_string(next_) + " asked past the end of the log";
    } else if (log_[next_].origin != origin || log_[next_].dir != dir) {
      std::ostringstream msg;
      msg.precision(17);
      msg << "ray " << next_ << " from (" << origin.transpose() << ") along (" << dir.transpose()
          << ") differs from the log's (" << log_[next_].origin.transpose() << ") along ("
          << log_[next_].dir.transpose() << ")";
      diverged_ = true;
      divergence_ = msg.str();
    }
  }
  if (diverged_) return RayHit{};
  return log_[next_++].result;
}

}  // namespace shapeprobe::sim
