#include "core/probe_device.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace shapeprobe {

void ProbeDevice::Reset(const Vec3& start) {
  DoReset(start);
  position_ = start;
}

MoveReport ProbeDevice::Move(const Polyline& path) {
  constexpr double kStartTolerance = 1e-9;  // [m]
  if (path.empty()) throw std::invalid_argument("ProbeDevice::Move: empty path");
  if ((path.front() - position_).norm() > kStartTolerance * (1.0 + position_.norm())) {
    std::ostringstream msg;
    msg << "ProbeDevice::Move: path starts at (" << path.front().transpose() << ") but the device is at ("
        << position_.transpose() << ")";
    throw std::invalid_argument(msg.str());
  }
  Vec3 reached = path.back();
  MoveReport report = DoMove(path, &reached);
  position_ = reached;
  return report;
}

RayHit ProbeDevice::Cast(const Vec3& dir) {
  constexpr double kUnitTolerance = 1e-9;
  if (std::abs(dir.norm() - 1.0) > kUnitTolerance) {
    std::ostringstream msg;
    msg << "ProbeDevice::Cast: direction (" << dir.transpose() << ") is not unit (norm " << dir.norm() << ")";
    throw std::invalid_argument(msg.str());
  }
  return DoCast(position_, dir);
}

}  // namespace shapeprobe
