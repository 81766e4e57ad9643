// The world of a scenario as a ProbeDevice: the analytic world (sim/analytic_device.h) or, when built with
// MuJoCo, the gantry of sim/mujoco/mujoco_device.h.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>

#include "core/probe_device.h"
#include "sim/scenario.h"

namespace shapeprobe::apps {

/// The scenario needs a world this binary was built without (MuJoCo).
class WorldUnavailable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Builds the device of `scenario`. Analytic world: the compiled shape, device.max_range (0: the diameter
/// of Omega grown by the standoff), device.head_radius, epsilon_s as the scale below which no crossing
/// may be missed, and Omega as the bound of the object (A2).
/// @throws WorldUnavailable for a MuJoCo world in a build without MuJoCo; std::invalid_argument (a bad
///         formula, naming its file:line:col) and the world's errors (missing or unreadable assets).
std::unique_ptr<ProbeDevice> MakeDevice(const sim::Scenario& scenario);

/// MuJoCo's version ("2.2.2") when `scenario` uses the MuJoCo world and MuJoCo is built in, else "".
std::string MujocoVersionFor(const sim::Scenario& scenario);

}  // namespace shapeprobe::apps
