#include "sim/analytic_device.h"

#include "sim/scenario.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace shapeprobe::sim {

namespace {

// Golden-section search stops when its bracket is below this times (1 + t): f near a minimum is flat to
// second order, so a bracket of 1e-9 resolves the minimum value to ~1e-18 relative, below rounding.
constexpr double kGoldenTolerance = 1e-9;
constexpr double kInvPhi = 0.6180339887498949;  // 1 / golden ratio
constexpr int kMaxRefineIterations = 300;

std::string Format(const Vec3& p) {
  std::ostringstream s;
  s.precision(9);
  s << "(" << p.x() << "," << p.y() << "," << p.z() << ")";
  return s.str();
}

// Seeds of DistanceWithin: the 6 axis and 8 diagonal directions.
const std::array<Vec3, 14>& SeedDirections() {
  static const std::array<Vec3, 14> dirs = [] {
    std::array<Vec3, 14> d;
    int n = 0;
    for (int i = 0; i < 3; ++i) {
      d[n] = Vec3::Unit(i);
      d[n + 1] = -Vec3::Unit(i);
      n += 2;
    }
    for (int sx = -1; sx <= 1; sx += 2)
      for (int sy = -1; sy <= 1; sy += 2)
        for (int sz = -1; sz <= 1; sz += 2) d[n++] = Vec3(sx, sy, sz).normalized();
    return d;
  }();
  return dirs;
}

}  // namespace

void AnalyticDeviceOptions::Validate() const {
  auto fail = [](const char* field, double value, const char* allowed) {
    std::ostringstream msg;
    msg << "AnalyticDeviceOptions." << field << " = " << value << " (allowed: " << allowed << ")";
    throw std::invalid_argument(msg.str());
  };
  if (!(max_range > 0.0) || !std::isfinite(max_range)) fail("max_range", max_range, "finite, > 0 [m]");
  if (!(head_radius >= 0.0) || !std::isfinite(head_radius)) fail("head_radius", head_radius, "finite, >= 0 [m]");
  if (!(guard >= 0.0) || !std::isfinite(guard)) fail("guard", guard, "finite, >= 0 [m]");
  if (!(feature_size > 0.0) || !std::isfinite(feature_size)) {
    fail("feature_size", feature_size, "finite, > 0 [m]");
  }
  if (object_bound) {
    const double size = object_bound->kind == Omega::Kind::kBall ? object_bound->radius
                                                                 : object_bound->half_extent.minCoeff();
    if (!(size > 0.0) || !std::isfinite(size)) fail("object_bound (radius or smallest half extent)", size, "> 0 [m]");
  }
}

AnalyticDevice::AnalyticDevice(std::shared_ptr<const ImplicitShape> shape, const AnalyticDeviceOptions& options)
    : shape_(std::move(shape)), options_(options) {
  if (!shape_) throw std::invalid_argument("AnalyticDevice: null shape");
  options_.Validate();
  march_step_ = options_.feature_size / 8.0;
}

// First crossing along a line. Let g(t) = sign * f(o + t u); we want the smallest t in [0, t_max] with
// g(t) <= 0, given g(0) > 0.
//
// Why no crossing is skipped. Samples t_i = t_begin + i h with h <= feature_size / 8 ([t_begin, t_end] is
// [0, t_max], or its part inside object_bound; h divides it; one extra sample beyond t_end serves the last
// step). A crossing is either seen as a sign change between two samples, or it lies in a "dip" that starts
// and ends between samples: then g has a local minimum <= 0 at some t* while the samples around it are
// positive. Scale assumption: where g comes near zero, g is unimodal (decreasing, then increasing) on
// [t* - 2h, t* + 2h], i.e. the line sees no structure of f below feature_size / 4 -- for a surface of reach
// >= feature_size, two crossings closer than that would need the line to pass through a neck or a gap
// narrower than the reach. Under it, the sample nearest t* from either side is a discrete local minimum
// (g(t_{j-1}) >= g(t_j) <= g(t_{j+1}), the finite-difference form of a sign change of the directional
// derivative), and the window [t_{j-1}, t_{j+1}] contains t*. Golden-section search on that window (exact
// for unimodal g, kinks of a union or intersection included) finds a point with g <= 0 whenever min g <= 0:
// grazing rays and thin clips are caught however short their chord. Samples are processed in order and
// every earlier window was cleared, so the bracket found first holds the first crossing, and g is monotone
// on it, so the root in it is unique. Refinement: Illinois (regula falsi with halving of a stuck end), with a
// bisection step whenever three steps did not halve the bracket, down to kHitTolerance * (1 + t).
// True when sign * f > 0 at every point the golden-section search of FirstCrossing can evaluate on
// [t0, t1] of the line o + t u: the box of that piece, widened far beyond the rounding of o + t u.
bool AnalyticDevice::KeepsSign(const Vec3& o, const Vec3& u, double t0, double t1, double sign) const {
  const Vec3 a = o + t0 * u, b = o + t1 * u;
  const double pad = 1e-12 * (1.0 + o.cwiseAbs().maxCoeff() + std::max(std::abs(t0), std::abs(t1)));
  const Vec3 lo = a.cwiseMin(b) - Vec3::Constant(pad), hi = a.cwiseMax(b) + Vec3::Constant(pad);
  double f_lo = 0.0, f_hi = 0.0;
  if (!shape_->Bound(lo, hi, &f_lo, &f_hi)) return false;
  return sign > 0.0 ? f_lo > 0.0 : f_hi < 0.0;
}

std::optional<AnalyticDevice::Crossing> AnalyticDevice::FirstCrossing(const Vec3& o, const Vec3& u, double t_max,
                                                                      double sign, double* t_lowest) const {
  auto g = [&](double t) { return sign * shape_->Value(o + t * u); };
  const double g0 = g(0.0);
  if (t_lowest) *t_lowest = 0.0;
  if (!(g0 > 0.0)) return Crossing{0.0, 0.0, 0.0};
  if (!(t_max > 0.0)) return std::nullopt;

  double lowest = g0;
  auto note = [&](double t, double v) {
    if (t_lowest && t <= t_max && v < lowest) {
      lowest = v;
      *t_lowest = t;
    }
  };

  // Refines a bracket with g(a) > 0 and !(g(b) > 0).
  auto refine = [&](double a, double b) -> Crossing {
    double fa = g(a), fb = g(b);
    int side = 0;
    double mark = b - a;
    for (int it = 0; it < kMaxRefineIterations && b - a > kHitTolerance * (1.0 + std::abs(b)); ++it) {
      double t = 0.5 * (a + b);
      if (std::isfinite(fb) && fa != fb) t = (a * fb - b * fa) / (fb - fa);
      if (it % 3 == 2) {
        if (b - a > 0.5 * mark) t = 0.5 * (a + b);
        mark = b - a;
      }
      if (!(t > a && t < b)) t = 0.5 * (a + b);
      if (!(t > a && t < b)) break;  // a and b are adjacent doubles
      const double ft = g(t);
      if (ft > 0.0) {
        a = t;
        fa = ft;
        if (side == +1) fb *= 0.5;
        side = +1;
      } else {
        b = t;
        fb = ft;
        if (side == -1) fa *= 0.5;
        side = -1;
        if (ft == 0.0) break;
      }
    }
    const double ga = g(a), gb = g(b);
    const double best = (std::isfinite(gb) && std::abs(gb) <= std::abs(ga)) ? b : a;
    return Crossing{a, b, best};
  };

  // Golden-section minimisation of g on [lo, hi]; returns the first evaluated t with g(t) <= 0.
  auto dip = [&](double lo, double hi) -> std::optional<double> {
    double a = lo, b = hi;
    double c = b - kInvPhi * (b - a), d = a + kInvPhi * (b - a);
    double fc = g(c), fd = g(d);
    while (true) {
      if (!(fc > 0.0)) return c;
      if (!(fd > 0.0)) return d;
      if (b - a <= kGoldenTolerance * (1.0 + std::abs(b))) break;
      if (fc < fd) {
        b = d;
        d = c;
        fd = fc;
        c = b - kInvPhi * (b - a);
        fc = g(c);
      } else {
        a = c;
        c = d;
        fc = fd;
        d = a + kInvPhi * (b - a);
        fd = g(d);
      }
    }
    if (fc < fd) note(c, fc); else note(d, fd);
    return std::nullopt;
  };

  // A2: S lies inside object_bound, so only the part of the line inside it is marched. If f <= 0 where the
  // line enters the bound, the promise is broken: march the whole line instead.
  double t_begin = 0.0, t_end = t_max;
  if (options_.object_bound) {
    double t_in = 0.0, t_out = 0.0;
    if (!options_.object_bound->ClipLine(o, u, &t_in, &t_out) || t_out <= 0.0 || t_in >= t_max) {
      return std::nullopt;
    }
    t_begin = std::max(0.0, t_in);
    t_end = std::min(t_max, t_out);
    if (t_begin > 0.0 && !(g(t_begin) > 0.0)) {
      t_begin = 0.0;
      t_end = t_max;
    }
  }
  const double span = t_end - t_begin;
  const int n = std::max(1, static_cast<int>(std::ceil(span / march_step_)));
  const double h = span / n;
  double t_prev2 = t_begin, g_prev2 = std::numeric_limits<double>::infinity();  // virtual sample before
  double t_prev = t_begin, g_prev = t_begin > 0.0 ? g(t_begin) : g0;
  // The march's samples in batches of 2, 4, 8, then ImplicitShape::kBatch (Values: one dispatch of the
  // formula for all of a batch): a crossing near the start (a ray cast close to S) wastes few of them, a
  // long march (a free ray or move) is evaluated kBatch points at a time.
  constexpr int kBatch = ImplicitShape::kBatch;
  std::array<Vec3, kBatch> points;
  std::array<double, kBatch> values;
  int batch_first = 1, batch_size = 0, next_batch = 2;
  const auto sample_t = [&](int i) { return (i == n) ? t_end : t_begin + i * h; };
  for (int i = 1; i <= n + 1; ++i) {
    const double t = sample_t(i);
    if (i >= batch_first + batch_size) {
      batch_first = i;
      batch_size = std::min(next_batch, n + 2 - i);
      next_batch = std::min(2 * next_batch, kBatch);
      for (int k = 0; k < batch_size; ++k) points[k] = o + sample_t(i + k) * u;
      shape_->Values(points.data(), batch_size, values.data());
    }
    const double gi = sign * values[i - batch_first];
    note(t, gi);
    if (!(gi > 0.0)) {
      if (i > n) return std::nullopt;  // g(t_end) > 0, so this crossing lies beyond t_end
      return refine(t_prev, t);
    }
    // A discrete local minimum at t_prev: search its window, unless f keeps its sign on the window's box
    // (ImplicitShape::Bound), where the search would find nothing (it records nothing without t_lowest).
    if (g_prev <= g_prev2 && g_prev <= gi && !(t_lowest == nullptr && KeepsSign(o, u, t_prev2, t, sign))) {
      if (const std::optional<double> inside = dip(t_prev2, t)) {
        const Crossing c = refine(t_prev2, *inside);
        if (c.t_contact <= t_end) return c;
        return std::nullopt;
      }
    }
    t_prev2 = t_prev;
    g_prev2 = g_prev;
    t_prev = t;
    g_prev = gi;
  }
  return std::nullopt;
}

std::vector<std::pair<std::string, double>> AnalyticDevice::DoReport() const {
  return {{"analytic.contacts", static_cast<double>(stats_.contacts)},
          {"analytic.min_clearance", stats_.min_clearance},
          {"analytic.guarded_stops", static_cast<double>(stats_.guarded_stops)},
          {"analytic.casts", static_cast<double>(stats_.casts)},
          {"analytic.faulty_casts", static_cast<double>(stats_.faulty_casts)},
          {"analytic.motion_length", stats_.length}};
}

RayHit AnalyticDevice::DoCast(const Vec3& origin, const Vec3& dir) {
  ++stats_.casts;
  // Casting from inside or on S is a fault of the caller (the core only casts from free space): it is
  // reported as a hit at distance 0, which no genuine crossing produces (those have f(origin) > 0).
  if (!(shape_->Value(origin) > 0.0)) {
    ++stats_.faulty_casts;
    return RayHit{true, 0.0, origin};
  }
  const std::optional<Crossing> c = FirstCrossing(origin, dir, options_.max_range, +1.0);
  if (!c) return RayHit{};
  return RayHit{true, c->distance, origin + c->distance * dir};
}

bool AnalyticDevice::SegmentCrossesSurface(const Vec3& a, const Vec3& b) const {
  const double length = (b - a).norm();
  if (length == 0.0) return !(shape_->Value(a) > 0.0);
  return FirstCrossing(a, (b - a) / length, length, +1.0).has_value();
}

double AnalyticDevice::DistanceWithin(const Vec3& p, double range) const {
  const double f = shape_->Value(p);
  if (f == 0.0) return 0.0;
  const double sign = f > 0.0 ? 1.0 : -1.0;
  double best = std::numeric_limits<double>::infinity();
  Vec3 foot;
  if (shape_->FootPoint(p, p, &foot)) best = (p - foot).norm();
  for (const Vec3& u : SeedDirections()) {
    const double reach = std::min(range, best);
    const std::optional<Crossing> c = FirstCrossing(p, u, reach, sign);
    if (!c) continue;
    best = std::min(best, c->distance);
    if (shape_->FootPoint(p, p + c->distance * u, &foot)) best = std::min(best, (p - foot).norm());
  }
  return sign * best;
}

double AnalyticDevice::DistanceEstimate(const Vec3& p) const {
  const double d = DistanceWithin(p, options_.max_range);
  return std::abs(d) > options_.max_range ? std::copysign(std::numeric_limits<double>::infinity(), d) : d;
}

// Conservative advancement of the head along the segment: with d(t) the distance estimate at the head's
// centre, no point of S is within r of the centre on [t, t + d(t) - r] (distance is 1-Lipschitz), so the
// next check is at t + min(d - r, r / 2) (the cap bounds what an overestimated d could skip). Outside
// object_bound, the distance to the bound is a rigorous lower bound of d (S is inside), so it is used
// uncapped: travel on the standoff shell costs a few checks. Clearance within kHeadClearanceTolerance * r
// of r counts as contact, which also bounds the number of steps of a tangent pass.
// For a shape ImplicitShape::Bound encloses, a stretch of the segment is first certified whole when f > 0 on
// the box of every point within kHeadMeasured head radii of it (interval arithmetic: rigorous, where the
// steps' distance estimates are not; wider than the touch distance so that the steps still measure every
// approach closer than that, min_clearance); a stretch that is not is halved, down to kHeadStepStretch head
// radii, which the steps check from their start. The steps then run only near S.
std::optional<double> AnalyticDevice::HeadContact(const Vec3& a, const Vec3& u, double length) {
  const double r = options_.head_radius;
  const double touch = (r + options_.guard) * (1.0 + kHeadClearanceTolerance);
  const auto steps = [&](double t, double end) -> std::optional<double> {
    double last_safe = t;
    while (true) {
      const Vec3 p = a + t * u;
      const double outside = options_.object_bound ? options_.object_bound->SignedDistance(p) : 0.0;
      const bool far = outside > touch;
      const double d = far ? outside : DistanceWithin(p, 2.0 * r + options_.guard);
      stats_.min_clearance = std::min(stats_.min_clearance, d);
      if (!(d > touch)) return last_safe;
      last_safe = t;
      if (t >= end) return std::nullopt;
      t = std::min(end, t + (far ? d - r : std::min(d - r, 0.5 * r)));
    }
  };
  if (!shape_->Boundable()) return steps(0.0, length);
  const auto free = [&](double t0, double t1) {
    const Vec3 p = a + t0 * u, q = a + t1 * u;
    const double pad = 1e-12 * (1.0 + p.cwiseAbs().maxCoeff() + q.cwiseAbs().maxCoeff());
    const Vec3 widen = Vec3::Constant(std::max(touch, kHeadMeasured * r) + pad);
    double f_lo = 0.0, f_hi = 0.0;
    return shape_->Bound(p.cwiseMin(q) - widen, p.cwiseMax(q) + widen, &f_lo, &f_hi) && f_lo > 0.0;
  };
  // The stretches left, the next one last.
  std::vector<std::pair<double, double>>& pending = head_stretches_;
  pending.assign(1, {0.0, length});
  while (!pending.empty()) {
    const auto [t0, t1] = pending.back();
    pending.pop_back();
    if (free(t0, t1)) {
      ++stats_.head_stretches_certified;
      continue;
    }
    if (t1 - t0 > kHeadStepStretch * r) {
      const double mid = 0.5 * (t0 + t1);
      pending.emplace_back(mid, t1);
      pending.emplace_back(t0, mid);
      continue;
    }
    // t0 is safe: 0, or the end of a stretch certified or checked to its end.
    if (const std::optional<double> stop = steps(t0, t1)) return stop;
  }
  return std::nullopt;
}

MoveReport AnalyticDevice::DoMove(const Polyline& path, Vec3* reached) {
  ++stats_.moves;
  const double r = options_.head_radius;
  *reached = path.front();
  auto contact = [&](const std::string& what) {
    ++stats_.contacts;
    return MoveReport{false, what};
  };

  if (!(shape_->Value(path.front()) > 0.0)) {
    return contact("contact with S at " + Format(path.front()) + " at the start of the move");
  }
  for (size_t k = 0; k + 1 < path.size(); ++k) {
    const Vec3& a = path[k];
    const Vec3& b = path[k + 1];
    ++stats_.segments;
    const double length = (b - a).norm();
    if (length == 0.0) continue;
    const Vec3 u = (b - a) / length;
    double t_lowest = 0.0;
    const std::optional<Crossing> crossing = FirstCrossing(a, u, length, +1.0, &t_lowest);
    if (r > 0.0) {
      // Up to where the laser origin's path is known inside O: t_free is only known free, and may lie well
      // short of the crossing when the bracket converged from one side (a move from Omega's boundary to the
      // centre of the unit sphere: t_free 0.375, the crossing at 0.5), where the head's test stopped short
      // and the guard never saw S.
      const std::optional<double> stop = HeadContact(a, u, crossing ? crossing->t_contact : length);
      if (stop) {
        stats_.length += *stop;
        *reached = a + *stop * u;
        std::ostringstream msg;
        if (options_.guard > 0.0) {
          ++stats_.guarded_stops;
          msg << "guard: the head (radius " << r << ") would come within " << options_.guard << " of S after "
              << Format(*reached) << " on segment " << k;
          return MoveReport{false, msg.str(), true};
        }
        msg << "head of radius " << r << " within " << r << " of S near " << Format(*reached) << " on segment "
            << k;
        return contact(msg.str());
      }
    } else {
      // Clearance statistic, cheap on the hot path: well outside object_bound the distance to the bound (a
      // lower bound of the distance to S); near it (an anchor on the bound is at distance ~0 from it, which
      // says nothing of S) the estimate below.
      const Vec3 q = a + t_lowest * u;
      const double outside = options_.object_bound ? options_.object_bound->SignedDistance(q) : 0.0;
      double clearance = outside;
      if (!(outside >= 0.5 * options_.feature_size)) {
        // First-order estimate |f| / |grad f|; near S (below half the feature size, where the statistic
        // matters) refined to the distance to the lowest point's foot point; where the gradient vanishes (the
        // centre of a torus) the full estimate.
        const double f = shape_->Value(q);
        const double g = shape_->Gradient(q).norm();
        Vec3 foot;
        if (!(g > 1e-12 * (1.0 + std::abs(f)))) {
          clearance = std::abs(DistanceWithin(q, options_.feature_size));
        } else {
          clearance = std::abs(f) / g;
          if (clearance < 0.5 * options_.feature_size && shape_->FootPoint(q, q, &foot)) clearance = (q - foot).norm();
        }
      }
      stats_.min_clearance = std::min(stats_.min_clearance, clearance);
    }
    if (crossing) {
      stats_.length += crossing->t_free;
      *reached = a + crossing->t_free * u;
      return contact("contact with S at " + Format(a + crossing->distance * u) + " on segment " +
                     std::to_string(k));
    }
    stats_.length += length;
    *reached = b;
  }
  return MoveReport{};
}

AnalyticDeviceOptions AnalyticOptionsFor(const Scenario& scenario) {
  AnalyticDeviceOptions options;
  options.max_range = scenario.device.max_range > 0.0
                          ? scenario.device.max_range
                          : 2.0 * scenario.probe.omega.Inflated(scenario.probe.standoff).CircumRadius();
  options.head_radius = scenario.device.head_radius;
  options.guard = 0.5 * scenario.device.head_radius;
  options.feature_size = scenario.probe.epsilon_s;
  options.object_bound = scenario.probe.omega;
  return options;
}

}  // namespace shapeprobe::sim
