#include "sim/implicit_shape.h"

#include <muParser.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace shapeprobe::sim {

// The compiled tree. nodes[0] is the root; a leaf refers to its parser, which reads x, y, z by pointer.
struct ImplicitShape::Impl {
  struct Node {
    ShapeSpec::Op op = ShapeSpec::Op::kExpr;
    int parser = -1;  // kExpr: index into parsers
    double k = 0.0;   // kSmoothUnion
    std::vector<int> children;
  };

  double x = 0.0, y = 0.0, z = 0.0;
  std::vector<std::unique_ptr<mu::Parser>> parsers;
  std::vector<Node> nodes;

  /// Appends `spec` and its subtree to `nodes`; returns its index. @throws std::invalid_argument.
  int Compile(const ShapeSpec& spec);

  double Eval(int index) const {
    const Node& node = nodes[index];
    switch (node.op) {
      case ShapeSpec::Op::kExpr:
        return parsers[node.parser]->Eval();
      case ShapeSpec::Op::kUnion: {
        double v = Eval(node.children[0]);
        for (size_t i = 1; i < node.children.size(); ++i) v = std::min(v, Eval(node.children[i]));
        return v;
      }
      case ShapeSpec::Op::kIntersection: {
        double v = Eval(node.children[0]);
        for (size_t i = 1; i < node.children.size(); ++i) v = std::max(v, Eval(node.children[i]));
        return v;
      }
      case ShapeSpec::Op::kSmoothUnion: {
        // One-pass log-sum-exp around the running minimum m: value = m - k log(sum exp(-(f_i - m) / k)).
        double m = Eval(node.children[0]);
        double sum = 1.0;
        for (size_t i = 1; i < node.children.size(); ++i) {
          const double v = Eval(node.children[i]);
          if (v < m) {
            sum = sum * std::exp(-(m - v) / node.k) + 1.0;
            m = v;
          } else {
            sum += std::exp(-(v - m) / node.k);
          }
        }
        return m - node.k * std::log(sum);
      }
    }
    return 0.0;
  }
};

namespace {

std::string Where(const ShapeSpec& spec) { return spec.where.empty() ? std::string("<shape>") : spec.where; }

[[noreturn]] void Fail(const ShapeSpec& spec, const std::string& what) {
  throw std::invalid_argument(Where(spec) + ": " + what);
}

const char* OpName(ShapeSpec::Op op) {
  switch (op) {
    case ShapeSpec::Op::kExpr: return "expr";
    case ShapeSpec::Op::kUnion: return "union";
    case ShapeSpec::Op::kIntersection: return "intersection";
    case ShapeSpec::Op::kSmoothUnion: return "smooth_union";
  }
  return "?";
}

std::string AllowedNames(const ShapeSpec& spec) {
  std::string names = "x, y, z";
  for (const auto& [name, value] : spec.params) names += ", " + name;
  return names;
}

}  // namespace

int ImplicitShape::Impl::Compile(const ShapeSpec& spec) {
  const int index = static_cast<int>(nodes.size());
  nodes.emplace_back();
  nodes[index].op = spec.op;

  if (spec.op == ShapeSpec::Op::kExpr) {
    if (!spec.children.empty()) Fail(spec, "an expression leaf has no children (got " +
                                               std::to_string(spec.children.size()) + ")");
    if (spec.expr.find_first_not_of(" \t\r\n") == std::string::npos) Fail(spec, "empty expression");
    auto parser = std::make_unique<mu::Parser>();
    std::set<std::string> seen;
    try {
      parser->DefineVar("x", &x);
      parser->DefineVar("y", &y);
      parser->DefineVar("z", &z);
      for (const auto& [name, value] : spec.params) {
        if (name == "x" || name == "y" || name == "z") {
          Fail(spec, "parameter '" + name + "' shadows a coordinate (x, y, z are reserved)");
        }
        if (!seen.insert(name).second) Fail(spec, "parameter '" + name + "' is defined twice");
        if (!std::isfinite(value)) {
          std::ostringstream msg;
          msg << "parameter '" << name << "' = " << value << " is not finite";
          Fail(spec, msg.str());
        }
        parser->DefineConst(name, value);
      }
      parser->SetExpr(spec.expr);
      parser->Eval();  // parses now, so that errors surface at compile time
      if (parser->GetNumResults() != 1) {
        Fail(spec, "expression \"" + spec.expr + "\" yields " + std::to_string(parser->GetNumResults()) +
                       " values (one is needed; no commas)");
      }
    } catch (const mu::Parser::exception_type& e) {
      std::ostringstream msg;
      msg << "expression \"" << spec.expr << "\": " << e.GetMsg();
      if (!e.GetToken().empty()) msg << " (token \"" << e.GetToken() << "\")";
      msg << "; allowed names: " << AllowedNames(spec);
      Fail(spec, msg.str());
    }
    nodes[index].parser = static_cast<int>(parsers.size());
    parsers.push_back(std::move(parser));
    return index;
  }

  if (spec.children.empty()) Fail(spec, std::string(OpName(spec.op)) + " needs at least one child");
  if (!spec.expr.empty()) Fail(spec, std::string(OpName(spec.op)) + " takes children, not an expression");
  if (spec.op == ShapeSpec::Op::kSmoothUnion && !(spec.k > 0.0 && std::isfinite(spec.k))) {
    std::ostringstream msg;
    msg << "smooth_union blend width k = " << spec.k << " must be finite and > 0 [m]";
    Fail(spec, msg.str());
  }
  nodes[index].k = spec.k;
  std::vector<int> children;
  for (const ShapeSpec& child : spec.children) children.push_back(Compile(child));
  nodes[index].children = std::move(children);  // after recursion: nodes may have reallocated
  return index;
}

ImplicitShape::ImplicitShape(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ImplicitShape::~ImplicitShape() = default;

std::shared_ptr<const ImplicitShape> ImplicitShape::Compile(const ShapeSpec& spec) {
  auto impl = std::make_unique<Impl>();
  impl->Compile(spec);
  return std::shared_ptr<const ImplicitShape>(new ImplicitShape(std::move(impl)));
}

double ImplicitShape::Value(const Vec3& p) const {
  ++evaluations_;
  impl_->x = p.x();
  impl_->y = p.y();
  impl_->z = p.z();
  return impl_->Eval(0);
}

Vec3 ImplicitShape::Gradient(const Vec3& p) const {
  // Fourth-order central differences: error h^4 f^(5) / 30 + rounding eps |f| / h; exact for quartics.
  const double h = kGradientStep * (1.0 + p.cwiseAbs().maxCoeff());
  Vec3 g;
  for (int i = 0; i < 3; ++i) {
    Vec3 a1 = p, b1 = p, a2 = p, b2 = p;
    a1[i] += h;
    b1[i] -= h;
    a2[i] += 2.0 * h;
    b2[i] -= 2.0 * h;
    g[i] = (8.0 * (Value(a1) - Value(b1)) - (Value(a2) - Value(b2))) / (12.0 * h);
  }
  return g;
}

Vec3 ImplicitShape::NewtonGradient(const Vec3& p) const {
  // Second order is enough to steer Newton (its accuracy sets the rate, not the limit).
  const double h = kNewtonStep * (1.0 + p.cwiseAbs().maxCoeff());
  Vec3 g;
  for (int i = 0; i < 3; ++i) {
    Vec3 a = p, b = p;
    a[i] += h;
    b[i] -= h;
    g[i] = (Value(a) - Value(b)) / (a[i] - b[i]);
  }
  return g;
}

bool ImplicitShape::ProjectToSurface(const Vec3& start, Vec3* on_surface, int max_iterations) const {
  Vec3 x = start;
  for (int i = 0; i < max_iterations; ++i) {
    const double f = Value(x);
    if (!std::isfinite(f)) return false;
    if (f == 0.0) {
      *on_surface = x;
      return true;
    }
    const Vec3 g = NewtonGradient(x);
    const double gg = g.squaredNorm();
    if (!(gg > 0.0) || !std::isfinite(gg)) return false;
    const Vec3 step = (f / gg) * g;
    x -= step;
    if (!x.allFinite()) return false;
    if (step.norm() <= kSurfaceTolerance * (1.0 + x.norm())) {
      *on_surface = x;
      return true;
    }
  }
  return false;
}

bool ImplicitShape::FootPoint(const Vec3& p, const Vec3& seed, Vec3* foot) const {
  // Tangential moves towards p, re-projected onto S. On an osculating sphere of curvature kappa (> 0 where S
  // curves away from p) the right move is the tangential part of p - q scaled by 1 / (1 + s kappa), s the
  // signed distance along the normal; kappa is estimated from the change of the normal over the last move
  // (a secant Newton step). Safeguard: a move that increases the distance is retried at half the scale.
  constexpr int kMaxFootIterations = 100;
  constexpr double kMinScale = 1e-6, kMaxScale = 4.0;
  constexpr double kRounding = 4e-16;
  Vec3 q;
  if (!ProjectToSurface(seed, &q)) return false;
  double distance = (p - q).norm();
  double damping = 1.0;  // halved on each rejected move, reset on success
  bool have_previous = false;
  Vec3 q_previous = q, n_previous = Vec3::Zero();
  for (int i = 0; i < kMaxFootIterations && damping > kMinScale; ++i) {
    const Vec3 g = Gradient(q);
    const double gn = g.norm();
    if (!(gn > 0.0)) break;
    const Vec3 n = g / gn;
    const Vec3 v = p - q;
    const Vec3 tangential = v - v.dot(n) * n;
    if (tangential.norm() <= kFootTolerance * (1.0 + v.norm())) break;
    double scale = 1.0;
    if (have_previous) {
      const Vec3 dq = q - q_previous;
      const double dq2 = dq.squaredNorm();
      if (dq2 > 0.0) {
        const double kappa = (n - n_previous).dot(dq) / dq2;
        const double denominator = 1.0 + v.dot(n) * kappa;
        scale = denominator > 1.0 / kMaxScale ? std::min(kMaxScale, 1.0 / denominator) : kMaxScale;
      }
    }
    scale *= damping;
    Vec3 next;
    const bool projected = ProjectToSurface(q + scale * tangential, &next);
    const double d = projected ? (p - next).norm() : distance;
    // Near convergence the distance changes by |tangential|^2 / d, below its rounding: allow rounding noise.
    if (projected && d <= distance + kRounding * (1.0 + distance)) {
      q_previous = q;
      n_previous = n;
      have_previous = true;
      q = next;
      distance = d;
      damping = 1.0;
    } else {
      damping *= 0.5;
    }
  }
  *foot = q;
  return true;
}

}  // namespace shapeprobe::sim
