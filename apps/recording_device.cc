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
  ++moves_;
  if (report.ok) {
    displacement_ += PathLength(path);
    return report;
  }
  // The vertices before the segment nearest to the stop point, then the stop point.
  size_t best = 0;
  double best_distance = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i + 1 < path.size(); ++i) {
    const double d = SegmentDistance(*reached, path[i], path[i + 1]);
    if (d < best_distance) {
      best_distance = d;
      best = i;
    }
  }
  Polyline executed(path.begin(), path.begin() + static_cast<std::ptrdiff_t>(best + 1));
  executed.push_back(*reached);
  displacement_ += PathLength(executed);
  return report;
}

RayHit RecordingDevice::DoCast(const Vec3& origin, const Vec3& dir) {
  (void)origin;
  ++casts_;
  return inner_.Cast(dir);
}

Costs RecordingDevice::RecordedCosts() const {
  Costs c;
  c.probes = casts_;
  c.displacement_total = displacement_;
  return c;
}

}  // namespace shapeprobe::apps
