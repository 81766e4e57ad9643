// A ProbeDevice that forwards to another one and counts the moves and casts it executed: whether a run that
// throws had started probing (the trajectory itself goes to disk as it happens, ProbeOptions::trajectory_sink,
// and the partial outputs of an internal error take their costs from it).
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "core/prober.h"

namespace shapeprobe::apps {

class RecordingDevice : public ProbeDevice {
 public:
  /// @pre `inner` outlives this device.
  explicit RecordingDevice(ProbeDevice& inner) : inner_(inner) {}

  /// Moves and casts executed so far.
  int64_t actions() const { return actions_; }

 protected:
  void DoReset(const Vec3& start) override { inner_.Reset(start); }
  MoveReport DoMove(const Polyline& path, Vec3* reached) override {
    const MoveReport report = inner_.Move(path);
    *reached = inner_.position();
    ++actions_;
    return report;
  }
  RayHit DoCast(const Vec3& origin, const Vec3& dir) override {
    (void)origin;
    ++actions_;
    return inner_.Cast(dir);
  }
  double DoMaxRange() const override { return inner_.max_range(); }
  double DoHeadRadius() const override { return inner_.head_radius(); }
  std::vector<std::pair<std::string, double>> DoReport() const override { return inner_.Report(); }

 private:
  ProbeDevice& inner_;
  int64_t actions_ = 0;
};

}  // namespace shapeprobe::apps
