// A ProbeDevice that forwards to another one and records every executed move and cast. The core records its
// own trajectory in ProbeResult; this copy is what the command still has when the core throws mid-run, so
// the run directory of an interrupted run holds every motion and ray up to the failure.
#pragma once

#include <vector>

#include "core/prober.h"

namespace shapeprobe::apps {

class RecordingDevice : public ProbeDevice {
 public:
  /// @pre `inner` outlives this device.
  explicit RecordingDevice(ProbeDevice& inner) : inner_(inner) {}

  /// Executed moves (motion kPositioning: the device cannot tell detection from positioning) and casts, in
  /// order. A move that stopped early is recorded up to where the device stopped.
  const std::vector<TrajectoryEvent>& events() const { return events_; }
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
  std::vector<TrajectoryEvent> events_;
};

}  // namespace shapeprobe::apps
