#include "sim/analytic_device.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

namespace shapeprobe::sim {
namespace {

constexpr double kHitRelTolerance = 1e-12;   // [-] hit distance vs closed form, relative to the distance
constexpr double kOnSurfaceTolerance = 1e-10;  // [m] |f| / |grad f| at a reported hit
constexpr double kStopTolerance = 1e-9;        // [m] stop point of a blocked move vs the contact point
constexpr double kLengthTolerance = 1e-12;     // [m] accounted path length
constexpr double kDistanceTolerance = 1e-8;    // [m] DistanceEstimate vs closed-form distance

ShapeSpec Expr(const std::string& expr, std::vector<std::pair<std::string, double>> params = {}) {
  ShapeSpec spec;
  spec.expr = expr;
  spec.params = std::move(params);
  spec.where = "test.yaml:1:1";
  return spec;
}

ShapeSpec Ball(const Vec3& c, double radius) {
  return Expr("(x-cx)^2+(y-cy)^2+(z-cz)^2-rr", {{"cx", c.x()}, {"cy", c.y()}, {"cz", c.z()}, {"rr", radius * radius}});
}

ShapeSpec Combine(ShapeSpec::Op op, std::vector<ShapeSpec> children, double k = 0.1) {
  ShapeSpec spec;
  spec.op = op;
  spec.children = std::move(children);
  spec.k = k;
  spec.where = "test.yaml:2:1";
  return spec;
}

ShapeSpec Torus() { return Expr("(x^2+y^2+z^2+R^2-r^2)^2-4*R^2*(x^2+y^2)", {{"R", 1.0}, {"r", 0.4}}); }

AnalyticDevice MakeDevice(const ShapeSpec& spec, double feature_size, double head_radius = 0.0,
                          double max_range = 10.0) {
  AnalyticDeviceOptions options;
  options.max_range = max_range;
  options.head_radius = head_radius;
  options.feature_size = feature_size;
  return AnalyticDevice(ImplicitShape::Compile(spec), options);
}

// First hit of the ray o + t d (|d| = 1) on the sphere |p - c| = r, or -1.
double SphereHit(const Vec3& o, const Vec3& d, const Vec3& c, double r) {
  const Vec3 oc = o - c;
  const double b = oc.dot(d);
  const double disc = b * b - (oc.squaredNorm() - r * r);
  if (disc < 0.0) return -1.0;
  const double t = -b - std::sqrt(disc);
  return t >= 0.0 ? t : -1.0;
}

double Residual(const ImplicitShape& shape, const Vec3& p) { return std::abs(shape.Value(p)) / shape.Gradient(p).norm(); }

TEST(AnalyticDevice, OptionsAreValidated) {
  auto shape = ImplicitShape::Compile(Ball(Vec3::Zero(), 1.0));
  AnalyticDeviceOptions bad;
  bad.feature_size = 0.0;
  try {
    AnalyticDevice device(shape, bad);
    FAIL() << "feature_size 0 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("feature_size"), std::string::npos) << e.what();
  }
  bad = AnalyticDeviceOptions{};
  bad.head_radius = -1.0;
  EXPECT_THROW(AnalyticDevice(shape, bad), std::invalid_argument);
  EXPECT_THROW(AnalyticDevice(nullptr, AnalyticDeviceOptions{}), std::invalid_argument);
}

TEST(AnalyticDevice, SphereHitsMatchClosedForm) {
  AnalyticDevice device = MakeDevice(Ball(Vec3::Zero(), 1.0), 0.5);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> normal;
  int hits = 0;
  for (int i = 0; i < 300; ++i) {
    const Vec3 origin = 3.0 * Vec3(normal(rng), normal(rng), normal(rng)).normalized();
    // Aim at a random point of the ball of radius 1.2: some rays miss, some hit near the silhouette.
    const Vec3 target = 1.2 * std::cbrt(std::uniform_real_distribution<double>(0, 1)(rng)) *
                        Vec3(normal(rng), normal(rng), normal(rng)).normalized();
    const Vec3 dir = (target - origin).normalized();
    const double expected = SphereHit(origin, dir, Vec3::Zero(), 1.0);
    const double miss_distance = (origin - origin.dot(dir) * dir).norm() - 1.0;  // > 0: the line misses
    if (std::abs(miss_distance) < 1e-9) continue;  // tangent to rounding: either answer is right
    device.Reset(origin);
    const RayHit hit = device.Cast(dir);
    ASSERT_EQ(hit.hit, expected >= 0.0) << "ray " << i << " miss distance " << miss_distance;
    if (!hit.hit) continue;
    ++hits;
    EXPECT_NEAR(hit.distance, expected, kHitRelTolerance * expected) << "ray " << i;
    EXPECT_EQ(hit.point, origin + hit.distance * dir);
  }
  EXPECT_GT(hits, 100);
}

TEST(AnalyticDevice, TorusHoleIsMissedAndInnerWallHit) {
  AnalyticDevice device = MakeDevice(Torus(), 0.4);
  device.Reset(Vec3(0, 0, 3));
  EXPECT_FALSE(device.Cast(Vec3(0, 0, -1)).hit);  // straight through the hole

  device.Reset(Vec3::Zero());  // the centre of the hole is free
  RayHit hit = device.Cast(Vec3(1, 0, 0));
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.distance, 0.6, kHitRelTolerance * 0.6);

  device.Reset(Vec3(-3, 0, 0));
  hit = device.Cast(Vec3(1, 0, 0));
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.distance, 1.6, kHitRelTolerance * 1.6);

  device.Reset(Vec3(1, 0, 3));
  hit = device.Cast(Vec3(0, 0, -1));
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.distance, 2.6, kHitRelTolerance * 2.6);

  // Along the diagonal of the xy plane, through the hole, the first hit is the inner wall at rho = 0.6.
  device.Reset(Vec3(-2, -2, 0));
  hit = device.Cast(Vec3(1, 1, 0).normalized());
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.distance, 2.0 * std::sqrt(2.0) - 1.4, kHitRelTolerance * 2.0);
}

// Brute force: dense sampling of f along random rays never finds a crossing before the reported hit.
TEST(AnalyticDevice, TorusFirstHitAgreesWithDenseSampling) {
  AnalyticDevice device = MakeDevice(Torus(), 0.4, 0.0, 5.0);
  const ImplicitShape& shape = device.shape();
  constexpr double kDenseStep = 2e-3;  // [m]
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  std::normal_distribution<double> normal;
  int hits = 0;
  for (int i = 0; i < 100; ++i) {
    const Vec3 origin = 2.5 * Vec3(normal(rng), normal(rng), normal(rng)).normalized();
    const Vec3 dir = (Vec3(u(rng), u(rng), 0.3 * u(rng)) - origin).normalized();
    double dense = -1.0;
    for (double t = 0.0; t <= 5.0; t += kDenseStep) {
      if (shape.Value(origin + t * dir) <= 0.0) {
        dense = t;
        break;
      }
    }
    device.Reset(origin);
    const RayHit hit = device.Cast(dir);
    if (dense >= 0.0) {
      ASSERT_TRUE(hit.hit) << "ray " << i;
      EXPECT_LE(hit.distance, dense) << "ray " << i;
    }
    if (hit.hit) {
      ++hits;
      EXPECT_LT(Residual(shape, hit.point), kOnSurfaceTolerance) << "ray " << i;
      for (double t = 0.0; t < hit.distance - kDenseStep; t += kDenseStep) {
        ASSERT_GT(shape.Value(origin + t * dir), 0.0) << "ray " << i << " crosses before its hit";
      }
    }
  }
  EXPECT_GT(hits, 40);
}

TEST(AnalyticDevice, GrazingRayIsCaughtAndNearMissIsNot) {
  AnalyticDevice device = MakeDevice(Ball(Vec3::Zero(), 1.0), 0.5);
  constexpr double kOffset = 1e-6;  // [m] inside / outside the silhouette
  device.Reset(Vec3(-3, 1.0 - kOffset, 0));
  const RayHit hit = device.Cast(Vec3(1, 0, 0));
  ASSERT_TRUE(hit.hit);
  const double expected = 3.0 - std::sqrt(1.0 - (1.0 - kOffset) * (1.0 - kOffset));
  EXPECT_NEAR(hit.distance, expected, kHitRelTolerance * expected);
  device.Reset(Vec3(-3, 1.0 + kOffset, 0));
  EXPECT_FALSE(device.Cast(Vec3(1, 0, 0)).hit);
}

TEST(AnalyticDevice, ThinCrossingOfSmallBallIsCaught) {
  constexpr double kFeature = 0.2;             // [m]
  constexpr double kRadius = kFeature / 2.0;   // [m] the small ball
  const Vec3 centre(0.3, -0.2, 0.1);
  AnalyticDevice device = MakeDevice(Ball(centre, kRadius), kFeature);
  constexpr double kOffset = kRadius * (1.0 - 1e-5);  // [m] from the centre: a chord of ~0.009 kRadius
  const double chord = 2.0 * std::sqrt(kRadius * kRadius - kOffset * kOffset);
  ASSERT_LT(chord, device.march_step() / 10.0);  // plain marching would step over it
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> start(-2.0, -1.0);
  for (int i = 0; i < 50; ++i) {
    // Varying start points move the chord to every phase of the march.
    const Vec3 origin = centre + Vec3(start(rng), kOffset, 0.0);
    device.Reset(origin);
    const RayHit hit = device.Cast(Vec3(1, 0, 0));
    ASSERT_TRUE(hit.hit) << "start " << origin.transpose();
    const double expected = SphereHit(origin, Vec3(1, 0, 0), centre, kRadius);
    EXPECT_NEAR(hit.distance, expected, kHitRelTolerance * expected);
    EXPECT_TRUE(device.SegmentCrossesSurface(origin, origin + Vec3(3, 0, 0)));
  }
}

TEST(AnalyticDevice, FirstOfTwoCrossingsIsReported) {
  // A small ball in front of a big one: the ray clips the small one first.
  constexpr double kFeature = 0.2;  // [m]
  const ShapeSpec spec = Combine(ShapeSpec::Op::kUnion, {Ball(Vec3(0, 0.099, 0), 0.1), Ball(Vec3(2, 0, 0), 1.0)});
  AnalyticDevice device = MakeDevice(spec, kFeature);
  device.Reset(Vec3(-1, 0, 0));
  const RayHit hit = device.Cast(Vec3(1, 0, 0));
  ASSERT_TRUE(hit.hit);
  const double expected = SphereHit(Vec3(-1, 0, 0), Vec3(1, 0, 0), Vec3(0, 0.099, 0), 0.1);
  EXPECT_NEAR(hit.distance, expected, kHitRelTolerance * expected);
}

TEST(AnalyticDevice, CastFromInsideOrOnSurfaceReportsDistanceZero) {
  AnalyticDevice device = MakeDevice(Ball(Vec3::Zero(), 1.0), 0.5);
  device.Reset(Vec3(0.2, 0, 0));
  RayHit hit = device.Cast(Vec3(1, 0, 0));
  EXPECT_TRUE(hit.hit);
  EXPECT_EQ(hit.distance, 0.0);
  EXPECT_EQ(hit.point, Vec3(0.2, 0, 0));
  device.Reset(Vec3(1, 0, 0));  // exactly on S
  hit = device.Cast(Vec3(1, 0, 0));
  EXPECT_TRUE(hit.hit);
  EXPECT_EQ(hit.distance, 0.0);
  EXPECT_EQ(device.stats().faulty_casts, 2);
  EXPECT_EQ(device.stats().casts, 2);
}

TEST(AnalyticDevice, MaxRangeLimitsHits) {
  AnalyticDevice device = MakeDevice(Ball(Vec3::Zero(), 1.0), 0.5, 0.0, 1.5);
  device.Reset(Vec3(-3, 0, 0));
  EXPECT_FALSE(device.Cast(Vec3(1, 0, 0)).hit);  // S is 2 away
  device.Reset(Vec3(-2.4, 0, 0));
  const RayHit hit = device.Cast(Vec3(1, 0, 0));
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.distance, 1.4, kHitRelTolerance * 1.4);
}

TEST(AnalyticDevice, MoveAcrossSphereStopsBeforeContact) {
  AnalyticDevice device = MakeDevice(Ball(Vec3::Zero(), 1.0), 0.5);
  device.Reset(Vec3(-3, 2, 0));
  const MoveReport report = device.Move({Vec3(-3, 2, 0), Vec3(-3, 0, 0), Vec3(3, 0, 0)});
  EXPECT_FALSE(report.ok);
  EXPECT_NE(report.message.find("contact with S at (-1"), std::string::npos) << report.message;
  EXPECT_NE(report.message.find("on segment 1"), std::string::npos) << report.message;
  EXPECT_NEAR((device.position() - Vec3(-1, 0, 0)).norm(), 0.0, kStopTolerance);
  EXPECT_GT(device.shape().Value(device.position()), 0.0);  // the stop point is free
  EXPECT_EQ(device.stats().contacts, 1);
  EXPECT_EQ(device.stats().segments, 2);
  EXPECT_NEAR(device.stats().length, 4.0, kStopTolerance);
}

TEST(AnalyticDevice, MoveStartingInsideIsRefused) {
  AnalyticDevice device = MakeDevice(Ball(Vec3::Zero(), 1.0), 0.5);
  device.Reset(Vec3::Zero());
  const MoveReport report = device.Move({Vec3::Zero(), Vec3(3, 0, 0)});
  EXPECT_FALSE(report.ok);
  EXPECT_EQ(device.position(), Vec3::Zero());
  EXPECT_EQ(device.stats().length, 0.0);
}

TEST(AnalyticDevice, GrazingMoveIsStoppedForPointProbe) {
  AnalyticDevice device = MakeDevice(Ball(Vec3::Zero(), 1.0), 0.5);
  device.Reset(Vec3(-3, 1.0 - 1e-7, 0));
  EXPECT_FALSE(device.Move({Vec3(-3, 1.0 - 1e-7, 0), Vec3(3, 1.0 - 1e-7, 0)}).ok);
  device.Reset(Vec3(-3, 1.0 + 1e-7, 0));
  EXPECT_TRUE(device.Move({Vec3(-3, 1.0 + 1e-7, 0), Vec3(3, 1.0 + 1e-7, 0)}).ok);
}

// A head's moves far from S are certified by interval bounds where the shape has them (the quadric ball),
// checked by distance steps where it has not (the same ball with a sine, which Bound does not enclose): the
// same outcomes, the stop before the closest approach included, and the steps measure every approach within
// 2.5 head radii.
TEST(AnalyticDevice, HeadMovesFarFromSAreCertifiedByIntervalBounds) {
  constexpr double kHead = 0.1;
  AnalyticDevice bounded = MakeDevice(Ball(Vec3::Zero(), 1.0), 0.5, kHead);
  AnalyticDevice stepped = MakeDevice(Expr("x^2+y^2+z^2-1+0*sin(x)", {}), 0.5, kHead);
  for (AnalyticDevice* device : {&bounded, &stepped}) {
    const double y_far = 1.0 + 2.0 * kHead;  // within 2.5 radii: measured
    device->Reset(Vec3(-3, y_far, 0));
    EXPECT_TRUE(device->Move({Vec3(-3, y_far, 0), Vec3(3, y_far, 0), Vec3(3, 3, 0)}).ok);
    EXPECT_NEAR(device->stats().min_clearance, 2.0 * kHead, 3e-3 * kHead);
    const double y_close = 1.0 + 0.5 * kHead;
    device->Reset(Vec3(-3, y_close, 0));
    const MoveReport report = device->Move({Vec3(-3, y_close, 0), Vec3(3, y_close, 0)});
    EXPECT_FALSE(report.ok);
    EXPECT_LT(device->position().x(), 0.0);
    EXPECT_GT(device->position().norm() - 1.0, kHead);
    EXPECT_EQ(device->stats().contacts, 1);
  }
  EXPECT_GT(bounded.stats().head_stretches_certified, 0);
  EXPECT_EQ(stepped.stats().head_stretches_certified, 0);
  EXPECT_NEAR(bounded.position().x(), stepped.position().x(), 0.5 * kHead);
}

TEST(AnalyticDevice, HeadPassingCloserThanItsRadiusIsStopped) {
  constexpr double kHead = 0.1;  // [m]
  AnalyticDevice device = MakeDevice(Ball(Vec3::Zero(), 1.0), 0.5, kHead);
  // The centre passes at 0.5 r from S: the head would hit.
  const double y_close = 1.0 + 0.5 * kHead;
  device.Reset(Vec3(-3, y_close, 0));
  const MoveReport report = device.Move({Vec3(-3, y_close, 0), Vec3(3, y_close, 0)});
  EXPECT_FALSE(report.ok);
  EXPECT_NE(report.message.find("segment 0"), std::string::npos) << report.message;
  // Stopped where the head still clears S, before the centre's closest approach.
  EXPECT_LT(device.position().x(), 0.0);
  EXPECT_GT(device.position().norm() - 1.0, kHead);
  EXPECT_EQ(device.stats().contacts, 1);

  // At 1.5 r the same move is free, and the clearance seen is the closest approach.
  device.ResetStatistics();
  const double y_far = 1.0 + 1.5 * kHead;
  device.Reset(Vec3(-3, y_far, 0));
  EXPECT_TRUE(device.Move({Vec3(-3, y_far, 0), Vec3(3, y_far, 0)}).ok);
  EXPECT_EQ(device.position(), Vec3(3, y_far, 0));
  // Samples are at most r/2 apart, so the closest approach is missed by at most (r/4)^2 / (2 * 1.15).
  EXPECT_NEAR(device.stats().min_clearance, 1.5 * kHead, 3e-3 * kHead);
  EXPECT_GE(device.stats().min_clearance, 1.5 * kHead - kDistanceTolerance);
}

// A head moving straight into S is stopped by its guard, however the crossing's bracket converged: from
// Omega's boundary to (almost) the centre of the unit sphere, the last point known free lay at 0.375 and the
// crossing at 0.5, and the head's test, which stopped at the former, let the move run into S (found by line
// casts for a head without their hops' rays).
TEST(AnalyticDevice, GuardStopsAHeadMovingStraightIntoS) {
  AnalyticDeviceOptions options;
  options.max_range = 3.2;
  options.head_radius = 0.01;
  options.guard = 0.005;
  options.feature_size = 1.0;
  options.object_bound = Omega{};
  options.object_bound->radius = 1.5;
  AnalyticDevice device(ImplicitShape::Compile(Expr("x^2+y^2+z^2-1")), options);
  const Vec3 a(-1.2369521098372158, 0.84721680502977614, -0.046617199019227507);
  const Vec3 b(-2.2204460492503131e-16, 2.2204460492503131e-16, -3.4694469519536142e-17);
  device.Reset(a);
  const MoveReport report = device.Move({a, b});
  EXPECT_TRUE(report.blocked) << report.message;
  EXPECT_EQ(device.stats().contacts, 0);
}

// A guard stops the same kind of move before any contact, free, where the head still keeps the guard's gap,
// and says so (MoveReport::blocked): the prober may turn back. Beyond the guard the move is free.
TEST(AnalyticDevice, GuardStopsAHeadBeforeContact) {
  constexpr double kHead = 0.1, kGuard = 0.05;  // [m]
  AnalyticDeviceOptions options;
  options.max_range = 10.0;
  options.head_radius = kHead;
  options.guard = kGuard;
  options.feature_size = 0.5;
  AnalyticDevice device(ImplicitShape::Compile(Ball(Vec3::Zero(), 1.0)), options);
  const double y_guarded = 1.0 + kHead + 0.5 * kGuard;  // within the guard, no contact
  device.Reset(Vec3(-3, y_guarded, 0));
  const MoveReport report = device.Move({Vec3(-3, y_guarded, 0), Vec3(3, y_guarded, 0)});
  EXPECT_FALSE(report.ok);
  EXPECT_TRUE(report.blocked) << report.message;
  EXPECT_LT(device.position().x(), 0.0);
  EXPECT_GT(device.position().norm() - 1.0, kHead + kGuard);
  EXPECT_EQ(device.stats().contacts, 0);
  EXPECT_EQ(device.stats().guarded_stops, 1);

  device.ResetStatistics();
  const double y_free = 1.0 + kHead + 1.5 * kGuard;
  device.Reset(Vec3(-3, y_free, 0));
  EXPECT_TRUE(device.Move({Vec3(-3, y_free, 0), Vec3(3, y_free, 0)}).ok);
  EXPECT_EQ(device.stats().guarded_stops, 0);

  options.guard = -1.0;
  EXPECT_THROW(AnalyticDevice(ImplicitShape::Compile(Ball(Vec3::Zero(), 1.0)), options), std::invalid_argument);
}

TEST(AnalyticDevice, FreeMoveIsAccounted) {
  AnalyticDevice device = MakeDevice(Torus(), 0.4);
  const Polyline path = {Vec3(0, 0, 2), Vec3(0, 0, 0), Vec3(0.3, 0, 0), Vec3(0.3, 0.3, 0)};
  device.Reset(path.front());
  const MoveReport report = device.Move(path);
  EXPECT_TRUE(report.ok) << report.message;
  EXPECT_EQ(device.position(), path.back());
  EXPECT_EQ(device.stats().moves, 1);
  EXPECT_EQ(device.stats().segments, 3);
  EXPECT_EQ(device.stats().contacts, 0);
  EXPECT_NEAR(device.stats().length, 2.6, kLengthTolerance);
  // The closest approach is the last point: its distance to the inner wall is 0.6 - |(0.3, 0.3)|.
  EXPECT_NEAR(device.stats().min_clearance, 0.6 - std::sqrt(0.18), kDistanceTolerance);
}

TEST(AnalyticDevice, SegmentCrossesSurfaceFindsAnyCrossing) {
  AnalyticDevice device = MakeDevice(Torus(), 0.4);
  EXPECT_FALSE(device.SegmentCrossesSurface(Vec3(0, 0, -2), Vec3(0, 0, 2)));      // through the hole
  EXPECT_TRUE(device.SegmentCrossesSurface(Vec3(0, 0, 0), Vec3(3, 0, 0)));        // inner wall
  EXPECT_TRUE(device.SegmentCrossesSurface(Vec3(1, 0, 0), Vec3(1, 0.1, 0)));      // inside
  EXPECT_TRUE(device.SegmentCrossesSurface(Vec3(1, 0, 0.4), Vec3(1, 0, 0.4)));    // a point on S
  EXPECT_FALSE(device.SegmentCrossesSurface(Vec3(-2, 0, 0.4 + 1e-7), Vec3(2, 0, 0.4 + 1e-7)));  // above
  EXPECT_TRUE(device.SegmentCrossesSurface(Vec3(-2, 0, 0.4 - 1e-7), Vec3(2, 0, 0.4 - 1e-7)));   // grazes
}

TEST(AnalyticDevice, DistanceEstimateMatchesClosedForm) {
  AnalyticDevice sphere = MakeDevice(Ball(Vec3::Zero(), 1.0), 0.5);
  EXPECT_NEAR(sphere.DistanceEstimate(Vec3(2, 0, 0)), 1.0, kDistanceTolerance);
  EXPECT_NEAR(sphere.DistanceEstimate(Vec3(0.3, 0.4, 0)), -0.5, kDistanceTolerance);
  AnalyticDevice torus = MakeDevice(Torus(), 0.4);
  EXPECT_NEAR(torus.DistanceEstimate(Vec3::Zero()), 0.6, kDistanceTolerance);  // grad f = 0 here
  // On the axis, Newton along the gradient runs off to infinity; the ray seeds find the inner wall.
  EXPECT_NEAR(torus.DistanceEstimate(Vec3(0, 0, 0.3)), std::hypot(1.0, 0.3) - 0.4, kDistanceTolerance);
  EXPECT_NEAR(torus.DistanceEstimate(Vec3(1, 0, 0)), -0.4, kDistanceTolerance);  // centre of the tube
  EXPECT_EQ(torus.DistanceEstimate(Vec3(50, 0, 0)), std::numeric_limits<double>::infinity());  // > max_range
}

TEST(AnalyticDevice, CombinationsBehave) {
  // Union of two balls with a gap: the gap is free, the outer sides are hit.
  const ShapeSpec left = Ball(Vec3(-0.8, 0, 0), 0.5), right = Ball(Vec3(0.8, 0, 0), 0.5);
  AnalyticDevice uni = MakeDevice(Combine(ShapeSpec::Op::kUnion, {left, right}), 0.3);
  uni.Reset(Vec3(-3, 0, 0));
  RayHit hit = uni.Cast(Vec3(1, 0, 0));
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.distance, 1.7, kHitRelTolerance * 1.7);
  uni.Reset(Vec3(0, 0, 3));
  EXPECT_FALSE(uni.Cast(Vec3(0, 0, -1)).hit);
  EXPECT_TRUE(uni.Move({Vec3(0, 0, 3), Vec3(0, 0, -3)}).ok);

  // Intersection of two unit balls centred at +-0.5: a lens from x = -0.5 to 0.5.
  AnalyticDevice lens = MakeDevice(
      Combine(ShapeSpec::Op::kIntersection, {Ball(Vec3(-0.5, 0, 0), 1.0), Ball(Vec3(0.5, 0, 0), 1.0)}), 0.3);
  lens.Reset(Vec3(-3, 0, 0));
  hit = lens.Cast(Vec3(1, 0, 0));
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.distance, 2.5, kHitRelTolerance * 2.5);
  lens.Reset(Vec3(0, 3, 0));
  hit = lens.Cast(Vec3(0, -1, 0));
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.distance, 3.0 - std::sqrt(0.75), kHitRelTolerance * 3.0);

  // Smooth union closes a gap of 0.1 that the plain union leaves open: at x = 0 both children equal
  // a = z^2 + 0.55^2 - 0.25, and the blend a - k log 2 vanishes at z^2 = k log 2 - 0.0525.
  constexpr double k = 0.1;
  const ShapeSpec l2 = Ball(Vec3(-0.55, 0, 0), 0.5), r2 = Ball(Vec3(0.55, 0, 0), 0.5);
  AnalyticDevice plain = MakeDevice(Combine(ShapeSpec::Op::kUnion, {l2, r2}), 0.08);
  AnalyticDevice blend = MakeDevice(Combine(ShapeSpec::Op::kSmoothUnion, {l2, r2}, k), 0.08);
  plain.Reset(Vec3(0, 0, 2));
  EXPECT_FALSE(plain.Cast(Vec3(0, 0, -1)).hit);
  blend.Reset(Vec3(0, 0, 2));
  hit = blend.Cast(Vec3(0, 0, -1));
  ASSERT_TRUE(hit.hit);
  const double expected = 2.0 - std::sqrt(k * std::log(2.0) - 0.0525);
  EXPECT_NEAR(hit.distance, expected, kHitRelTolerance * expected);
}

TEST(AnalyticDevice, ObjectBoundGivesSameHitsForFewerEvaluations) {
  const ShapeSpec spec = Torus();
  AnalyticDevice plain = MakeDevice(spec, 0.4, 0.0, 8.0);
  AnalyticDeviceOptions options = plain.options();
  Omega bound;
  bound.kind = Omega::Kind::kBox;
  bound.half_extent = Vec3(1.5, 1.5, 0.5);
  options.object_bound = bound;
  AnalyticDevice bounded(ImplicitShape::Compile(spec), options);
  std::mt19937_64 rng(8);
  std::normal_distribution<double> normal;
  for (int i = 0; i < 200; ++i) {
    const Vec3 origin = 3.0 * Vec3(normal(rng), normal(rng), normal(rng)).normalized();
    const Vec3 dir = (0.8 * Vec3(normal(rng), normal(rng), normal(rng)) - origin).normalized();
    plain.Reset(origin);
    bounded.Reset(origin);
    const RayHit a = plain.Cast(dir), b = bounded.Cast(dir);
    ASSERT_EQ(a.hit, b.hit) << "ray " << i;
    if (a.hit) {
      EXPECT_NEAR(a.distance, b.distance, kHitRelTolerance * a.distance) << "ray " << i;
    }
  }
  EXPECT_LT(bounded.shape().evaluations(), plain.shape().evaluations() / 2);

  // A bound that does not contain S (f < 0 where the ray enters it) is detected and the ray marched in full.
  options.object_bound->half_extent = Vec3(0.5, 0.5, 0.1);
  AnalyticDevice wrong(ImplicitShape::Compile(Ball(Vec3::Zero(), 1.0)), options);
  wrong.Reset(Vec3(-3, 0, 0));
  const RayHit hit = wrong.Cast(Vec3(1, 0, 0));
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.distance, 2.0, kHitRelTolerance * 2.0);
}

TEST(AnalyticDevice, HeadChecksOutsideObjectBoundAreCheapAndStillStrict) {
  constexpr double kHead = 0.1;  // [m]
  AnalyticDeviceOptions options;
  options.feature_size = 0.5;
  options.head_radius = kHead;
  Omega bound;
  bound.radius = 1.2;
  options.object_bound = bound;
  AnalyticDevice device(ImplicitShape::Compile(Ball(Vec3::Zero(), 1.0)), options);
  const Polyline far = {Vec3(-3, 2, 0), Vec3(3, 2, 0)};  // 2 from the centre, 0.8 outside the bound
  device.Reset(far.front());
  const uint64_t before = device.shape().evaluations();
  EXPECT_TRUE(device.Move(far).ok);
  EXPECT_LT(device.shape().evaluations() - before, 1000u);
  EXPECT_GE(device.stats().min_clearance, 0.8 - kDistanceTolerance);  // the bound's distance, <= the truth

  const double y_close = 1.0 + 0.5 * kHead;  // inside the bound: the distance estimate decides
  device.Reset(Vec3(-3, y_close, 0));
  EXPECT_FALSE(device.Move({Vec3(-3, y_close, 0), Vec3(3, y_close, 0)}).ok);
  EXPECT_GT(device.position().norm() - 1.0, kHead);
}

}  // namespace
}  // namespace shapeprobe::sim
