#include "sim/replay_device.h"

#include <algorithm>
#include <sstream>

namespace shapeprobe::sim {

namespace {

template <typename Events>
std::vector<LoggedProbe> ProbesOf(const Events& trajectory) {
  std::vector<LoggedProbe> log;
  for (const auto& e : trajectory)
    if (e.kind == TrajectoryEvent::Kind::kProbe) log.push_back({e.origin, e.dir, e.result});
  return log;
}

template <typename Events>
std::vector<Vec3> MoveEndsOf(const Events& trajectory) {
  std::vector<Vec3> ends;
  for (const auto& e : trajectory)
    if (e.kind == TrajectoryEvent::Kind::kMove && !e.path.empty()) ends.push_back(e.path.back());
  return ends;
}

}  // namespace

std::vector<LoggedProbe> ProbeLog(const std::vector<TrajectoryEvent>& trajectory) { return ProbesOf(trajectory); }
std::vector<LoggedProbe> ProbeLog(const EventLog& trajectory) { return ProbesOf(trajectory); }
std::vector<Vec3> MoveEnds(const std::vector<TrajectoryEvent>& trajectory) { return MoveEndsOf(trajectory); }
std::vector<Vec3> MoveEnds(const EventLog& trajectory) { return MoveEndsOf(trajectory); }

ReplayDevice::ReplayDevice(std::vector<LoggedProbe> log, double max_range, double head_radius)
    : log_(std::move(log)), max_range_(max_range), head_radius_(head_radius) {}

MoveReport ReplayDevice::DoMove(const Polyline& path, Vec3* reached) {
  *reached = path.back();
  const int64_t k = moves_++;
  if (diverged_ || k >= static_cast<int64_t>(move_ends_.size()) || move_ends_[k] == path.back()) return MoveReport{};
  // A guarded stop ends on the requested path; an end anywhere else means the re-run asked another move.
  const Vec3& end = move_ends_[k];
  const Polyline prefix = ExecutedPrefix(path, end);
  const Vec3& a = prefix.size() >= 2 ? prefix[prefix.size() - 2] : path.front();
  const size_t segment = prefix.size() >= 2 ? prefix.size() - 2 : 0;
  const Vec3& b = path[std::min(segment + 1, path.size() - 1)];
  const Vec3 ab = b - a;
  const double t = ab.squaredNorm() > 0.0 ? std::clamp((end - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
  if ((a + t * ab - end).norm() > 1e-9 * (1.0 + end.norm())) {
    std::ostringstream msg;
    msg.precision(17);
    msg << "move " << k << " to (" << path.back().transpose() << ") is not the log's (it ended at ("
        << end.transpose() << "))";
    diverged_ = true;
    divergence_ = msg.str();
    return MoveReport{};
  }
  *reached = end;
  return MoveReport{false, "the recorded move stopped here (guard)", true};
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
