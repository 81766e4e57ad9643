#include "sim/implicit_shape.h"

#include <gtest/gtest.h>
#include <muParser.h>

#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>

#include "tests/support/surface_sampling.h"

namespace shapeprobe::sim {
namespace {

constexpr double kValueTolerance = 1e-12;     // [-] absolute, on unit-sized polynomial values
constexpr double kGradientTolerance = 1e-8;   // [-] absolute, central differences on unit-sized shapes
constexpr double kSurfaceTolerance = 1e-12;   // [m] distance of a projected point from S
constexpr double kFootTolerance = 1e-9;       // [m] foot point vs the closed-form closest point

ShapeSpec Expr(const std::string& expr, std::vector<std::pair<std::string, double>> params = {},
               const std::string& where = "shapes.yaml:1:1") {
  ShapeSpec spec;
  spec.op = ShapeSpec::Op::kExpr;
  spec.expr = expr;
  spec.params = std::move(params);
  spec.where = where;
  return spec;
}

ShapeSpec Combine(ShapeSpec::Op op, std::vector<ShapeSpec> children, double k = 0.1,
                  const std::string& where = "shapes.yaml:9:3") {
  ShapeSpec spec;
  spec.op = op;
  spec.children = std::move(children);
  spec.k = k;
  spec.where = where;
  return spec;
}

ShapeSpec Torus() {
  return Expr("(x^2+y^2+z^2+R^2-r^2)^2-4*R^2*(x^2+y^2)", {{"R", 1.0}, {"r", 0.4}});
}

std::string CompileError(const ShapeSpec& spec) {
  try {
    ImplicitShape::Compile(spec);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(ImplicitShape, UnknownVariableNamesWhereAndToken) {
  const std::string msg = CompileError(Expr("x^2 + w^2 - 1", {}, "objects.yaml:12:5"));
  EXPECT_EQ(msg.rfind("objects.yaml:12:5: ", 0), 0u) << msg;
  EXPECT_NE(msg.find("\"w\""), std::string::npos) << msg;
  EXPECT_NE(msg.find("x^2 + w^2 - 1"), std::string::npos) << msg;
}

TEST(ImplicitShape, SyntaxErrorNamesWhere) {
  const std::string msg = CompileError(Expr("x^2 + * y", {}, "objects.yaml:3:9"));
  EXPECT_EQ(msg.rfind("objects.yaml:3:9: ", 0), 0u) << msg;
  EXPECT_NE(CompileError(Expr("(x^2 + y", {}, "a.yaml:1:2")).find("a.yaml:1:2"), std::string::npos);
  EXPECT_NE(CompileError(Expr("x, y", {}, "a.yaml:1:3")).find("a.yaml:1:3"), std::string::npos);
  EXPECT_NE(CompileError(Expr("  ", {}, "a.yaml:1:4")).find("a.yaml:1:4"), std::string::npos);
}

TEST(ImplicitShape, ErrorInChildNamesTheChild) {
  const ShapeSpec spec = Combine(ShapeSpec::Op::kUnion,
                                 {Expr("x^2+y^2+z^2-1", {}, "u.yaml:4:7"), Expr("sin(q)", {}, "u.yaml:5:7")});
  const std::string msg = CompileError(spec);
  EXPECT_EQ(msg.rfind("u.yaml:5:7: ", 0), 0u) << msg;
}

TEST(ImplicitShape, BadParametersAndNodesAreRejected) {
  EXPECT_NE(CompileError(Expr("x-1", {{"x", 1.0}}, "p.yaml:2:2")).find("p.yaml:2:2"), std::string::npos);
  EXPECT_NE(CompileError(Expr("a-1", {{"a", 1.0}, {"a", 2.0}})).find("twice"), std::string::npos);
  EXPECT_NE(CompileError(Expr("a-1", {{"a", NAN}})).find("not finite"), std::string::npos);
  EXPECT_NE(CompileError(Combine(ShapeSpec::Op::kSmoothUnion, {Expr("x"), Expr("y")}, 0.0, "s.yaml:7:1"))
                .find("s.yaml:7:1"),
            std::string::npos);
  EXPECT_NE(CompileError(Combine(ShapeSpec::Op::kIntersection, {}, 0.1, "i.yaml:8:1")).find("i.yaml:8:1"),
            std::string::npos);
  // A parameter the expression never reads (a typo, or --set world.shape.params.Q=2) and muparser's
  // assignment ("x=2" was the constant 2, "(y=0)*0+x^2+y^2+z^2-1" a cylinder); comparisons stay allowed.
  const std::string unused = CompileError(Expr("x^2+y^2+z^2-a", {{"a", 1.0}, {"b", 2.0}}, "q.yaml:3:4"));
  EXPECT_EQ(unused.rfind("q.yaml:3:4: ", 0), 0u) << unused;
  EXPECT_NE(unused.find("parameter 'b' is not used"), std::string::npos) << unused;
  EXPECT_NE(CompileError(Expr("x=2")).find("'=' at character 2 assigns to a variable"), std::string::npos);
  EXPECT_NE(CompileError(Expr("(y=0)*0+x^2+y^2+z^2-1")).find("'=' at character 3"), std::string::npos);
  for (const char* ok : {"(x==1)*0+x^2-1", "(x<=1)*0+x^2-1", "(x>=1)*0+x^2-1", "(x!=1)*0+x^2-1"})
    EXPECT_EQ(CompileError(Expr(ok)), "") << ok;
  ShapeSpec leaf_with_children = Expr("x", {}, "l.yaml:1:1");
  leaf_with_children.children.push_back(Expr("y"));
  EXPECT_NE(CompileError(leaf_with_children).find("l.yaml:1:1"), std::string::npos);
}

TEST(ImplicitShape, SphereValuesAndGradient) {
  const auto sphere = ImplicitShape::Compile(Expr("x^2+y^2+z^2-1"));
  EXPECT_NEAR(sphere->Value(Vec3::Zero()), -1.0, kValueTolerance);
  EXPECT_NEAR(sphere->Value(Vec3(1, 0, 0)), 0.0, kValueTolerance);
  EXPECT_NEAR(sphere->Value(Vec3(0, 2, 0)), 3.0, kValueTolerance);
  const Vec3 g = sphere->Gradient(Vec3(0.6, 0.8, 0.0));
  EXPECT_NEAR((g - Vec3(1.2, 1.6, 0.0)).norm(), 0.0, kGradientTolerance);
}

TEST(ImplicitShape, TorusValuesUseParameters) {
  const auto torus = ImplicitShape::Compile(Torus());
  EXPECT_NEAR(torus->Value(Vec3(1.4, 0, 0)), 0.0, kValueTolerance);
  EXPECT_NEAR(torus->Value(Vec3(0, 0.6, 0)), 0.0, kValueTolerance);
  EXPECT_NEAR(torus->Value(Vec3(1, 0, 0.4)), 0.0, kValueTolerance);
  EXPECT_LT(torus->Value(Vec3(1, 0, 0)), 0.0);
  EXPECT_GT(torus->Value(Vec3(0, 0, 0)), 0.0);  // the hole
  // Closed form: f(p) = (|p|^2 + R^2 - r^2)^2 - 4 R^2 (x^2 + y^2).
  const Vec3 p(0.3, -0.7, 0.2);
  const double q = p.squaredNorm() + 1.0 - 0.16;
  EXPECT_NEAR(torus->Value(p), q * q - 4.0 * (p.x() * p.x() + p.y() * p.y()), kValueTolerance);
}

TEST(ImplicitShape, CombinationsMatchClosedForm) {
  const ShapeSpec a = Expr("(x-c)^2+y^2+z^2-0.25", {{"c", 0.4}});
  const ShapeSpec b = Expr("(x+c)^2+y^2+z^2-0.25", {{"c", 0.4}});
  const auto fa = ImplicitShape::Compile(a);
  const auto fb = ImplicitShape::Compile(b);
  const auto uni = ImplicitShape::Compile(Combine(ShapeSpec::Op::kUnion, {a, b}));
  const auto inter = ImplicitShape::Compile(Combine(ShapeSpec::Op::kIntersection, {a, b}));
  constexpr double k = 0.05;
  const auto smooth = ImplicitShape::Compile(Combine(ShapeSpec::Op::kSmoothUnion, {a, b, a}, k));
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> coord(-1.5, 1.5);
  for (int i = 0; i < 50; ++i) {
    const Vec3 p(coord(rng), coord(rng), coord(rng));
    const double va = fa->Value(p), vb = fb->Value(p);
    EXPECT_DOUBLE_EQ(uni->Value(p), std::min(va, vb));
    EXPECT_DOUBLE_EQ(inter->Value(p), std::max(va, vb));
    const double expected = -k * std::log(2.0 * std::exp(-va / k) + std::exp(-vb / k));
    EXPECT_NEAR(smooth->Value(p), expected, kValueTolerance * (1.0 + std::abs(expected)));
  }
  // Far away, exp(-f/k) underflows for every child; the blend stays finite: min - k log(multiplicity of min).
  const Vec3 far(50, 0, 0);
  EXPECT_NEAR(smooth->Value(far), fa->Value(far) - k * std::log(2.0), 1e-9);
}

TEST(ImplicitShape, ProjectionLandsOnSurface) {
  const auto torus = ImplicitShape::Compile(Torus());
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> coord(-1.5, 1.5);
  int projected = 0;
  for (int i = 0; i < 100; ++i) {
    const Vec3 p(coord(rng), coord(rng), 0.5 * coord(rng));
    Vec3 q;
    if (!torus->ProjectToSurface(p, &q)) continue;
    ++projected;
    // Distance of q from the torus in closed form: | |(q_xy)| - R, q_z | - r.
    const double rho = std::hypot(q.x(), q.y());
    EXPECT_NEAR(std::hypot(rho - 1.0, q.z()) - 0.4, 0.0, kSurfaceTolerance) << q.transpose();
  }
  EXPECT_GT(projected, 80);
}

TEST(ImplicitShape, FootPointIsClosestPointOfSphereAndTorus) {
  const auto sphere = ImplicitShape::Compile(Expr("x^2+y^2+z^2-1"));
  const Vec3 p(2.0, 1.0, 0.5);
  Vec3 foot;
  ASSERT_TRUE(sphere->FootPoint(p, p, &foot));
  EXPECT_NEAR((foot - p.normalized()).norm(), 0.0, kFootTolerance);

  // On the torus, Newton along the gradient does not land on the closest point; the foot point does.
  const auto torus = ImplicitShape::Compile(Torus());
  const Vec3 t(1.3, 0.2, 0.5);
  ASSERT_TRUE(torus->FootPoint(t, t, &foot));
  const Vec3 ring = Vec3(t.x(), t.y(), 0.0).normalized();  // the closest point of the core circle
  const Vec3 expected = ring + 0.4 * (t - ring).normalized();
  EXPECT_NEAR((foot - expected).norm(), 0.0, kFootTolerance);
}

TEST(ImplicitShape, CountsEvaluations) {
  const auto sphere = ImplicitShape::Compile(Expr("x^2+y^2+z^2-1"));
  const uint64_t before = sphere->evaluations();
  sphere->Value(Vec3::Zero());
  sphere->Gradient(Vec3::Ones());
  EXPECT_EQ(sphere->evaluations() - before, 13u);
}

// Formulas of the reference shapes and of the scenario documentation: built-in functions (one argument, and
// min / max over several), unary minus, division, comparisons and logic, parameters folded into constants.
const std::vector<std::pair<std::string, std::vector<std::pair<std::string, double>>>> kFormulas = {
    {"x^2+y^2+z^2-1", {}},
    {"(x^2+y^2+z^2+R^2-r^2)^2-4*R^2*(x^2+y^2)", {{"R", 1.0}, {"r", 0.4}}},
    {"x^2+(y/0.6)^2+(z/0.4)^2-1", {}},
    {"((x-0.8)^2+y^2+z^2-0.25)*((x+0.8)^2+y^2+z^2-0.25)", {}},
    {"x^4-5*x^2+y^4-5*y^2+z^4-5*z^2+11.8", {}},
    {"x^4-1.2*x^2*y^2+3.6*x^2*z^2-7.5*x^2+y^4+3.6*y^2*z^2-7.5*y^2+0.2*z^4-7.5*z^2+64.0625-16*z*y^2+16*x^2*z", {}},
    {"sqrt((x-a)^2+(y-b)^2+(z-c)^2)-r", {{"a", 0.75}, {"b", 0.0}, {"c", 0.0}, {"r", 0.4}}},
    {"-x^3+2*x*y-z/3+x^3*y^3", {}},
    {"max(abs(x), abs(y), abs(z))-0.5+0*sin(x)*exp(y)*ln(2+z)*cos(z)", {}},
    {"min(x, y)+(x<y)+(x>=z)*(y!=z)+(x<=y && y>z)+(x==x || z<0)+log10(3+tanh(x))", {}},
};

// muparser's own value of `expr` at p, for comparison.
double Muparser(const std::string& expr, const std::vector<std::pair<std::string, double>>& params, const Vec3& p) {
  double x = p.x(), y = p.y(), z = p.z();
  mu::Parser parser;
  parser.DefineVar("x", &x);
  parser.DefineVar("y", &y);
  parser.DefineVar("z", &z);
  for (const auto& [name, value] : params) parser.DefineConst(name, value);
  parser.SetExpr(expr);
  return parser.Eval();
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Value and Values run muparser's bytecode themselves, several points at a time: bitwise muparser's values
// (the analytic device's hits, and so every cost and mesh, are those of muparser's evaluator).
TEST(ImplicitShape, OwnBytecodeGivesMuparsersValuesBitwise) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> coord(-3.0, 3.0);
  for (const auto& [expr, params] : kFormulas) {
    const auto shape = ImplicitShape::Compile(Expr(expr, params));
    EXPECT_TRUE(shape->RunsOwnBytecode()) << expr;
    std::vector<Vec3> points;
    for (int i = 0; i < 200; ++i) points.emplace_back(coord(rng), coord(rng), coord(rng));
    points.emplace_back(0.0, 0.0, 0.0);
    std::vector<double> batch(points.size());
    shape->Values(points.data(), static_cast<int>(points.size()), batch.data());
    for (size_t i = 0; i < points.size(); ++i) {
      const double want = Muparser(expr, params, points[i]);
      EXPECT_TRUE(SameBits(shape->Value(points[i]), want)) << expr << " at " << points[i].transpose();
      EXPECT_TRUE(SameBits(batch[i], want)) << expr << " at " << points[i].transpose() << " (batch)";
    }
  }
}

// A square of an expression, `(...)^2`: muparser calls pow; the own bytecode takes the rounded product where
// Dekker's residual shows pow must return it (about half the bases), else calls pow: muparser's values bitwise
// on 2e6 bases of magnitudes 1e-30 to 1e30, among them bases where pow's value is not the product.
TEST(ImplicitShape, SquaresGiveMuparsersPowBitwise) {
  const std::string expr = "(x*y+z)^2";
  const auto shape = ImplicitShape::Compile(Expr(expr, {}));
  ASSERT_TRUE(shape->RunsOwnBytecode());
  mu::Parser parser;
  double x = 0.0, y = 1.0, z = 0.0;
  parser.DefineVar("x", &x);
  parser.DefineVar("y", &y);
  parser.DefineVar("z", &z);
  parser.SetExpr(expr);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-100, 100);
  constexpr int kPoints = 2'000'000;
  std::vector<Vec3> points(kPoints);
  for (Vec3& p : points) p = Vec3(std::ldexp(mantissa(rng), exponent(rng)), 1.0, 0.0);
  std::vector<double> got(kPoints);
  shape->Values(points.data(), kPoints, got.data());
  int products = 0, mismatches = 0;
  for (int i = 0; i < kPoints; ++i) {
    x = points[static_cast<size_t>(i)].x();
    const double want = parser.Eval();
    mismatches += !SameBits(got[static_cast<size_t>(i)], want);
    if (i < 20'000) mismatches += !SameBits(shape->Value(points[static_cast<size_t>(i)]), want);  // one lane
    products += SameBits(want, x * x);
  }
  EXPECT_EQ(mismatches, 0);
  // pow's value is not the rounded product for ~1e-3 of the bases: the product alone would fail there.
  EXPECT_GT(kPoints - products, 100);
}

// Every batch length (each lane width, the spare lanes of a partial batch) and a tree of combinations.
TEST(ImplicitShape, ValuesEqualValueForEveryLengthAndCombination) {
  const ShapeSpec a = Expr("(x-c)^2+y^2+z^2-0.25", {{"c", 0.4}});
  const ShapeSpec b = Expr("(x+c)^2+y^2+z^2-0.25", {{"c", 0.4}});
  const ShapeSpec t = Expr("x^2+y^2+z^2-0.04");
  const auto shape = ImplicitShape::Compile(Combine(
      ShapeSpec::Op::kIntersection,
      {Combine(ShapeSpec::Op::kSmoothUnion, {a, b, Combine(ShapeSpec::Op::kUnion, {a, t})}, 0.05), Torus()}));
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> coord(-1.5, 1.5);
  std::vector<Vec3> points;
  for (int i = 0; i < 3 * ImplicitShape::kBatch + 5; ++i) points.emplace_back(coord(rng), coord(rng), coord(rng));
  for (int n = 0; n <= static_cast<int>(points.size()); ++n) {
    std::vector<double> out(static_cast<size_t>(n) + 1, -7.0);
    const uint64_t before = shape->evaluations();
    shape->Values(points.data(), n, out.data());
    EXPECT_EQ(shape->evaluations() - before, static_cast<uint64_t>(n));
    for (int i = 0; i < n; ++i) EXPECT_TRUE(SameBits(out[i], shape->Value(points[i]))) << "n " << n << " i " << i;
    EXPECT_EQ(out[n], -7.0) << "n " << n;  // nothing written past n
  }
}

// Bound encloses every value in its box (checked on points of many small and large boxes, boxes across S
// included; square roots and smooth unions too), is tight enough to certify a sign away from S, and refuses
// what it cannot bound.
TEST(ImplicitShape, BoundEnclosesEveryValueOfItsBox) {
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> coord(-2.0, 2.0), unit(0.0, 1.0);
  int bounded = 0;
  for (const auto& [expr, params] : kFormulas) {
    const auto shape = ImplicitShape::Compile(Expr(expr, params));
    for (int box = 0; box < 200; ++box) {
      const Vec3 c(coord(rng), coord(rng), coord(rng));
      const double half = box % 2 == 0 ? 0.02 : 0.5;
      const Vec3 lo = c - Vec3::Constant(half), hi = c + Vec3::Constant(half);
      double f_lo = 0.0, f_hi = 0.0;
      if (!shape->Bound(lo, hi, &f_lo, &f_hi)) break;  // a formula it does not bound: refuses every box
      ++bounded;
      ASSERT_LE(f_lo, f_hi) << expr;
      for (int i = 0; i < 50; ++i) {
        const Vec3 p = lo + Vec3(unit(rng), unit(rng), unit(rng)).cwiseProduct(hi - lo);
        const double v = shape->Value(p);
        EXPECT_LE(f_lo, v) << expr << " at " << p.transpose();
        EXPECT_GE(f_hi, v) << expr << " at " << p.transpose();
      }
      for (const Vec3& corner : {lo, hi}) {
        EXPECT_LE(f_lo, shape->Value(corner)) << expr;
        EXPECT_GE(f_hi, shape->Value(corner)) << expr;
      }
    }
  }
  EXPECT_GE(bounded, 6 * 200);  // the polynomial formulas are all bounded
  // Away from the unit sphere the sign is certified; across it, not.
  const auto sphere = ImplicitShape::Compile(Expr("x^2+y^2+z^2-1"));
  double lo = 0.0, hi = 0.0;
  ASSERT_TRUE(sphere->Bound(Vec3(1.5, 0, 0), Vec3(1.6, 0.1, 0.1), &lo, &hi));
  EXPECT_GT(lo, 0.0);
  ASSERT_TRUE(sphere->Bound(Vec3(0.9, 0, 0), Vec3(1.1, 0.1, 0.1), &lo, &hi));
  EXPECT_LT(lo, 0.0);
  EXPECT_GT(hi, 0.0);
  // A union is the min of its children's enclosures.
  const auto two = ImplicitShape::Compile(Combine(ShapeSpec::Op::kUnion, {Expr("(x-2)^2+y^2+z^2-1"), Expr("(x+2)^2+y^2+z^2-1")}));
  ASSERT_TRUE(two->Bound(Vec3(-0.1, -0.1, -0.1), Vec3(0.1, 0.1, 0.1), &lo, &hi));
  EXPECT_GT(lo, 0.0);
  // A square root is bounded where its argument cannot be negative (a sum of squares, however widened), not
  // where it may be; other functions are not bounded.
  ASSERT_TRUE(ImplicitShape::Compile(Expr("sqrt(x^2+y^2+z^2)-1"))->Bound(Vec3::Zero(), Vec3::Ones(), &lo, &hi));
  EXPECT_LE(lo, -1.0);
  EXPECT_GE(hi, std::sqrt(3.0) - 1.0);
  ASSERT_TRUE(ImplicitShape::Compile(Expr("sqrt(x^2+y^2+z^2)-1"))->Bound(Vec3(2, 0, 0), Vec3(3, 1, 1), &lo, &hi));
  EXPECT_GT(lo, 0.0);  // certified away from S
  EXPECT_FALSE(ImplicitShape::Compile(Expr("sqrt(x)-1"))->Bound(Vec3(-1, 0, 0), Vec3::Ones(), &lo, &hi));
  EXPECT_TRUE(ImplicitShape::Compile(Expr("sqrt(x)-1"))->Bound(Vec3(1, 0, 0), Vec3(2, 1, 1), &lo, &hi));
  EXPECT_TRUE(ImplicitShape::Compile(Expr("sqrt(x)-1"))->Boundable());  // refused in one box, not in all
  EXPECT_FALSE(ImplicitShape::Compile(Expr("sin(x)+y^2+z^2-1"))->Boundable());
  EXPECT_FALSE(ImplicitShape::Compile(Expr("sin(x)+y^2+z^2-1"))->Bound(Vec3::Zero(), Vec3::Ones(), &lo, &hi));
  EXPECT_FALSE(ImplicitShape::Compile(Expr("x^2.5+y^2+z^2-1"))->Bound(Vec3::Zero(), Vec3::Ones(), &lo, &hi));
  // A smooth union of n children lies within k log n below the min of their enclosures: every value of the
  // genus-2 shape's blend of two tori (sqrt inside) in boxes across and away from S, and its sign far away.
  const auto tube = [](double c) {
    return Expr("sqrt((sqrt((x-c)^2+y^2)-R)^2+z^2)-r", {{"c", c}, {"R", 1.0}, {"r", 0.4}});
  };
  const auto genus2 = ImplicitShape::Compile(Combine(ShapeSpec::Op::kSmoothUnion, {tube(1.2), tube(-1.2)}, 0.1));
  for (int box = 0; box < 400; ++box) {
    const Vec3 c(1.5 * coord(rng), coord(rng), 0.5 * coord(rng));
    const double half = box % 2 == 0 ? 0.02 : 0.3;
    const Vec3 blo = c - Vec3::Constant(half), bhi = c + Vec3::Constant(half);
    ASSERT_TRUE(genus2->Bound(blo, bhi, &lo, &hi));
    for (int i = 0; i < 50; ++i) {
      const Vec3 p = blo + Vec3(unit(rng), unit(rng), unit(rng)).cwiseProduct(bhi - blo);
      const double v = genus2->Value(p);
      EXPECT_LE(lo, v) << p.transpose();
      EXPECT_GE(hi, v) << p.transpose();
    }
  }
  ASSERT_TRUE(genus2->Bound(Vec3(-0.2, 1.8, -0.1), Vec3(0.2, 2.0, 0.1), &lo, &hi));
  EXPECT_GT(lo, 0.0);
  EXPECT_FALSE(ImplicitShape::Compile(Expr("x^2+y^2+z^2-1"), /*own_bytecode=*/false)
                   ->Bound(Vec3::Zero(), Vec3::Ones(), &lo, &hi));
}

// A formula with a token the own evaluator does not run (if-then-else) keeps muparser's evaluator.
TEST(ImplicitShape, IfThenElseKeepsMuparser) {
  const std::string expr = "x > 0 ? x^2+y^2+z^2-1 : (x^2+y^2+z^2-0.25)";
  const auto shape = ImplicitShape::Compile(Expr(expr));
  EXPECT_FALSE(shape->RunsOwnBytecode());
  std::vector<Vec3> points = {{0.5, 0.1, 0.2}, {-0.5, 0.1, 0.2}, {1.0, 0.0, 0.0}, {-0.5, 0.0, 0.0}};
  std::vector<double> out(points.size());
  shape->Values(points.data(), static_cast<int>(points.size()), out.data());
  for (size_t i = 0; i < points.size(); ++i) {
    EXPECT_TRUE(SameBits(out[i], Muparser(expr, {}, points[i])));
    EXPECT_TRUE(SameBits(shape->Value(points[i]), Muparser(expr, {}, points[i])));
  }
}

// The test helpers of tests/support/surface_sampling.h, which the core's property tests rely on.

constexpr double kSampleOnSurfaceTolerance = 1e-12;  // [m] closed-form distance of a sample from S

Omega Ball(double radius) {
  Omega omega;
  omega.kind = Omega::Kind::kBall;
  omega.radius = radius;
  return omega;
}

TEST(SurfaceSampling, SphereSamplesAreOnSurfaceAndSpread) {
  const auto sphere = ImplicitShape::Compile(Expr("x^2+y^2+z^2-1"));
  constexpr int kSamples = 2000;
  const std::vector<Vec3> samples = test::SampleSurface(*sphere, Ball(2.0), kSamples, 1);
  ASSERT_EQ(samples.size(), static_cast<size_t>(kSamples));
  int upper = 0;
  for (const Vec3& p : samples) {
    EXPECT_NEAR(p.norm(), 1.0, kSampleOnSurfaceTolerance);
    upper += p.z() > 0.0;
  }
  EXPECT_NEAR(upper, kSamples / 2, kSamples / 20);
  // Covering radius: 2000 even points on the unit sphere are ~0.08 apart; no closed-form point is far.
  std::mt19937_64 rng(2);
  std::normal_distribution<double> normal;
  std::vector<Vec3> probes;
  for (int i = 0; i < 500; ++i) probes.push_back(Vec3(normal(rng), normal(rng), normal(rng)).normalized());
  EXPECT_LT(test::MaxDistanceToSampleSet(probes, samples), 0.15);
  EXPECT_EQ(test::SampleSurface(*sphere, Ball(2.0), kSamples, 1), samples);  // deterministic
}

TEST(SurfaceSampling, TorusSamplesCoverBothWalls) {
  const auto torus = ImplicitShape::Compile(Torus());
  Omega box;
  box.kind = Omega::Kind::kBox;
  box.half_extent = Vec3(1.6, 1.6, 0.6);
  const std::vector<Vec3> samples = test::SampleSurface(*torus, box, 3000, 4);
  ASSERT_EQ(samples.size(), 3000u);
  int inner = 0;
  for (const Vec3& p : samples) {
    const double rho = std::hypot(p.x(), p.y());
    EXPECT_NEAR(std::hypot(rho - 1.0, p.z()), 0.4, kSampleOnSurfaceTolerance);
    inner += rho < 1.0;
  }
  // The inner half of the tube has (R - 2r/pi) / R = 75% of the area of the outer half's (R + 2r/pi).
  EXPECT_GT(inner, 3000 * 0.3);
  EXPECT_LT(inner, 3000 * 0.5);
}

TEST(SurfaceSampling, SmallComponentBetweenGridLinesGetsSamples) {
  const ShapeSpec spec = Combine(
      ShapeSpec::Op::kUnion, {Expr("x^2+y^2+z^2-1"), Expr("(x-1.5)^2+(y-1.5)^2+(z-0.3)^2-0.0001")});
  const auto shape = ImplicitShape::Compile(spec);
  const std::vector<Vec3> samples = test::SampleSurface(*shape, Ball(3.0), 500, 9);
  const Vec3 small_centre(1.5, 1.5, 0.3);
  int on_small = 0;
  for (const Vec3& p : samples) on_small += (p - small_centre).norm() < 0.011;
  EXPECT_GE(on_small, 1);
}

TEST(SurfaceSampling, PointTriangleDistanceMatchesDenseSampling) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  constexpr int kGrid = 200;
  for (int trial = 0; trial < 30; ++trial) {
    const Vec3 a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng)), c(u(rng), u(rng), u(rng));
    const Vec3 p = 2.0 * Vec3(u(rng), u(rng), u(rng));
    double brute = std::numeric_limits<double>::infinity();
    for (int i = 0; i <= kGrid; ++i)
      for (int j = 0; i + j <= kGrid; ++j) {
        brute = std::min(brute, (p - (a + (b - a) * (i / double(kGrid)) + (c - a) * (j / double(kGrid)))).norm());
      }
    const double d = test::PointTriangleDistance(p, a, b, c);
    EXPECT_LE(d, brute + 1e-12);
    EXPECT_GT(d, brute - 2.0 * 2.0 / kGrid);  // the sampling grid's spacing bounds its error
  }
  // Degenerate triangle: a segment.
  EXPECT_NEAR(test::PointTriangleDistance(Vec3(0, 1, 0), Vec3(-1, 0, 0), Vec3(1, 0, 0), Vec3(0, 0, 0)), 1.0, 1e-15);
}

TEST(SurfaceSampling, GridQueriesEqualBruteForce) {
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  TriMesh mesh;
  for (int i = 0; i < 300; ++i) {
    const Vec3 base(u(rng), u(rng), u(rng));
    for (int k = 0; k < 3; ++k) mesh.vertices.push_back(base + 0.1 * Vec3(u(rng), u(rng), u(rng)));
    mesh.triangles.push_back({3 * i, 3 * i + 1, 3 * i + 2});
  }
  std::vector<Vec3> queries;
  for (int i = 0; i < 400; ++i) queries.push_back(1.5 * Vec3(u(rng), u(rng), u(rng)));
  double brute_mesh = 0.0, brute_points = 0.0;
  for (const Vec3& q : queries) {
    double best_t = std::numeric_limits<double>::infinity(), best_p = best_t;
    for (const auto& t : mesh.triangles) {
      best_t = std::min(best_t, test::PointTriangleDistance(q, mesh.vertices[t[0]], mesh.vertices[t[1]],
                                                            mesh.vertices[t[2]]));
    }
    for (const Vec3& v : mesh.vertices) best_p = std::min(best_p, (v - q).norm());
    brute_mesh = std::max(brute_mesh, best_t);
    brute_points = std::max(brute_points, best_p);
  }
  EXPECT_EQ(test::HausdorffSurfaceToMesh(queries, mesh), brute_mesh);
  EXPECT_EQ(test::MaxDistanceToSampleSet(queries, mesh.vertices), brute_points);
}

TEST(SurfaceSampling, OctahedronHausdorffToSphere) {
  // The octahedron inscribed in the unit sphere: both one-sided distances are 1 - 1/sqrt(3), at the face
  // centres (mesh to S) and at the directions (+-1, +-1, +-1) (S to mesh).
  TriMesh octahedron;
  octahedron.vertices = {Vec3(1, 0, 0), Vec3(-1, 0, 0), Vec3(0, 1, 0), Vec3(0, -1, 0), Vec3(0, 0, 1), Vec3(0, 0, -1)};
  for (int sx : {0, 1})
    for (int sy : {2, 3})
      for (int sz : {4, 5}) octahedron.triangles.push_back({sx, sy, sz});
  const double expected = 1.0 - 1.0 / std::sqrt(3.0);
  const auto sphere = ImplicitShape::Compile(Expr("x^2+y^2+z^2-1"));
  EXPECT_NEAR(test::HausdorffMeshToSurface(octahedron, *sphere, 3), expected, 1e-9);  // centroid sampled
  const std::vector<Vec3> samples = test::SampleSurface(*sphere, Ball(2.0), 5000, 3);
  const double to_mesh = test::HausdorffSurfaceToMesh(samples, octahedron);
  EXPECT_LE(to_mesh, expected + 1e-12);
  EXPECT_GT(to_mesh, expected - 0.01);
}

}  // namespace
}  // namespace shapeprobe::sim
