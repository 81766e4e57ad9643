#include "apps/device_factory.h"

#include "sim/analytic_device.h"
#include "sim/implicit_shape.h"

#if SHAPEPROBE_HAS_MUJOCO
#include "sim/mujoco/mujoco_device.h"
#endif

namespace shapeprobe::apps {

std::unique_ptr<ProbeDevice> MakeDevice(const sim::Scenario& scenario) {
  if (scenario.world.type == sim::WorldSpec::Type::kAnalytic) {
    sim::AnalyticDeviceOptions options;
    options.max_range = scenario.device.max_range > 0.0
                            ? scenario.device.max_range
                            : 2.0 * scenario.probe.omega.Inflated(scenario.probe.standoff).CircumRadius();
    options.head_radius = scenario.device.head_radius;
    options.guard = 0.5 * scenario.device.head_radius;  // the head's proximity guard (issue 5)
    options.feature_size = scenario.probe.epsilon_s;
    options.object_bound = scenario.probe.omega;  // A2: S lies inside Omega, so rays are marched only there
    return std::make_unique<sim::AnalyticDevice>(sim::ImplicitShape::Compile(scenario.world.shape), options);
  }
#if SHAPEPROBE_HAS_MUJOCO
  return sim::MakeMujocoDevice(scenario);
#else
  throw WorldUnavailable(scenario.path +
                         ": world.type is mujoco, but this shapeprobe was built without MuJoCo (configure with "
                         "-DSHAPEPROBE_WITH_MUJOCO=ON and install libmujoco-dev)");
#endif
}

std::string MujocoVersionFor(const sim::Scenario& scenario) {
#if SHAPEPROBE_HAS_MUJOCO
  if (scenario.world.type == sim::WorldSpec::Type::kMujoco) {
    return sim::MujocoVersion();
  }
#endif
  return "";
}

}  // namespace shapeprobe::apps
