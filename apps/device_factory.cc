#include "apps/device_factory.h"

#include "sim/analytic_device.h"
#include "sim/implicit_shape.h"

#if SHAPEPROBE_HAS_MUJOCO
#include "sim/mujoco/mujoco_device.h"
#endif

namespace shapeprobe::apps {

std::unique_ptr<ProbeDevice> MakeDevice(const sim::Scenario& scenario) {
  if (scenario.world.type == sim::WorldSpec::Type::kAnalytic) {
    return std::make_unique<sim::AnalyticDevice>(sim::ImplicitShape::Compile(scenario.world.shape),
                                                 sim::AnalyticOptionsFor(scenario));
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
