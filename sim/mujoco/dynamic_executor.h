// Dynamic mode of the MuJoCo gantry (issue 6): moves and head re-orientations executed with actuators in
// MuJoCo's dynamics instead of posed kinematically.
//
// Each request becomes a joint trajectory (controllers/joint_trajectory.h: rest-to-rest minimum-jerk segments
// under per-joint velocity and acceleration limits; a move keeps pan and tilt, a re-orientation keeps x, y, z)
// tracked by computed torque on the gantry's motors (controllers/computed_torque.h; M from mj_fullM, bias =
// qfrc_bias, both after mj_step1 at the current state). Every 2 ms step (Euler, sensors disabled, MuJoCo's
// contact and joint-limit constraints off so the plant is the bare gantry) the head is collided with the
// objects through MujocoWorld::Collide() (the same exact contact as kinematic mode), and the tracking error,
// the deviation of the laser origin from the planned Cartesian polyline, NaNs and MuJoCo warnings are checked.
// After the reference stops, the robot holds it until the settle criterion holds; only then does a move end
// or the rangefinder get read.
//
// Faults (a returned report, never an exception, never a silent reset): head-object contact; tracking error
// above the tolerance (names the joint); no settling within the settle time (names the joint); NaN or a
// MuJoCo warning (MuJoCo would reset the state); limits the controller cannot follow within the tracking
// tolerance, found before anything moves by simulating each joint's nominal closed loop
// (PredictTrackingError) at construction: infeasible() names the joint and why.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "controllers/computed_torque.h"
#include "controllers/joint_trajectory.h"
#include "core/geometry.h"
#include "sim/mujoco/mujoco_world.h"

namespace shapeprobe::sim {

/// Joint order of the gantry: x, y, z [m], pan, tilt [rad].
inline constexpr std::array<const char*, 5> kGantryJointNames = {"x", "y", "z", "pan", "tilt"};

struct DynamicOptions {
  /// Per-joint limits, order x, y, z, pan, tilt [m/s, rad/s], [m/s^2, rad/s^2].
  controllers::JointLimits limits{(Eigen::VectorXd(5) << 0.5, 0.5, 0.5, 3.0, 3.0).finished(),
                                  (Eigen::VectorXd(5) << 2.0, 2.0, 2.0, 10.0, 10.0).finished()};
  double bandwidth_hz = 8.0;    ///< closed-loop natural frequency wn / 2 pi of every joint [Hz], > 0
  double damping_ratio = 1.0;   ///< zeta, > 0
  /// Largest allowed |planned - actual| laser origin during a move [m]; 0: an eighth of the head radius.
  double tracking_tolerance = 0.0;
  double angle_tracking_tolerance = 0.01;  ///< largest allowed pan / tilt tracking error [rad], > 0
  double settle_position = 1e-6;  ///< settled: each of x, y, z within this of the target [m], > 0
  double settle_angle = 1e-6;     ///< settled: pan and tilt within this of the target [rad], > 0
  double settle_velocity = 1e-5;  ///< settled: every joint slower than this [m/s | rad/s], > 0
  double max_settle_time = 2.0;   ///< settling longer than this after the reference stops is a fault [s], > 0
  /// @throws std::invalid_argument naming the field and its allowed range.
  void Validate() const;
};

/// What dynamic mode has done. Times [s], lengths [m], angles [rad].
struct DynamicStats {
  double robot_time_s = 0.0;             ///< simulated time of all moves and re-orientations, settling included
  int64_t steps = 0;                     ///< mj_step1 / mj_step2 pairs
  int64_t moves = 0;
  int64_t reorientations = 0;
  double tracking_error_max = 0.0;       ///< largest |planned - actual| laser origin [m]
  double tracking_error_sum_sq = 0.0;    ///< sum over steps of its square [m^2]
  double tracking_error_rms() const { return steps > 0 ? std::sqrt(tracking_error_sum_sq / steps) : 0.0; }
  double angle_tracking_error_max = 0.0; ///< largest pan / tilt tracking error [rad]
  double path_deviation_max = 0.0;       ///< largest distance of the laser origin from the planned polyline [m]
  double settle_time_s = 0.0;            ///< robot time spent settling [s]
  double wall_time_s = 0.0;              ///< wall time of the stepping [s]
};

/// Outcome of one execution. The world's kinematics are those of the final state.
struct ExecutionReport {
  bool ok = true;
  std::string fault;               ///< why it stopped, when !ok ("" otherwise)
  Vec3 origin = Vec3::Zero();      ///< laser origin at the end [m]
  int64_t poses = 0;               ///< contact checks (one per step)
  int64_t piece_only_contacts = 0; ///< steps where only a collision piece touched the head
  double min_clearance = INFINITY; ///< smallest exact head-object gap seen [m] (inf: none within range)
  double length = 0.0;             ///< executed path length of the laser origin [m]
  ContactSummary contact;          ///< at the stopping step when the fault is a contact
};

class DynamicExecutor {
 public:
  /// @pre world outlives the executor; its MJCF has a motor on each gantry joint (SceneSpec::actuators).
  /// @throws std::invalid_argument on invalid options or a world without motors.
  DynamicExecutor(MujocoWorld* world, const DynamicOptions& options);

  /// "" when every joint can follow its limits within the tracking tolerance; else names the joint and why.
  const std::string& infeasible() const { return infeasible_; }
  /// At rest at the current joint values (qvel, ctrl zeroed) and the current values as the reference.
  void Reset();
  /// Moves the laser origin along `path` (path.front() is the current reference), orientation kept.
  ExecutionReport Move(const Polyline& path);
  /// Turns the head so the laser points along unit `dir` (pan kept when dir is vertical), origin kept.
  ExecutionReport Orient(const Vec3& dir);

  const DynamicStats& stats() const { return stats_; }
  const DynamicOptions& options() const { return options_; }
  double tracking_tolerance() const { return tracking_tolerance_; }

 private:
  // Tracks `traj`, whose first 3 joints follow `cartesian` (the planned polyline of the laser origin).
  ExecutionReport Execute(const controllers::JointTrajectory& traj, const Polyline& cartesian);

  MujocoWorld* world_;
  DynamicOptions options_;
  double tracking_tolerance_ = 0.0;
  controllers::TrackingGains gains_;
  controllers::SettleCriterion settle_;
  std::array<int, 5> qpos_adr_{};
  std::array<int, 5> dof_adr_{};
  std::array<int, 5> actuator_{};
  Eigen::VectorXd reference_;  // (5) where the robot was last told to be
  std::string infeasible_;
  DynamicStats stats_;
};

}  // namespace shapeprobe::sim
