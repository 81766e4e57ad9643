// A ProbeDevice that forwards to another one and counts what it executed: the rays cast and the length of
// the paths moved, up to where a stopped move stopped. The core's own costs die with it when it throws
// mid-run (an internal error); these are what the command still knows then. The trajectory itself is on disk
// already (ProbeOptions::trajectory_sink).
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
  int64_t actions() const { return moves_ + casts_; }
  /// Rays cast (`probes`) and executed path length (`displacement_total`) so far; the rest stays 0.
  Costs RecordedCosts() const;

 protected:
  void DoReset(const Vec3& start) override { inner_.Reset(start); }
  MoveReport DoMove(const Polyline& path, Vec3* reached) override;
  RayHit DoCast(const Vec3& origin, const Vec3& dir) override;
  double DoMaxRange() const override { return inner_.max_range(); }
  double DoHeadRadius() const override { return inner_.head_radius(); }
  std::vector<std::pair<std::string, double>> DoReport() const override { return inner_.Report(); }

 private:
  ProbeDevice& inner_;
  int64_t moves_ = 0;
  int64_t casts_ = 0;
  double displacement_ = 0.0;  // [m]
};

}  // namespace shapeprobe::apps
