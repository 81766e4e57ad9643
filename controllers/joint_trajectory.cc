#include "controllers/joint_trajectory.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <string>

namespace shapeprobe::controllers {
namespace {

[[noreturn]] void Fail(const std::string& what) {
  std::fprintf(stderr, "shapeprobe internal error (controllers/joint_trajectory): %s\n", what.c_str());
  std::abort();
}

void CheckLimit(const Eigen::VectorXd& v, const char* field) {
  for (int j = 0; j < v.size(); ++j) {
    if (!(v[j] > 0.0) || !std::isfinite(v[j])) {
      std::ostringstream msg;
      msg << "JointLimits." << field << "[" << j << "] = " << v[j] << " (allowed: > 0 and finite)";
      throw std::invalid_argument(msg.str());
    }
  }
}

void CheckVertex(const Eigen::VectorXd& q, int dof, size_t index) {
  if (q.size() != dof || !q.allFinite()) {
    std::ostringstream msg;
    msg << "joint path vertex " << index << " has " << q.size() << " values" << (q.allFinite() ? "" : ", not all finite")
        << " (allowed: " << dof << " finite values, one per joint)";
    throw std::invalid_argument(msg.str());
  }
}

}  // namespace

void JointLimits::Validate() const {
  if (velocity.size() == 0 || velocity.size() != acceleration.size()) {
    throw std::invalid_argument("JointLimits: " + std::to_string(velocity.size()) + " velocity and " +
                                std::to_string(acceleration.size()) +
                                " acceleration limits (allowed: the same number, at least one)");
  }
  CheckLimit(velocity, "velocity");
  CheckLimit(acceleration, "acceleration");
}

JointTrajectory::JointTrajectory(std::vector<Eigen::VectorXd> vertices, std::vector<double> times)
    : vertices_(std::move(vertices)), times_(std::move(times)) {
  CheckInvariants();
}

void JointTrajectory::CheckInvariants() const {
  if (vertices_.empty() || vertices_.size() != times_.size()) {
    Fail(std::to_string(vertices_.size()) + " vertices and " + std::to_string(times_.size()) + " times");
  }
  if (times_[0] != 0.0) Fail("the first vertex is not at time 0");
  for (size_t i = 0; i < vertices_.size(); ++i) {
    if (vertices_[i].size() != vertices_[0].size()) Fail("vertex " + std::to_string(i) + " has another size");
    if (i > 0 && !(times_[i] >= times_[i - 1])) Fail("times decrease at vertex " + std::to_string(i));
  }
}

int JointTrajectory::SegmentAt(double t) const {
  const int segments = static_cast<int>(times_.size()) - 1;
  if (segments <= 0) return 0;
  // First segment whose end time is >= t.
  const auto it = std::lower_bound(times_.begin() + 1, times_.end(), t);
  return std::clamp(static_cast<int>(it - times_.begin()) - 1, 0, segments - 1);
}

JointState JointTrajectory::Sample(double t) const {
  const int n = dof();
  JointState out{vertices_.back(), Eigen::VectorXd::Zero(n), Eigen::VectorXd::Zero(n)};
  if (vertices_.size() == 1 || t >= duration()) return out;
  if (t <= 0.0) {
    out.q = vertices_.front();
    return out;
  }
  const int i = SegmentAt(t);
  const double T = times_[i + 1] - times_[i];
  if (!(T > 0.0)) {  // a zero-length segment: at rest on its (equal) vertices
    out.q = vertices_[i + 1];
    return out;
  }
  const double u = std::clamp((t - times_[i]) / T, 0.0, 1.0);
  const double u2 = u * u, u3 = u2 * u;
  const double s = u3 * (10.0 - 15.0 * u + 6.0 * u2);
  const double ds = 30.0 * u2 * (1.0 - 2.0 * u + u2) / T;
  const double dds = 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2) / (T * T);
  const Eigen::VectorXd delta = vertices_[i + 1] - vertices_[i];
  out.q = u >= 1.0 ? vertices_[i + 1] : Eigen::VectorXd(vertices_[i] + s * delta);
  out.qd = ds * delta;
  out.qdd = dds * delta;
  return out;
}

JointTrajectory TimeParameterize(const std::vector<Eigen::VectorXd>& path, const JointLimits& limits) {
  limits.Validate();
  if (path.empty()) throw std::invalid_argument("TimeParameterize: empty joint path (allowed: at least one vertex)");
  const int n = limits.size();
  std::vector<double> times{0.0};
  CheckVertex(path[0], n, 0);
  for (size_t i = 1; i < path.size(); ++i) {
    CheckVertex(path[i], n, i);
    double T = 0.0;
    for (int j = 0; j < n; ++j) {
      const double d = std::abs(path[i][j] - path[i - 1][j]);
      T = std::max({T, kMinimumJerkPeakVelocity * d / limits.velocity[j],
                    std::sqrt(kMinimumJerkPeakAcceleration * d / limits.acceleration[j])});
    }
    times.push_back(times.back() + T);
  }
  return JointTrajectory(path, std::move(times));
}

JointTrajectory Reorientation(const Eigen::VectorXd& from, const Eigen::VectorXd& to, const JointLimits& limits) {
  return TimeParameterize({from, to}, limits);
}

}  // namespace shapeprobe::controllers
