// A scenario file, loaded and validated in one place. The struct mirrors the YAML; see scenarios/README.md.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/prober.h"
#include "sim/shape_spec.h"

namespace shapeprobe::sim {

/// One object of a MuJoCo world (issue 5).
struct MujocoObjectSpec {
  std::string name;
  std::string type;           ///< sphere | ellipsoid | capsule | mesh | tessellate
  std::vector<double> size;   ///< MuJoCo geom size for primitives [m]
  Vec3 pos = Vec3::Zero();    ///< [m]
  std::string file;           ///< mesh: OBJ/STL/OFF/PLY path, resolved against the scenario's folder
  double scale = 1.0;         ///< mesh: uniform scale applied to the file's vertices
  ShapeSpec shape;            ///< tessellate: the analytic shape to tessellate
  double resolution = 0.02;   ///< tessellate: CGAL surface mesher radius bound [m]
};

struct MujocoWorldSpec {
  std::vector<MujocoObjectSpec> objects;
  std::string mode = "kinematic";  ///< kinematic | dynamic
  double step = 0.0;               ///< kinematic pose step [m]; 0: half the head radius
  /// Kinematic mode: the head's proximity guard [m]; -1: the pose step; 0: none (a move runs on to the
  /// first contact, a device fault); else at least the pose step.
  double guard = -1.0;
  /// Kinematic and dynamic mode: gaps below it are measured exactly, and a kinematic move advances by up to
  /// the measured gap less the guard between poses [m]; 0: sixteen head radii; else at least the guard.
  double clearance_range = 0.0;
  /// Dynamic mode's per-joint limits in joint order x, y, z, pan, tilt (issue 6): 5 values each, > 0, or
  /// empty for the defaults of sim/mujoco/dynamic_executor.h. [m/s, m/s, m/s, rad/s, rad/s]
  std::vector<double> velocity_limits;
  /// [m/s^2, m/s^2, m/s^2, rad/s^2, rad/s^2]
  std::vector<double> acceleration_limits;
};

struct WorldSpec {
  enum class Type { kAnalytic, kMujoco };
  Type type = Type::kAnalytic;
  ShapeSpec shape;        ///< kAnalytic: the object; kMujoco: ground truth when the objects come from one
  bool has_shape = false;
  double reach = 0.0;     ///< known reach of S [m], 0 when unknown (documentation and checks only)
  MujocoWorldSpec mujoco;
};

struct DeviceSpec {
  double max_range = 0.0;    ///< [m]; 0: the diameter of the standoff shell
  double head_radius = 0.0;  ///< [m]; radius of the moving head around the laser origin
};

struct Scenario {
  std::string path;      ///< the scenario file as given
  std::string name;      ///< `name:` or the file's stem
  WorldSpec world;
  DeviceSpec device;
  ProbeOptions probe;    ///< epsilon, epsilon_s, omega, standoff, interior points, seed, budgets, strategy
  std::string output_dir;  ///< resolved against the scenario's folder
  std::string resolved_yaml;  ///< the scenario after defaults and overrides, for metrics.json
  std::string resolved_json;  ///< the same as a JSON object (empty when the Scenario was not loaded)
};

/// A scenario file or override that cannot be used. what() reads "WHERE: KEY.PATH: problem (allowed: ...)"
/// where WHERE is "FILE:LINE:COL" (1-based) or "--set key.path=value" for a node that came from an override.
class ScenarioError : public std::runtime_error {
 public:
  ScenarioError(std::string where, std::string key_path, const std::string& problem,
                const std::string& allowed = "");
  const std::string& where() const { return where_; }
  const std::string& key_path() const { return key_path_; }

 private:
  std::string where_;
  std::string key_path_;
};

/// Loads and validates `path`, applying `overrides` ("key.path=value", YAML scalars or flow values).
/// @throws ScenarioError whose what() reads "FILE:LINE:COL: KEY.PATH: what is wrong (what is allowed)".
Scenario LoadScenario(const std::string& path, const std::vector<std::string>& overrides = {});

/// The keys of a scenario's `strategy` map (a bench suite entry's `strategy` takes the same).
const std::vector<std::string>& StrategyKeys();

}  // namespace shapeprobe::sim
