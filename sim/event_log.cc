#include "sim/event_log.h"

#include <algorithm>
#include <limits>
#include <stdexcept>

namespace shapeprobe::sim {

TrajectoryEvent EventView::ToEvent() const {
  TrajectoryEvent e;
  e.kind = kind;
  e.motion = motion;
  e.path.assign(path.begin(), path.end());
  e.origin = origin;
  e.dir = dir;
  e.result = result;
  e.radius = radius;
  return e;
}

void EventLog::push_back(const TrajectoryEvent& e) {
  const Vec3* points = nullptr;
  size_t n = 0;
  Vec3 probe[3];
  double value = 0.0;
  switch (e.kind) {
    case TrajectoryEvent::Kind::kMove:
      points = e.path.data(), n = e.path.size();
      break;
    case TrajectoryEvent::Kind::kProbe:
      probe[0] = e.origin, probe[1] = e.dir, probe[2] = e.result.point;
      points = probe, n = 3;
      value = e.result.distance;
      break;
    case TrajectoryEvent::Kind::kSample:
      points = &e.origin, n = 1;
      value = e.radius;
      break;
  }
  if (n > std::numeric_limits<uint32_t>::max()) throw std::length_error("EventLog: a path of more than 2^32 points");
  if (blocks_.empty() || blocks_.back().capacity() - blocks_.back().size() < n) {
    if (blocks_.size() >= std::numeric_limits<uint32_t>::max()) throw std::length_error("EventLog: too many points");
    blocks_.emplace_back();
    blocks_.back().reserve(std::max(block_points_, n));
  }
  // Room in every array first: a failed allocation leaves them in step (strong guarantee).
  const size_t k = tag_.size() + 1;
  for (auto* v : {&block_, &first_, &count_})
    if (v->capacity() < k) v->reserve(std::max(k, 2 * v->capacity()));
  if (value_.capacity() < k) value_.reserve(std::max(k, 2 * value_.capacity()));
  if (tag_.capacity() < k) tag_.reserve(std::max(k, 2 * tag_.capacity()));
  std::vector<Vec3>& block = blocks_.back();
  block_.push_back(static_cast<uint32_t>(blocks_.size() - 1));
  first_.push_back(static_cast<uint32_t>(block.size()));
  count_.push_back(static_cast<uint32_t>(n));
  block.insert(block.end(), points, points + n);
  value_.push_back(value);
  tag_.push_back(static_cast<uint8_t>(static_cast<unsigned>(e.kind) | (static_cast<unsigned>(e.motion) << 2) |
                                      ((e.kind == TrajectoryEvent::Kind::kProbe && e.result.hit ? 1u : 0u) << 4)));
}

std::span<const Vec3> EventLog::path(size_t i) const {
  if (kind(i) != TrajectoryEvent::Kind::kMove) return {};
  return {blocks_[block_[i]].data() + first_[i], count_[i]};
}

EventView EventLog::operator[](size_t i) const {
  EventView v;
  const uint8_t t = tag_[i];
  v.kind = static_cast<TrajectoryEvent::Kind>(t & 3);
  v.motion = static_cast<TrajectoryEvent::Motion>((t >> 2) & 3);
  const Vec3* p = blocks_[block_[i]].data() + first_[i];
  switch (v.kind) {
    case TrajectoryEvent::Kind::kMove:
      v.path = {p, count_[i]};
      break;
    case TrajectoryEvent::Kind::kProbe:
      v.origin = p[0], v.dir = p[1];
      v.result.hit = (t >> 4) & 1;
      v.result.distance = value_[i];
      v.result.point = p[2];
      break;
    case TrajectoryEvent::Kind::kSample:
      v.origin = p[0];
      v.radius = value_[i];
      break;
  }
  return v;
}

void EventLog::clear() {
  tag_.clear();
  block_.clear();
  first_.clear();
  count_.clear();
  value_.clear();
  if (blocks_.size() > 1) blocks_.resize(1);
  if (!blocks_.empty()) blocks_.front().clear();
}

void EventLog::ShrinkToFit() {
  tag_.shrink_to_fit();
  block_.shrink_to_fit();
  first_.shrink_to_fit();
  count_.shrink_to_fit();
  value_.shrink_to_fit();
  if (!blocks_.empty()) blocks_.back().shrink_to_fit();
}

size_t EventLog::bytes() const {
  size_t b = tag_.capacity() + 4 * (block_.capacity() + first_.capacity() + count_.capacity()) +
             8 * value_.capacity() + sizeof(std::vector<Vec3>) * blocks_.capacity();
  for (const auto& block : blocks_) b += sizeof(Vec3) * block.capacity();
  return b;
}

}  // namespace shapeprobe::sim
