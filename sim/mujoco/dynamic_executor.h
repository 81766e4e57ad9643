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
// Tolerances follow the head: the laser origin may stray from the planned point by at most the tracking
// tolerance, by default a quarter of the head radius (issue 6's bound on the deviation from the planned free
// path, which the tracking error bounds from above; contact is checked exactly at every step on its own). The
// default bandwidth is the lowest that meets it: the nominal loop of each joint is simulated at its limits
// (PredictTrackingError), the x, y, z predictions are combined as a Euclidean norm (a diagonal move lags on
// all three at once), and the bandwidth rises from 8 Hz until that norm is within half the tolerance, up to
// wn dt = 0.4 (semi-implicit Euler loses the critically damped loop's stability at wn dt = 2 (sqrt 2 - 1)).
//
// Robot time is mostly stops: a move's polyline (the core's shell arcs come in steps of a tenth of Omega's
// circumradius) is blended at its corners, the reference within a quarter of the tracking tolerance of the
// polyline, so the executed path stays within the tolerance when the tracking error is within its predicted
// half: the deviation from the planned path is checked at every step against the tracking tolerance.
//
// Faults (a returned report, never an exception, never a silent reset): head-object contact; tracking error
// or deviation from the planned path above the tolerance (names the joint); no settling within the settle time (names the joint); NaN or a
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
  /// Closed-loop natural frequency wn / 2 pi of every joint [Hz]; 0: the lowest that meets the tracking
  /// tolerance (see the header comment), else > 0.
  double bandwidth_hz = 0.0;
  double damping_ratio = 1.0;   ///< zeta, > 0
  /// Largest allowed |planned - actual| laser origin during a move [m]; 0: a quarter of the head radius.
  double tracking_tolerance = 0.0;
  double angle_tracking_tolerance = 0.01;  ///< largest allowed pan / tilt tracking error [rad], > 0
  /// Moves pass near the vertices of their polyline without stopping (controllers::TimeParameterizeBlended):
  /// the reference stays within blend_deviation of the planned polyline, and the executed laser origin within
  /// the tracking tolerance of it (a fault otherwise). Off: rest at every vertex, the path followed exactly.
  bool blend = true;
  double blend_deviation = 0.0;  ///< [m]; 0: a quarter of the tracking tolerance; >= 0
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
  double reorientation_time_s = 0.0;     ///< robot time of the head re-orientations, settling included [s]
  /// Largest distance of the settled laser origin / angle of the settled beam from the commanded ones at a
  /// reading (ReadAtCommandedPose) [m], [rad].
  double read_origin_error_max = 0.0;
  double read_angle_error_max = 0.0;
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
  /// The laser reading of the ray the robot was commanded to (the commanded joint values), taken once the
  /// head has settled on it: what the device reports as the answer to a cast.
  ///
  /// Why not the ray of the settled pose: the settle criterion leaves the laser origin up to sqrt(3)
  /// settle_position and the beam up to sqrt(2) settle_angle from the commanded ray (1.7e-6 m, 1.4e-6 rad by
  /// default), far below the rangefinder's own accuracy on meshes (~3e-6 m) and the head radius, but not
  /// zero: read there, a sample lies up to ~1e-5 m off the commanded ray, and on degenerate inputs (a sphere:
  /// every sample cospherical) such last-digit differences flip the core's exact predicates, so dynamic mode
  /// would mesh differently from kinematic mode for no physical reason. A rangefinder on a real robot is
  /// read against its encoders' pose in the same way: the reading is attributed to the commanded ray only
  /// because, and only when, the settled pose is within the stated tolerance of it. That is checked here
  /// (always on: Orient / Move returned settled), and the residual is recorded (read_origin_error_max,
  /// read_angle_error_max). With it, a dynamic run asks and answers bitwise the questions of the kinematic run.
  /// @pre the last Orient / Move returned ok (the head is settled on the reference).
  LaserReading ReadAtCommandedPose();

  const DynamicStats& stats() const { return stats_; }
  const DynamicOptions& options() const { return options_; }
  double tracking_tolerance() const { return tracking_tolerance_; }
  /// Largest distance of a move's reference from its polyline [m] (0 without blending).
  double blend_deviation() const { return blend_deviation_; }
  /// The bandwidth in use [Hz] (options().bandwidth_hz, or the one chosen when that is 0).
  double bandwidth_hz() const { return bandwidth_hz_; }
  /// Where the robot was last told to be: x, y, z [m] (laser origin - layout().center), pan, tilt [rad].
  const Eigen::VectorXd& reference() const { return reference_; }

 private:
  // Tracks `traj`, whose first 3 joints follow `cartesian` (the planned polyline of the laser origin).
  ExecutionReport Execute(const controllers::JointTrajectory& traj, const Polyline& cartesian);

  MujocoWorld* world_;
  DynamicOptions options_;
  double tracking_tolerance_ = 0.0;
  double bandwidth_hz_ = 0.0;
  double blend_deviation_ = 0.0;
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
