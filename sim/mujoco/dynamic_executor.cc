#include "sim/mujoco/dynamic_executor.h"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace shapeprobe::sim {
namespace {

using Clock = std::chrono::steady_clock;

constexpr double kDefaultTrackingFraction = 0.25;  // tracking tolerance / head radius (issue 6: at most 1/4)
// Automatic bandwidth (DynamicOptions::bandwidth_hz = 0): from kMinAutoBandwidthHz up by kAutoBandwidthFactor
// until the predicted error is within kAutoBandwidthMargin of the tolerances, at most wn dt = kMaxBandwidthStep.
constexpr double kDefaultBlendFraction = 0.25;  // blend deviation / tracking tolerance
constexpr double kMinAutoBandwidthHz = 8.0;
constexpr double kAutoBandwidthFactor = 1.25;
constexpr double kAutoBandwidthMargin = 0.5;
constexpr double kMaxBandwidthStep = 0.4;
// [m], [rad] roundoff allowed on top of the settle tolerances when a reading is attributed to the commanded ray.
constexpr double kReadRoundoff = 1e-12;
constexpr int kPrismatic = 3;                        // x, y, z come first

[[noreturn]] void Fail(const std::string& what) {
  std::fprintf(stderr, "shapeprobe internal error (sim/mujoco dynamic executor): %s\n", what.c_str());
  std::abort();
}

std::string Format(const Vec3& v) {
  std::ostringstream s;
  s << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return s.str();
}

double PointSegmentDistance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 d = b - a;
  const double dd = d.squaredNorm();
  const double t = dd > 0.0 ? std::clamp((p - a).dot(d) / dd, 0.0, 1.0) : 0.0;
  return (p - (a + t * d)).norm();
}

const char* Unit(int joint) { return joint < kPrismatic ? "m" : "rad"; }

// MuJoCo's warning counters (mj_warning counts every occurrence; the user handler only sees the first).
int64_t WarningCount(const mjData* d) {
  int64_t n = 0;
  for (int i = 0; i < mjNWARNING; ++i) n += d->warning[i].number;
  return n;
}

}  // namespace

void DynamicOptions::Validate() const {
  limits.Validate();
  if (limits.size() != 5) {
    throw std::invalid_argument("DynamicOptions.limits: " + std::to_string(limits.size()) +
                                " joints (allowed: 5: x, y, z, pan, tilt)");
  }
  auto positive = [](const char* field, double v, const char* unit) {
    if (!(v > 0.0) || !std::isfinite(v)) {
      std::ostringstream msg;
      msg << "DynamicOptions." << field << " = " << v << " (allowed: > 0 " << unit << ", finite)";
      throw std::invalid_argument(msg.str());
    }
  };
  if (!(bandwidth_hz >= 0.0) || !std::isfinite(bandwidth_hz)) {
    throw std::invalid_argument("DynamicOptions.bandwidth_hz = " + std::to_string(bandwidth_hz) +
                                " (allowed: 0 (the lowest that meets the tracking tolerance) or > 0 [Hz])");
  }
  positive("damping_ratio", damping_ratio, "");
  if (!(tracking_tolerance >= 0.0) || !std::isfinite(tracking_tolerance)) {
    throw std::invalid_argument("DynamicOptions.tracking_tolerance = " + std::to_string(tracking_tolerance) +
                                " (allowed: 0 (a quarter of the head radius) or > 0 [m])");
  }
  positive("angle_tracking_tolerance", angle_tracking_tolerance, "[rad]");
  if (!(blend_deviation >= 0.0) || !std::isfinite(blend_deviation)) {
    throw std::invalid_argument("DynamicOptions.blend_deviation = " + std::to_string(blend_deviation) +
                                " (allowed: 0 (a quarter of the tracking tolerance) or > 0 [m])");
  }
  positive("settle_position", settle_position, "[m]");
  positive("settle_angle", settle_angle, "[rad]");
  positive("settle_velocity", settle_velocity, "[m/s | rad/s]");
  positive("max_settle_time", max_settle_time, "[s]");
}

DynamicExecutor::DynamicExecutor(MujocoWorld* world, const DynamicOptions& options)
    : world_(world), options_(options) {
  options_.Validate();
  const mjModel* m = world_->model().model();
  if (m->nv != 5) Fail("the gantry has " + std::to_string(m->nv) + " degrees of freedom, expected 5");
  for (int j = 0; j < 5; ++j) {
    const int joint = mj_name2id(m, mjOBJ_JOINT, kGantryJointNames[j]);
    if (joint < 0) Fail(std::string("gantry joint '") + kGantryJointNames[j] + "' missing");
    qpos_adr_[j] = m->jnt_qposadr[joint];
    dof_adr_[j] = m->jnt_dofadr[joint];
    actuator_[j] = -1;
    for (int a = 0; a < m->nu; ++a) {
      if (m->actuator_trntype[a] == mjTRN_JOINT && m->actuator_trnid[2 * a] == joint) actuator_[j] = a;
    }
    if (actuator_[j] < 0) {
      throw std::invalid_argument(std::string("DynamicExecutor: the scene has no motor on joint '") +
                                  kGantryJointNames[j] + "' (build it with SceneSpec::actuators = true)");
    }
  }
  const double head_radius = world_->layout().head_radius;
  tracking_tolerance_ = options_.tracking_tolerance > 0.0 ? options_.tracking_tolerance
                                                          : kDefaultTrackingFraction * head_radius;
  blend_deviation_ = !options_.blend                   ? 0.0
                     : options_.blend_deviation > 0.0 ? options_.blend_deviation
                                                      : kDefaultBlendFraction * tracking_tolerance_;
  settle_.position = (Eigen::VectorXd(5) << Eigen::Vector3d::Constant(options_.settle_position),
                      Eigen::Vector2d::Constant(options_.settle_angle))
                         .finished();
  settle_.velocity = Eigen::VectorXd::Constant(5, options_.settle_velocity);
  settle_.Validate();

  // Limits the controller cannot follow: each joint's nominal loop over moves across its whole range; the
  // laser origin's error is the norm of the x, y, z errors (each bounded by its prediction).
  const double dt = m->opt.timestep;
  struct Prediction {
    double origin = 0.0;          // [m] norm of the x, y, z predictions
    std::array<double, 5> joint{};  // [m | rad]
  };
  auto predict = [&](double hz) {
    Prediction p;
    const controllers::TrackingGains g = controllers::GainsFromBandwidth(1, 2.0 * std::numbers::pi * hz,
                                                                         options_.damping_ratio);
    for (int j = 0; j < 5; ++j) {
      const int joint = mj_name2id(m, mjOBJ_JOINT, kGantryJointNames[j]);
      const double range = m->jnt_range[2 * joint + 1] - m->jnt_range[2 * joint];
      p.joint[j] = controllers::PredictTrackingError(options_.limits.velocity[j], options_.limits.acceleration[j],
                                                     g.kp[0], g.kd[0], dt, range);
      if (j < kPrismatic) p.origin += p.joint[j] * p.joint[j];
    }
    p.origin = std::sqrt(p.origin);
    return p;
  };
  auto meets = [&](const Prediction& p, double fraction) {
    if (!(p.origin <= fraction * tracking_tolerance_)) return false;
    for (int j = kPrismatic; j < 5; ++j)
      if (!(p.joint[j] <= fraction * options_.angle_tracking_tolerance)) return false;
    return true;
  };
  bandwidth_hz_ = options_.bandwidth_hz;
  Prediction predicted;
  if (bandwidth_hz_ > 0.0) {
    predicted = predict(bandwidth_hz_);
  } else {
    const double max_hz = kMaxBandwidthStep / (2.0 * std::numbers::pi * dt);
    for (double hz = kMinAutoBandwidthHz;; hz *= kAutoBandwidthFactor) {
      bandwidth_hz_ = std::min(hz, max_hz);
      predicted = predict(bandwidth_hz_);
      if (meets(predicted, kAutoBandwidthMargin) || bandwidth_hz_ >= max_hz) break;
    }
  }
  gains_ = controllers::GainsFromBandwidth(5, 2.0 * std::numbers::pi * bandwidth_hz_, options_.damping_ratio);
  if (!meets(predicted, 1.0)) {
    int worst = 0;  // the joint farthest over its share of the tolerance
    double worst_ratio = -1.0;
    for (int j = 0; j < 5; ++j) {
      const double ratio = predicted.joint[j] / (j < kPrismatic ? tracking_tolerance_ : options_.angle_tracking_tolerance);
      if (ratio > worst_ratio) {
        worst_ratio = ratio;
        worst = j;
      }
    }
    std::ostringstream msg;
    msg << "joint " << kGantryJointNames[worst] << ": its limits (velocity " << options_.limits.velocity[worst] << " "
        << Unit(worst) << "/s, acceleration " << options_.limits.acceleration[worst] << " " << Unit(worst)
        << "/s^2) cannot be followed by the " << bandwidth_hz_ << " Hz computed-torque loop at the " << dt * 1e3
        << " ms step: predicted tracking error " << predicted.joint[worst] << " " << Unit(worst);
    if (worst < kPrismatic) {
      msg << " (laser origin " << predicted.origin << " m over x, y, z) exceeds the tracking tolerance "
          << tracking_tolerance_ << " m";
    } else {
      msg << " exceeds the tracking tolerance " << options_.angle_tracking_tolerance << " rad";
    }
    msg << " (lower the acceleration limit)";
    infeasible_ = msg.str();
  }
  reference_ = Eigen::VectorXd::Zero(5);
  Reset();
}

void DynamicExecutor::Reset() {
  const mjModel* m = world_->model().model();
  mjData* d = world_->model().data();
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = 0.0;
  for (int i = 0; i < m->nu; ++i) d->ctrl[i] = 0.0;
  for (int j = 0; j < 5; ++j) reference_[j] = d->qpos[qpos_adr_[j]];
}

ExecutionReport DynamicExecutor::Move(const Polyline& path) {
  ++stats_.moves;
  const Vec3 center = world_->layout().center;
  std::vector<Eigen::VectorXd> joints;
  for (size_t i = 0; i < path.size(); ++i) {
    Eigen::VectorXd q = reference_;
    if (i > 0) q.head<3>() = path[i] - center;  // the first vertex is where the robot was told to be
    joints.push_back(q);
  }
  // Blending is checked on the reference sampled four times per control step.
  return Execute(controllers::TimeParameterizeBlended(joints, options_.limits, blend_deviation_,
                                                      0.25 * world_->model().model()->opt.timestep),
                 path);
}

ExecutionReport DynamicExecutor::Orient(const Vec3& dir) {
  ++stats_.reorientations;
  // As MujocoWorld::SetDirection: direction = (cos(tilt) cos(pan), cos(tilt) sin(pan), -sin(tilt)).
  Eigen::VectorXd target = reference_;
  const double horizontal = std::hypot(dir.x(), dir.y());
  if (horizontal > 0.0) target[3] = std::atan2(dir.y(), dir.x());
  target[4] = std::atan2(-dir.z(), horizontal);
  const Vec3 origin = world_->layout().center + Vec3(reference_.head<3>());
  const double before = stats_.robot_time_s;
  ExecutionReport out = Execute(controllers::Reorientation(reference_, target, options_.limits), Polyline{origin});
  stats_.reorientation_time_s += stats_.robot_time_s - before;
  return out;
}

LaserReading DynamicExecutor::ReadAtCommandedPose() {
  mjData* d = world_->model().data();
  const Vec3 settled_origin = world_->LaserOrigin();
  const Vec3 settled_dir = world_->LaserDirection();
  std::array<mjtNum, 5> settled{};
  for (int j = 0; j < 5; ++j) {
    settled[j] = d->qpos[qpos_adr_[j]];
    d->qpos[qpos_adr_[j]] = reference_[j];
  }
  world_->UpdateKinematics();
  const Vec3 origin = world_->LaserOrigin();
  const Vec3 dir = world_->LaserDirection();
  const double origin_error = (settled_origin - origin).norm();
  const double angle_error = std::atan2(settled_dir.cross(dir).norm(), settled_dir.dot(dir));
  const double origin_bound = std::sqrt(3.0) * options_.settle_position + kReadRoundoff * (1.0 + origin.norm());
  const double angle_bound = std::sqrt(2.0) * options_.settle_angle + kReadRoundoff;
  if (!(origin_error <= origin_bound) || !(angle_error <= angle_bound)) {
    std::ostringstream msg;
    msg << "reading at the commanded pose, but the settled laser origin is " << origin_error << " m (allowed "
        << origin_bound << ") and the beam " << angle_error << " rad (allowed " << angle_bound
        << ") from it: the head was not settled";
    Fail(msg.str());
  }
  stats_.read_origin_error_max = std::max(stats_.read_origin_error_max, origin_error);
  stats_.read_angle_error_max = std::max(stats_.read_angle_error_max, angle_error);
  const LaserReading reading = world_->Read();
  for (int j = 0; j < 5; ++j) d->qpos[qpos_adr_[j]] = settled[j];
  world_->UpdateKinematics();  // the kinematics of the physical state again
  return reading;
}

ExecutionReport DynamicExecutor::Execute(const controllers::JointTrajectory& traj, const Polyline& cartesian) {
  const Clock::time_point wall_start = Clock::now();
  mjModel* m = world_->model().model();
  mjData* d = world_->model().data();
  const Vec3 center = world_->layout().center;
  const double dt = m->opt.timestep;
  const Eigen::VectorXd target = traj.vertices().back();
  reference_ = target;

  std::vector<mjtNum> dense(m->nv * m->nv);  // row-major scratch for mj_fullM
  Eigen::VectorXd q(5), qd(5);
  controllers::ComputedTorqueController controller(
      gains_,
      [&](const Eigen::VectorXd&) {
        mj_fullM(m, dense.data(), d->qM);
        Eigen::MatrixXd M(5, 5);
        for (int a = 0; a < 5; ++a)
          for (int b = 0; b < 5; ++b) M(a, b) = dense[dof_adr_[a] * m->nv + dof_adr_[b]];
        return M;
      },
      [&](const Eigen::VectorXd&, const Eigen::VectorXd&) {
        Eigen::VectorXd bias(5);
        for (int a = 0; a < 5; ++a) bias[a] = d->qfrc_bias[dof_adr_[a]];
        return bias;
      });

  // The plant is the bare gantry: no contact forces (contacts are only detected, by Collide()), no joint
  // limit forces (the reference stays inside the ranges).
  const int saved_flags = m->opt.disableflags;
  struct RestoreFlags {
    mjModel* m;
    int flags;
    ~RestoreFlags() { m->opt.disableflags = flags; }
  } restore{m, saved_flags};
  const int dynamics_flags = saved_flags | mjDSBL_CONTACT | mjDSBL_LIMIT | mjDSBL_SENSOR;
  TakeMujocoWarnings();
  const int64_t warnings_before = WarningCount(d);

  ExecutionReport out;
  Vec3 previous = Vec3::Zero();
  bool first = true;
  double t = 0.0;
  auto stop = [&](const std::string& why) {
    stats_.robot_time_s += t;
    out.ok = false;
    out.fault = why;
    stats_.wall_time_s += std::chrono::duration<double>(Clock::now() - wall_start).count();
    return out;
  };
  for (int64_t k = 0;; ++k) {
    t = static_cast<double>(k) * dt;
    m->opt.disableflags = dynamics_flags;
    mj_step1(m, d);  // kinematics, inertia (qM), bias forces (qfrc_bias) at the current state
    for (int j = 0; j < 5; ++j) {
      q[j] = d->qpos[qpos_adr_[j]];
      qd[j] = d->qvel[dof_adr_[j]];
    }
    if (!q.allFinite() || !qd.allFinite()) {
      std::ostringstream msg;
      msg << "dynamic mode: the gantry state is not finite at robot time " << t << " s of the trajectory";
      return stop(msg.str());
    }
    const Vec3 origin = world_->LaserOrigin();
    out.origin = origin;
    if (!first) out.length += (origin - previous).norm();
    previous = origin;
    first = false;

    m->opt.disableflags = saved_flags;  // contacts on for the query
    const ContactSummary contact = world_->Collide();
    ++out.poses;
    if (contact.contacts == 0 && contact.mujoco_contacts > 0) ++out.piece_only_contacts;
    if (contact.near > 0) out.min_clearance = std::min(out.min_clearance, contact.min_distance);
    if (contact.contacts > 0) {
      out.contact = contact;
      std::ostringstream msg;
      msg << "head-object contact in dynamic mode: the head (radius " << world_->layout().head_radius
          << " m) touches object '" << world_->objects()[contact.contact_object].name << "' with the laser origin at "
          << Format(origin) << " (exact gap " << contact.min_distance << " m) at robot time " << t
          << " s of the trajectory";
      return stop(msg.str());
    }

    const controllers::JointState ref = traj.Sample(t);
    const Vec3 planned = center + Vec3(ref.q.head<3>());
    const double error = (origin - planned).norm();
    double angle_error = 0.0;
    int worst_angle = 3;
    for (int j = 3; j < 5; ++j) {
      if (std::abs(ref.q[j] - q[j]) > angle_error) {
        angle_error = std::abs(ref.q[j] - q[j]);
        worst_angle = j;
      }
    }
    const int segment = traj.SegmentAt(t);
    double deviation = INFINITY;
    if (cartesian.size() == 1) deviation = (origin - cartesian[0]).norm();
    for (int s = std::max(0, segment - 1); s <= segment + 1 && s + 1 < static_cast<int>(cartesian.size()); ++s) {
      deviation = std::min(deviation, PointSegmentDistance(origin, cartesian[s], cartesian[s + 1]));
    }
    stats_.tracking_error_max = std::max(stats_.tracking_error_max, error);
    stats_.tracking_error_sum_sq += error * error;
    stats_.angle_tracking_error_max = std::max(stats_.angle_tracking_error_max, angle_error);
    stats_.path_deviation_max = std::max(stats_.path_deviation_max, deviation);
    ++stats_.steps;
    if (error > tracking_tolerance_) {
      int worst = 0;
      for (int j = 1; j < kPrismatic; ++j)
        if (std::abs(ref.q[j] - q[j]) > std::abs(ref.q[worst] - q[worst])) worst = j;
      std::ostringstream msg;
      msg << "dynamic mode: joint " << kGantryJointNames[worst] << " lags its reference by "
          << std::abs(ref.q[worst] - q[worst]) << " m (laser origin " << error << " m from the planned "
          << Format(planned) << "), above the tracking tolerance " << tracking_tolerance_ << " m, at robot time " << t
          << " s of the trajectory";
      return stop(msg.str());
    }
    if (deviation > tracking_tolerance_) {
      std::ostringstream msg;
      msg << "dynamic mode: the laser origin " << Format(origin) << " is " << deviation
          << " m from the planned path, above the tolerance " << tracking_tolerance_ << " m, at robot time " << t
          << " s of the trajectory";
      return stop(msg.str());
    }
    if (angle_error > options_.angle_tracking_tolerance) {
      std::ostringstream msg;
      msg << "dynamic mode: joint " << kGantryJointNames[worst_angle] << " lags its reference by " << angle_error
          << " rad, above the angle tracking tolerance " << options_.angle_tracking_tolerance << " rad";
      return stop(msg.str());
    }

    if (t >= traj.duration()) {
      const int unsettled = settle_.FirstUnsettled(q, qd, target);
      if (unsettled < 0) {
        const double settle_time = t - traj.duration();
        stats_.settle_time_s += settle_time;
        stats_.robot_time_s += t;
        stats_.wall_time_s += std::chrono::duration<double>(Clock::now() - wall_start).count();
        return out;  // kinematics are those of this (settled) state
      }
      if (t - traj.duration() > options_.max_settle_time) {
        std::ostringstream msg;
        msg << "dynamic mode: joint " << kGantryJointNames[unsettled] << " did not settle within "
            << options_.max_settle_time << " s: " << std::abs(q[unsettled] - target[unsettled]) << " "
            << Unit(unsettled) << " from its target (tolerance " << settle_.position[unsettled] << "), velocity "
            << std::abs(qd[unsettled]) << " (tolerance " << settle_.velocity[unsettled] << ")";
        return stop(msg.str());
      }
    }

    const Eigen::VectorXd tau = controller.Torque(q, qd, ref);
    for (int j = 0; j < 5; ++j) d->ctrl[actuator_[j]] = tau[j];
    m->opt.disableflags = dynamics_flags;
    mj_step2(m, d);
    const std::vector<std::string> warnings = TakeMujocoWarnings();
    if (!warnings.empty() || WarningCount(d) != warnings_before) {
      std::ostringstream msg;
      msg << "dynamic mode: MuJoCo warning at robot time " << t + dt << " s of the trajectory: "
          << (warnings.empty() ? std::string("(counted in mjData.warning)") : warnings.front())
          << " (MuJoCo resets the state on bad values: the run cannot continue)";
      return stop(msg.str());
    }
  }
}

}  // namespace shapeprobe::sim
