// A run's trajectory held for a replay, compactly: the events of trajectory.jsonl in flat arrays instead of
// one TrajectoryEvent (a heap-allocated polyline each) per event. The chair at 0.05 (2.49 M events) held 1.2 GB
// as TrajectoryEvents; here ~40 bytes an event plus 24 a point.
//
// Events are read through EventView, a value with the fields of TrajectoryEvent (the path as a span into the
// log's storage, valid while the log lives and is not appended to, cleared or shrunk).
#pragma once

#include <cstdint>
#include <iterator>
#include <span>
#include <vector>

#include "core/geometry.h"
#include "core/prober.h"

namespace shapeprobe::sim {

/// One event of an EventLog, by value except its path.
struct EventView {
  TrajectoryEvent::Kind kind = TrajectoryEvent::Kind::kMove;
  TrajectoryEvent::Motion motion = TrajectoryEvent::Motion::kPositioning;  ///< kMove only
  std::span<const Vec3> path;       ///< kMove: executed polyline
  Vec3 origin = Vec3::Zero();       ///< kProbe: ray origin; kSample: the inserted point
  Vec3 dir = Vec3::Zero();          ///< kProbe: unit direction
  RayHit result;                    ///< kProbe
  double radius = 0.0;              ///< kSample
  /// The event as a TrajectoryEvent (its path copied).
  TrajectoryEvent ToEvent() const;
};

class EventLog {
 public:
  /// `block_points`: the points a block holds (a larger path gets a block of its own).
  explicit EventLog(size_t block_points = kBlockPoints) : block_points_(block_points) {}
  /// Appends `e` (bit for bit: ToEvent() of it compares equal field by field).
  void push_back(const TrajectoryEvent& e);
  size_t size() const { return tag_.size(); }
  bool empty() const { return tag_.empty(); }
  EventView operator[](size_t i) const;
  TrajectoryEvent::Kind kind(size_t i) const { return static_cast<TrajectoryEvent::Kind>(tag_[i] & 3); }
  /// kMove: its path (empty for other kinds).
  std::span<const Vec3> path(size_t i) const;
  /// Releases the spare capacity of the per-event arrays and of the last block (which moves it: spans into it
  /// taken before are invalid).
  void ShrinkToFit();
  /// Empties the log, keeping its first block's and arrays' storage for reuse.
  void clear();
  /// Bytes held (capacity), for the benchmarks' and tests' accounting.
  size_t bytes() const;

  class const_iterator {
   public:
    using iterator_category = std::input_iterator_tag;
    using value_type = EventView;
    using difference_type = std::ptrdiff_t;
    using reference = EventView;  // by value: a view built on access
    using pointer = void;
    const_iterator(const EventLog* log, size_t i) : log_(log), i_(i) {}
    EventView operator*() const { return (*log_)[i_]; }
    const_iterator& operator++() {
      ++i_;
      return *this;
    }
    const_iterator operator++(int) {
      const_iterator before = *this;
      ++i_;
      return before;
    }
    bool operator==(const const_iterator& o) const { return i_ == o.i_; }
    bool operator!=(const const_iterator& o) const { return i_ != o.i_; }

   private:
    const EventLog* log_;
    size_t i_;
  };
  const_iterator begin() const { return {this, 0}; }
  const_iterator end() const { return {this, size()}; }

 private:
  // A point block holds whole events' points (a path never straddles two blocks, so it is one span); a block is
  // not reallocated as the log grows (no copy of everything read so far), only by ShrinkToFit.
  static constexpr size_t kBlockPoints = size_t{1} << 20;
  size_t block_points_ = kBlockPoints;
  // Per event: kind (2 bits), motion (2 bits), hit (1 bit); where its points start (block, index) and how many;
  // the probe's distance or the sample's radius.
  std::vector<uint8_t> tag_;
  std::vector<uint32_t> block_, first_, count_;
  std::vector<double> value_;
  std::vector<std::vector<Vec3>> blocks_;
};

}  // namespace shapeprobe::sim
