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

constexpr double kTimeSlack = 1e-12;  // [-] relative roundoff allowed in the overlap invariant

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
  for (size_t i = 0; i + 1 < times_.size(); ++i) starts_.push_back(times_[i]);
  CheckInvariants();
}

JointTrajectory::JointTrajectory(std::vector<Eigen::VectorXd> vertices, std::vector<double> times,
                                 std::vector<double> starts)
    : vertices_(std::move(vertices)), times_(std::move(times)), starts_(std::move(starts)) {
  CheckInvariants();
}

void JointTrajectory::CheckInvariants() const {
  if (vertices_.empty() || vertices_.size() != times_.size()) {
    Fail(std::to_string(vertices_.size()) + " vertices and " + std::to_string(times_.size()) + " times");
  }
  if (times_[0] != 0.0) Fail("the first vertex is not at time 0");
  if (starts_.size() + 1 != times_.size()) {
    Fail(std::to_string(starts_.size()) + " segment starts for " + std::to_string(times_.size()) + " vertices");
  }
  for (size_t i = 0; i < vertices_.size(); ++i) {
    if (vertices_[i].size() != vertices_[0].size()) Fail("vertex " + std::to_string(i) + " has another size");
    if (i > 0 && !(times_[i] >= times_[i - 1])) Fail("times decrease at vertex " + std::to_string(i));
  }
  for (size_t i = 0; i < starts_.size(); ++i) {
    const double half = 0.5 * (times_[i + 1] - starts_[i]);
    const double slack = kTimeSlack * (1.0 + std::abs(times_[i]));  // roundoff of the start times
    if (!(starts_[i] <= times_[i + 1]) || !(starts_[i] >= times_[i] - half - slack) ||
        (i > 0 && !(starts_[i] >= starts_[i - 1]))) {
      Fail("segment " + std::to_string(i) + " starts at " + std::to_string(starts_[i]) + " s, outside [" +
           std::to_string(times_[i] - half) + ", " + std::to_string(times_[i + 1]) + "]");
    }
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
  // Segments before the first unfinished one i are complete (times are non-decreasing): q = vertex i plus
  // the running segments from i on (starts are non-decreasing).
  const int i = SegmentAt(t);
  const int first = t >= times_[i + 1] ? i + 1 : i;  // at vertex i + 1 exactly: start from it
  out.q = vertices_[first];
  for (int j = first; j < static_cast<int>(starts_.size()) && starts_[j] < t; ++j) {
    const double T = times_[j + 1] - starts_[j];
    if (!(T > 0.0)) continue;  // a zero-length segment
    const double u = std::clamp((t - starts_[j]) / T, 0.0, 1.0);
    const double u2 = u * u, u3 = u2 * u;
    const double s = u3 * (10.0 - 15.0 * u + 6.0 * u2);
    const double ds = 30.0 * u2 * (1.0 - 2.0 * u + u2) / T;
    const double dds = 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2) / (T * T);
    const Eigen::VectorXd delta = vertices_[j + 1] - vertices_[j];
    out.q += s * delta;
    out.qd += ds * delta;
    out.qdd += dds * delta;
  }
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

namespace {

double PointSegmentDistance(const Eigen::VectorXd& p, const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  const Eigen::VectorXd d = b - a;
  const double dd = d.squaredNorm();
  const double u = dd > 0.0 ? std::clamp((p - a).dot(d) / dd, 0.0, 1.0) : 0.0;
  return (p - (a + u * d)).norm();
}

// Corner blending: the largest overlap tried first is half the shorter segment; each rejection halves it,
// this many times, before the corner is left at rest.
constexpr int kBlendHalvings = 6;

}  // namespace

JointTrajectory TimeParameterizeBlended(const std::vector<Eigen::VectorXd>& path, const JointLimits& limits,
                                        double max_deviation, double check_step) {
  if (!(max_deviation >= 0.0) || !std::isfinite(max_deviation) || !(check_step > 0.0)) {
    std::ostringstream msg;
    msg << "TimeParameterizeBlended: max_deviation = " << max_deviation << " (allowed: >= 0), check_step = "
        << check_step << " (allowed: > 0 [s])";
    throw std::invalid_argument(msg.str());
  }
  const JointTrajectory rest = TimeParameterize(path, limits);
  const int segments = static_cast<int>(path.size()) - 1;
  if (max_deviation == 0.0 || segments < 2) return rest;
  std::vector<double> durations(segments);
  for (int i = 0; i < segments; ++i) durations[i] = rest.times()[i + 1] - rest.times()[i];
  const int n = limits.size();
  // Corner c (at vertex c + 1) overlaps segment c's end with segment c + 1's start by w: on the window, only
  // these two run (each overlap is at most half of either segment), so the corner is checked alone on the
  // two-segment trajectory path[c .. c + 2].
  std::vector<double> overlap(segments - 1, 0.0);
  for (int c = 0; c + 1 < segments; ++c) {
    const double Ta = durations[c], Tb = durations[c + 1];
    if (!(Ta > 0.0) || !(Tb > 0.0)) continue;
    double w = 0.5 * std::min(Ta, Tb);
    for (int k = 0; k <= kBlendHalvings; ++k, w *= 0.5) {
      const JointTrajectory pair({path[c], path[c + 1], path[c + 2]}, {0.0, Ta, Ta + Tb - w}, {0.0, Ta - w});
      bool ok = true;
      for (double t = Ta - w; t <= Ta + check_step && ok; t += check_step) {
        const JointState ref = pair.Sample(std::min(t, Ta));
        for (int j = 0; j < n && ok; ++j) {
          ok = std::abs(ref.qd[j]) <= limits.velocity[j] && std::abs(ref.qdd[j]) <= limits.acceleration[j];
        }
        ok = ok && std::min(PointSegmentDistance(ref.q, path[c], path[c + 1]),
                            PointSegmentDistance(ref.q, path[c + 1], path[c + 2])) <= max_deviation;
      }
      if (ok) {
        overlap[c] = w;
        break;
      }
    }
  }
  std::vector<double> times{0.0}, starts;
  for (int i = 0; i < segments; ++i) {
    const double start = i == 0 ? 0.0 : times.back() - overlap[i - 1];
    starts.push_back(start);
    times.push_back(start + durations[i]);
  }
  return JointTrajectory(path, std::move(times), std::move(starts));
}

JointTrajectory Reorientation(const Eigen::VectorXd& from, const Eigen::VectorXd& to, const JointLimits& limits) {
  return TimeParameterize({from, to}, limits);
}

}  // namespace shapeprobe::controllers
