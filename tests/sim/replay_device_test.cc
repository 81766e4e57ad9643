#include "sim/replay_device.h"

#include <gtest/gtest.h>

#include "core/prober.h"
#include "sim/analytic_device.h"
#include "sim/implicit_shape.h"
#include "sim/scenario.h"

namespace shapeprobe::sim {
namespace {

struct Recorded {
  Scenario scenario;
  ProbeResult result;
  double max_range = 0.0;
};

Recorded RunTorus(const ProbeOptions* override_options = nullptr) {
  Recorded r;
  r.scenario = LoadScenario(std::string(SHAPEPROBE_SOURCE_DIR) + "/scenarios/torus.yaml", {"epsilon=0.2"});
  AnalyticDeviceOptions d;
  d.max_range = 2.5 * r.scenario.probe.omega.Inflated(r.scenario.probe.standoff).CircumRadius();
  d.feature_size = r.scenario.probe.epsilon_s;
  d.object_bound = r.scenario.probe.omega;
  r.max_range = d.max_range;
  AnalyticDevice device(ImplicitShape::Compile(r.scenario.world.shape), d);
  r.result = Probe(device, override_options ? *override_options : r.scenario.probe);
  return r;
}

TEST(ReplayDevice, RerunsARecordedRunBitwiseWithoutAWorld) {
  const Recorded live = RunTorus();
  ASSERT_EQ(live.result.status, RunStatus::kConverged);
  ReplayDevice replay(ProbeLog(live.result.trajectory), live.max_range);
  const ProbeResult again = Probe(replay, live.scenario.probe);
  EXPECT_FALSE(replay.diverged()) << replay.divergence();
  EXPECT_EQ(replay.answered(), live.result.costs.probes);
  EXPECT_EQ(again.costs.probes, live.result.costs.probes);
  EXPECT_EQ(again.costs.displacement_total, live.result.costs.displacement_total);
  EXPECT_EQ(again.samples, live.result.samples);
  EXPECT_EQ(again.mesh.triangles, live.result.mesh.triangles);
}

TEST(ReplayDevice, ADifferentRunDivergesAndSaysWhere) {
  const Recorded live = RunTorus();
  ProbeOptions other = live.scenario.probe;
  other.seed = live.scenario.probe.seed + 1;  // another first probe position
  ReplayDevice replay(ProbeLog(live.result.trajectory), live.max_range);
  Probe(replay, other);
  EXPECT_TRUE(replay.diverged());
  EXPECT_NE(replay.divergence().find("ray 0"), std::string::npos) << replay.divergence();
}

}  // namespace
}  // namespace shapeprobe::sim
