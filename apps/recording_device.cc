#include "apps/recording_device.h"

#include <algorithm>
#include <limits>

namespace shapeprobe::apps {

namespace {

// Distance from p to segment [a, b] [m].
double SegmentDistance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

}  // namespace

MoveReport RecordingDevice::DoMove(const Polyline& path, Vec3* reached) {
  const MoveReport report = inner_.Move(path);
  *reached = inner_.position();
  TrajectoryEvent e;
  e.kind = TrajectoryEvent::Kind::kMove;
  e.motion = TrajectoryEvent::Motion::kPositioning;
  if (report.ok) {
    e.path = path;
  } else {
    // Keep the vertices before the segment nearest to the stop point, then the stop point.
    size_t best = 0;
    double best_distance = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i + 1 < path.size(); ++i) {
      const double d = SegmentDistance(*reached, path[i], path[i + 1]);
      if (d < best_distance) {
        best_distance = d;
        best = i;
      }
    }
    e.path.assign(path.begin(), path.begin() + static_cast<std::ptrdiff_t>(best + 1));
    e.path.push_back(*reached);
  }
  events_.push_back(std::move(e));
  return report;
}

RayHit RecordingDevice::DoCast(const Vec3& origin, const Vec3& dir) {
  const RayHit hit = inner_.Cast(dir);
  TrajectoryEvent e;
  e.kind = TrajectoryEvent::Kind::kProbe;
  e.origin = origin;
  e.dir = dir;
  e.result = hit;
  events_.push_back(e);
  return hit;
}

Costs RecordingDevice::RecordedCosts() const {
  Costs c;
  for (const TrajectoryEvent& e : events_) {
    if (e.kind == TrajectoryEvent::Kind::kProbe) ++c.probes;
    if (e.kind == TrajectoryEvent::Kind::kMove) c.displacement_total += PathLength(e.path);
  }
  return c;
}

}  // namespace shapeprobe::apps
