#include "sim/implicit_shape.h"

#include <muParser.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <iterator>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace shapeprobe::sim {

namespace {

// A formula run from muparser's own bytecode (its optimised reverse Polish program, read once after parsing)
// for up to kLanes points at once: each token is dispatched once for all of them, and does to each point
// what muparser's evaluator does (the same operations on the same operands in the same order, so its values
// bitwise; Build checks that on sample points). muparser dispatches every token for every point: three
// quarters of the chair's run time went there. A formula with a token not run here (if-then-else,
// assignment, string or bulk functions, a variable other than x, y, z) keeps muparser's evaluator.
class LaneProgram {
 public:
  static constexpr int kLanes = ImplicitShape::kBatch;

  // Reads `parser`'s bytecode (parsed, x, y, z bound at `xyz`, which it sets and restores to compare with
  // muparser); false when it cannot be run here or does not reproduce muparser's values bitwise (the leaf
  // then keeps muparser).
  bool Build(const mu::Parser& parser, double* const xyz[3]);

  // An enclosure [*lo, *hi] of every value Run gives at points of the box [box_lo, box_hi] (interval
  // arithmetic, each bound widened by more than the rounding of the operation it bounds); false when the
  // program has a token it cannot bound (functions, comparisons, logic, a non-integer or negative power, a
  // division by an interval holding 0).
  bool Bound(const double box_lo[3], const double box_hi[3], double* lo, double* hi) const;
  // False when Bound refuses every box (a token it cannot bound): decided once, in Build.
  bool boundable() const { return boundable_; }

  // out[l] = f(x[l], y[l], z[l]) for l < L <= kLanes.
  template <int L>
  void Run(const double* x, const double* y, const double* z, double* out) const;

 private:
  enum class Kind : uint8_t { kVar, kVal, kVarPow2, kVarPow3, kVarPow4, kVarMul, kAdd, kSub, kMul, kDiv, kPow,
                              kLe, kGe, kNeq, kEq, kLt, kGt, kAnd, kOr, kFun,
                              // A push (kVar, kVal or kVarPow2) and the arithmetic operator after it in one
                              // dispatch: the same two operations (Fuse).
                              kAddVar, kSubVar, kMulVar, kAddVal, kSubVal, kMulVal, kDivVal, kPowVal,
                              kAddVarPow2, kSubVarPow2, kMulVarPow2,
                              // kPowVal with the value 2: PowSquare (its own kind, so that no branch on the value
                              // tells the compiler it is 2, which would let it fold pow(v, 2) into v * v)
                              kSquareVal };
  // Pairs a push with the operator that follows it (the formulas of sums of squares: a third fewer dispatches).
  void Fuse();

  struct Op {
    Kind kind;
    int var = 0;     // kVar..kVarMul: 0, 1, 2 for x, y, z
    int argc = 0;    // kFun: muparser's (< 0: a function of -argc arguments given as an array)
    double a = 0.0;  // kVal: the value; kVarMul: v a + b
    double b = 0.0;
    mu::generic_callable_type fun{};
    bool sqrt = false;  // kFun: muparser's sqrt (IsSqrt), which Bound encloses
  };
  std::vector<Op> ops_;
  size_t depth_ = 0;  // stack slots used (slot 0 unused, as in muparser)
  bool boundable_ = false;
  mutable std::vector<double> stack_;  // depth_ x kLanes
};

// Whether a function of one argument is the square root, correctly rounded (muparser's sqrt): the same values
// bitwise as std::sqrt at points of many scales, NaN below 0.
bool IsSqrt(const mu::generic_callable_type& fun) {
  for (const double v : {0.0, 1e-300, 0.25, 0.5, 2.0, 3.0, 7.0, 12345.678, 1e300}) {
    const double got = fun.call_fun<1>(v), want = std::sqrt(v);
    if (std::memcmp(&got, &want, sizeof got) != 0) return false;
  }
  return std::isnan(fun.call_fun<1>(-1.0));
}

bool LaneProgram::Build(const mu::Parser& parser, double* const xyz[3]) {
  const mu::ParserByteCode& code = parser.GetByteCode();
  if (code.GetSize() == 0) return false;
  const mu::SToken* tok = code.GetBase();
  const auto var_of = [&](const double* ptr) {
    for (int k = 0; k < 3; ++k)
      if (ptr == xyz[k]) return k;
    return -1;
  };
  int sidx = 0;
  size_t deepest = 1;
  for (size_t i = 0; i < code.GetSize() && tok[i].Cmd != mu::cmEND; ++i) {
    const mu::SToken& t = tok[i];
    Op op{};
    switch (t.Cmd) {
      case mu::cmVAR: op.kind = Kind::kVar; break;
      case mu::cmVARPOW2: op.kind = Kind::kVarPow2; break;
      case mu::cmVARPOW3: op.kind = Kind::kVarPow3; break;
      case mu::cmVARPOW4: op.kind = Kind::kVarPow4; break;
      case mu::cmVARMUL: op.kind = Kind::kVarMul; break;
      case mu::cmVAL: op.kind = Kind::kVal; break;
      case mu::cmADD: op.kind = Kind::kAdd; break;
      case mu::cmSUB: op.kind = Kind::kSub; break;
      case mu::cmMUL: op.kind = Kind::kMul; break;
      case mu::cmDIV: op.kind = Kind::kDiv; break;
      case mu::cmPOW: op.kind = Kind::kPow; break;
      case mu::cmLE: op.kind = Kind::kLe; break;
      case mu::cmGE: op.kind = Kind::kGe; break;
      case mu::cmNEQ: op.kind = Kind::kNeq; break;
      case mu::cmEQ: op.kind = Kind::kEq; break;
      case mu::cmLT: op.kind = Kind::kLt; break;
      case mu::cmGT: op.kind = Kind::kGt; break;
      case mu::cmLAND: op.kind = Kind::kAnd; break;
      case mu::cmLOR: op.kind = Kind::kOr; break;
      case mu::cmFUNC: op.kind = Kind::kFun; break;
      default: return false;
    }
    if (op.kind <= Kind::kVarMul) {  // a value or variable token (the first six kinds)
      if (op.kind == Kind::kVal) {
        op.a = t.Val.data2;
      } else {
        op.var = var_of(t.Val.ptr);
        if (op.var < 0) return false;
        op.a = t.Val.data;
        op.b = t.Val.data2;
      }
      ++sidx;
    } else if (op.kind == Kind::kFun) {
      op.argc = t.Fun.argc;
      op.fun = t.Fun.cb;
      if (op.argc > 3 || op.argc < -64) return false;
      op.sqrt = op.argc == 1 && IsSqrt(op.fun);
      sidx += op.argc == 0 ? 1 : -(std::abs(op.argc) - 1);
    } else {
      --sidx;
    }
    if (sidx < 1) return false;
    deepest = std::max(deepest, static_cast<size_t>(sidx) + 1);
    ops_.push_back(op);
  }
  if (sidx != 1 || ops_.empty()) return false;
  Fuse();
  depth_ = deepest;
  stack_.assign(depth_ * kLanes, 0.0);
  // The same values as muparser's, bitwise, at points of several scales and signs (and where the program
  // is not defined: NaN against NaN).
  double* const* vars = xyz;
  const double saved[3] = {*vars[0], *vars[1], *vars[2]};
  uint64_t state = 0x9e3779b97f4a7c15ull;
  bool same = true;
  for (int n = 0; n < 64 && same; ++n) {
    double p[3];
    for (double& c : p) {
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      const double unit = static_cast<double>(state >> 11) * 0x1.0p-53;  // [0, 1)
      c = (2.0 * unit - 1.0) * (n < 16 ? 1.0 : n < 32 ? 4.0 : n < 48 ? 0.25 : 16.0);
    }
    for (int k = 0; k < 3; ++k) *vars[k] = p[k];
    const double want = parser.Eval();
    double got = 0.0;
    Run<1>(&p[0], &p[1], &p[2], &got);
    same = std::memcmp(&want, &got, sizeof want) == 0 || (std::isnan(want) && std::isnan(got));
  }
  for (int k = 0; k < 3; ++k) *vars[k] = saved[k];
  if (!same) {
    ops_.clear();
    return false;
  }
  boundable_ = std::all_of(ops_.begin(), ops_.end(), [](const Op& op) {
    switch (op.kind) {
      case Kind::kFun: return op.sqrt;
      case Kind::kLe: case Kind::kGe: case Kind::kNeq: case Kind::kEq: case Kind::kLt:
      case Kind::kGt: case Kind::kAnd: case Kind::kOr:
      case Kind::kPow:  // an exponent computed at run time (a constant one is fused: kPowVal)
        return false;
      case Kind::kPowVal: return op.a >= 0.0 && op.a <= 16.0 && std::floor(op.a) == op.a;
      case Kind::kSquareVal: return true;
      case Kind::kDivVal: return op.a != 0.0 && std::isfinite(op.a);
      default: return true;
    }
  });
  return true;
}

void LaneProgram::Fuse() {
  std::vector<Op> fused;
  for (size_t i = 0; i < ops_.size(); ++i) {
    Op op = ops_[i];
    if (i + 1 < ops_.size()) {
      const Kind push = op.kind, next = ops_[i + 1].kind;
      Kind k = push;
      if (push == Kind::kVar) {
        k = next == Kind::kAdd ? Kind::kAddVar : next == Kind::kSub ? Kind::kSubVar : next == Kind::kMul ? Kind::kMulVar : push;
      } else if (push == Kind::kVal) {
        k = next == Kind::kAdd   ? Kind::kAddVal
            : next == Kind::kSub ? Kind::kSubVal
            : next == Kind::kMul ? Kind::kMulVal
            : next == Kind::kDiv ? Kind::kDivVal
            : next == Kind::kPow ? Kind::kPowVal
                                 : push;
      } else if (push == Kind::kVarPow2) {
        k = next == Kind::kAdd   ? Kind::kAddVarPow2
            : next == Kind::kSub ? Kind::kSubVarPow2
            : next == Kind::kMul ? Kind::kMulVarPow2
                                 : push;
      }
      if (k != push) {
        op.kind = k;
        if (k == Kind::kPowVal && op.a == 2.0) op.kind = Kind::kSquareVal;
        ++i;  // the operator is in op now
      }
    }
    fused.push_back(op);
  }
  ops_ = std::move(fused);
}

namespace {

struct Interval {
  double lo, hi;
};

// Widened outward by 4 units of roundoff of the larger bound and the smallest normal number: an operation's
// result rounded to nearest (Run) and the bounds computed rounded to nearest (here) both stay inside.
Interval Widen(Interval a, int roundings = 1) {
  const double m = std::max(std::abs(a.lo), std::abs(a.hi));
  const double w = roundings * 4.0 * std::numeric_limits<double>::epsilon() * m + std::numeric_limits<double>::min();
  return {a.lo - w, a.hi + w};
}
// A sum or product of values >= 0 (squares, say), rounded, is >= 0 too: its enclosure is not widened below 0
// (a square root's argument then stays in its domain).
Interval NonNegative(Interval r, bool is) {
  if (is) r.lo = std::max(r.lo, 0.0);
  return r;
}
Interval Add(Interval a, Interval b) {
  return NonNegative(Widen({a.lo + b.lo, a.hi + b.hi}), a.lo >= 0.0 && b.lo >= 0.0);
}
Interval Sub(Interval a, Interval b) { return Widen({a.lo - b.hi, a.hi - b.lo}); }
Interval Mul(Interval a, Interval b) {
  const double p[4] = {a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi};
  return NonNegative(Widen({std::min({p[0], p[1], p[2], p[3]}), std::max({p[0], p[1], p[2], p[3]})}),
                     a.lo >= 0.0 && b.lo >= 0.0);
}
// a^k for an integer k >= 0; `roundings`: of the operation that computes it (k - 1 products, or one pow).
Interval Power(Interval a, int k, int roundings) {
  if (k == 0) return {1.0, 1.0};
  const double plo = std::pow(a.lo, k), phi = std::pow(a.hi, k);
  Interval r;
  if (k % 2 == 1 || a.lo >= 0.0) r = {std::min(plo, phi), std::max(plo, phi)};
  else if (a.hi <= 0.0) r = {phi, plo};
  else r = {0.0, std::max(plo, phi)};
  return NonNegative(Widen(Widen(r, 2), roundings), k % 2 == 0);  // (std::pow here is within 1 ulp too)
}

}  // namespace

bool LaneProgram::Bound(const double box_lo[3], const double box_hi[3], double* lo, double* hi) const {
  Interval buffer[32];  // most formulas' stacks (no allocation per bound); deeper ones on the heap
  std::vector<Interval> deep;
  if (depth_ + 1 > std::size(buffer)) deep.resize(depth_ + 1);
  Interval* const st = deep.empty() ? buffer : deep.data();
  int sidx = 0;
  const auto var = [&](int k) { return Interval{box_lo[k], box_hi[k]}; };
  const auto constant_power = [&](const Interval& exponent, int* k) {
    if (exponent.lo != exponent.hi || !(exponent.lo >= 0.0 && exponent.lo <= 16.0)) return false;
    *k = static_cast<int>(exponent.lo);
    return static_cast<double>(*k) == exponent.lo;
  };
  for (const Op& op : ops_) {
    Interval& top = st[static_cast<size_t>(sidx)];
    switch (op.kind) {
      case Kind::kVar: st[static_cast<size_t>(++sidx)] = var(op.var); continue;
      case Kind::kVal: st[static_cast<size_t>(++sidx)] = {op.a, op.a}; continue;
      case Kind::kVarPow2: st[static_cast<size_t>(++sidx)] = Power(var(op.var), 2, 1); continue;
      case Kind::kVarPow3: st[static_cast<size_t>(++sidx)] = Power(var(op.var), 3, 2); continue;
      case Kind::kVarPow4: st[static_cast<size_t>(++sidx)] = Power(var(op.var), 4, 3); continue;
      case Kind::kVarMul:
        st[static_cast<size_t>(++sidx)] = Add(Mul(var(op.var), {op.a, op.a}), {op.b, op.b});
        continue;
      case Kind::kAddVar: top = Add(top, var(op.var)); continue;
      case Kind::kSubVar: top = Sub(top, var(op.var)); continue;
      case Kind::kMulVar: top = Mul(top, var(op.var)); continue;
      case Kind::kAddVarPow2: top = Add(top, Power(var(op.var), 2, 1)); continue;
      case Kind::kSubVarPow2: top = Sub(top, Power(var(op.var), 2, 1)); continue;
      case Kind::kMulVarPow2: top = Mul(top, Power(var(op.var), 2, 1)); continue;
      case Kind::kAddVal: top = Add(top, {op.a, op.a}); continue;
      case Kind::kSubVal: top = Sub(top, {op.a, op.a}); continue;
      case Kind::kMulVal: top = Mul(top, {op.a, op.a}); continue;
      case Kind::kDivVal: {
        if (!(op.a != 0.0) || !std::isfinite(op.a)) return false;
        const double q1 = top.lo / op.a, q2 = top.hi / op.a;
        top = Widen({std::min(q1, q2), std::max(q1, q2)});
        continue;
      }
      case Kind::kPowVal:
      case Kind::kSquareVal: {
        int k = 0;
        if (!constant_power({op.a, op.a}, &k)) return false;
        top = Power(top, k, 1);
        continue;
      }
      case Kind::kAdd: case Kind::kSub: case Kind::kMul: case Kind::kDiv: case Kind::kPow: {
        const Interval b = st[static_cast<size_t>(sidx)];
        Interval& a = st[static_cast<size_t>(--sidx)];
        if (op.kind == Kind::kAdd) a = Add(a, b);
        else if (op.kind == Kind::kSub) a = Sub(a, b);
        else if (op.kind == Kind::kMul) a = Mul(a, b);
        else if (op.kind == Kind::kDiv) {
          if (!(b.lo > 0.0 || b.hi < 0.0)) return false;
          const double q[4] = {a.lo / b.lo, a.lo / b.hi, a.hi / b.lo, a.hi / b.hi};
          a = Widen({std::min({q[0], q[1], q[2], q[3]}), std::max({q[0], q[1], q[2], q[3]})});
        } else {
          int k = 0;
          if (!constant_power(b, &k)) return false;
          a = Power(a, k, 1);
        }
        continue;
      }
      case Kind::kFun: {  // sqrt (the only function built as boundable), correctly rounded, monotone
        if (!op.sqrt || !(top.lo >= 0.0)) return false;
        top = NonNegative(Widen({std::sqrt(top.lo), std::sqrt(top.hi)}), true);
        continue;
      }
      default:
        return false;
    }
  }
  const Interval r = st[1];
  if (!(r.lo <= r.hi) || !std::isfinite(r.lo) || !std::isfinite(r.hi)) return false;
  *lo = r.lo;
  *hi = r.hi;
  return true;
}

// std::pow(a, two) for two == 2, bitwise, mostly without calling it (a `(...)^2` of the formula; muparser calls
// pow, ~100 instructions). glibc's pow is within 0.52 ulp of the exact power (its documented bound). When the
// exact a^2 lies within 0.4 ulp of the rounded product k = a * a (the residual from Dekker's exact product), no
// other double is within 0.6 ulp of it, so pow returns k; else, and where the residual could overflow or
// underflow, pow itself answers (`two` is not a constant here: a literal 2 would let the compiler fold the call
// into a * a). Half the squares take the product; 4e8 random bases of every magnitude gave pow's value bitwise
// (tests: 2e6 of them).
inline double PowSquare(double a, double two) {
  const double k = a * a;
  const double m = std::abs(a);
  if (m > 0x1p-480 && m < 0x1p480) {
    const double c = 134217729.0 * a;  // 2^27 + 1: Veltkamp's split into halves of 26 bits
    const double hi = c - (c - a), lo = a - hi;
    const double e = (((hi * hi - k) + hi * lo) + hi * lo) + lo * lo;  // a^2 - k, exactly
    if (std::abs(e) < 0.4 * 0x1p-53 * k) return k;                     // ulp(k) >= k 2^-53
  }
  return std::pow(a, two);
}

// Lane loops over distinct slots (restrict: so that the compiler keeps them in vector registers).
template <int L, typename F>
inline void Unary(double* __restrict d, const double* __restrict v, F f) {
  for (int l = 0; l < L; ++l) d[l] = f(v[l]);
}
template <int L, typename F>
inline void InPlace(double* d, F f) {
  for (int l = 0; l < L; ++l) d[l] = f(d[l]);
}
template <int L, typename F>
inline void Binary(double* __restrict d, const double* __restrict e, F f) {
  for (int l = 0; l < L; ++l) d[l] = f(d[l], e[l]);
}

template <int L>
void LaneProgram::Run(const double* x, const double* y, const double* z, double* out) const {
  const double* const in[3] = {x, y, z};
  double* const s = stack_.data();
  const auto at = [&](int slot) { return s + static_cast<size_t>(slot) * L; };
  int sidx = 0;
  for (const Op& op : ops_) {
    switch (op.kind) {
      case Kind::kVar: Unary<L>(at(++sidx), in[op.var], [](double v) { return v; }); continue;
      case Kind::kVal: {
        double* d = at(++sidx);
        for (int l = 0; l < L; ++l) d[l] = op.a;
        continue;
      }
      case Kind::kVarPow2: Unary<L>(at(++sidx), in[op.var], [](double v) { return v * v; }); continue;
      case Kind::kVarPow3: Unary<L>(at(++sidx), in[op.var], [](double v) { return v * v * v; }); continue;
      case Kind::kVarPow4: Unary<L>(at(++sidx), in[op.var], [](double v) { return v * v * v * v; }); continue;
      case Kind::kVarMul: {
        const double a = op.a, b = op.b;
        Unary<L>(at(++sidx), in[op.var], [a, b](double v) { return v * a + b; });
        continue;
      }
      case Kind::kFun: {
        if (op.argc == 0) {
          double* d = at(++sidx);
          for (int l = 0; l < L; ++l) d[l] = op.fun.call_fun<0>();
        } else if (op.argc == 1) {
          double* d = at(sidx);
          for (int l = 0; l < L; ++l) d[l] = op.fun.call_fun<1>(d[l]);
        } else if (op.argc == 2) {
          double *d = at(--sidx), *e = at(sidx + 1);
          for (int l = 0; l < L; ++l) d[l] = op.fun.call_fun<2>(d[l], e[l]);
        } else if (op.argc == 3) {
          sidx -= 2;
          double *d = at(sidx), *e = at(sidx + 1), *f = at(sidx + 2);
          for (int l = 0; l < L; ++l) d[l] = op.fun.call_fun<3>(d[l], e[l], f[l]);
        } else {
          const int n = -op.argc;
          sidx -= n - 1;
          double args[64];
          for (int l = 0; l < L; ++l) {
            for (int k = 0; k < n; ++k) args[k] = at(sidx + k)[l];
            at(sidx)[l] = op.fun.call_multfun(args, n);
          }
        }
        continue;
      }
      // The top slot with a pushed operand (not stored: the operator follows at once).
      case Kind::kAddVar: Binary<L>(at(sidx), in[op.var], [](double a, double v) { return a + v; }); continue;
      case Kind::kSubVar: Binary<L>(at(sidx), in[op.var], [](double a, double v) { return a - v; }); continue;
      case Kind::kMulVar: Binary<L>(at(sidx), in[op.var], [](double a, double v) { return a * v; }); continue;
      case Kind::kAddVarPow2: Binary<L>(at(sidx), in[op.var], [](double a, double v) { return a + v * v; }); continue;
      case Kind::kSubVarPow2: Binary<L>(at(sidx), in[op.var], [](double a, double v) { return a - v * v; }); continue;
      case Kind::kMulVarPow2: Binary<L>(at(sidx), in[op.var], [](double a, double v) { return a * (v * v); }); continue;
      case Kind::kAddVal: {
        const double c = op.a;
        InPlace<L>(at(sidx), [c](double a) { return a + c; });
        continue;
      }
      case Kind::kSubVal: {
        const double c = op.a;
        InPlace<L>(at(sidx), [c](double a) { return a - c; });
        continue;
      }
      case Kind::kMulVal: {
        const double c = op.a;
        InPlace<L>(at(sidx), [c](double a) { return a * c; });
        continue;
      }
      case Kind::kDivVal: {
        const double c = op.a;
        InPlace<L>(at(sidx), [c](double a) { return a / c; });
        continue;
      }
      case Kind::kPowVal: {
        const double c = op.a;
        InPlace<L>(at(sidx), [c](double a) { return std::pow(a, c); });
        continue;
      }
      case Kind::kSquareVal: {
        const double c = op.a;  // 2, read at run time
        InPlace<L>(at(sidx), [c](double a) { return PowSquare(a, c); });
        continue;
      }
      default:
        break;
    }
    // A binary operator: the two topmost slots into the lower one.
    double* d = at(--sidx);
    const double* e = at(sidx + 1);
    switch (op.kind) {
      case Kind::kAdd: Binary<L>(d, e, [](double a, double b) { return a + b; }); break;
      case Kind::kSub: Binary<L>(d, e, [](double a, double b) { return a - b; }); break;
      case Kind::kMul: Binary<L>(d, e, [](double a, double b) { return a * b; }); break;
      case Kind::kDiv: Binary<L>(d, e, [](double a, double b) { return a / b; }); break;
      case Kind::kPow: Binary<L>(d, e, [](double a, double b) { return std::pow(a, b); }); break;
      case Kind::kLe: Binary<L>(d, e, [](double a, double b) { return static_cast<double>(a <= b); }); break;
      case Kind::kGe: Binary<L>(d, e, [](double a, double b) { return static_cast<double>(a >= b); }); break;
      case Kind::kNeq: Binary<L>(d, e, [](double a, double b) { return static_cast<double>(a != b); }); break;
      case Kind::kEq: Binary<L>(d, e, [](double a, double b) { return static_cast<double>(a == b); }); break;
      case Kind::kLt: Binary<L>(d, e, [](double a, double b) { return static_cast<double>(a < b); }); break;
      case Kind::kGt: Binary<L>(d, e, [](double a, double b) { return static_cast<double>(a > b); }); break;
      case Kind::kAnd:
        Binary<L>(d, e, [](double a, double b) { return static_cast<double>(a != 0.0 && b != 0.0); });
        break;
      case Kind::kOr:
        Binary<L>(d, e, [](double a, double b) { return static_cast<double>(a != 0.0 || b != 0.0); });
        break;
      default: break;
    }
  }
  for (int l = 0; l < L; ++l) out[l] = at(1)[l];
}

}  // namespace

// The compiled tree. nodes[0] is the root; a leaf refers to its parser, which reads x, y, z by pointer.
struct ImplicitShape::Impl {
  struct Node {
    ShapeSpec::Op op = ShapeSpec::Op::kExpr;
    int parser = -1;  // kExpr: index into parsers
    double k = 0.0;   // kSmoothUnion
    std::vector<int> children;
  };

  mutable double x = 0.0, y = 0.0, z = 0.0;  // the point muparser reads (set by Value and EvalLanes)
  std::vector<std::unique_ptr<mu::Parser>> parsers;
  std::vector<LaneProgram> programs;  // by parser; fast[i]: programs[i] runs it (else muparser does)
  std::vector<bool> fast;
  std::vector<Node> nodes;
  bool boundable = false;  // ImplicitShape::Bound can bound the tree: every leaf boundable
  mutable std::vector<double> lanes;  // EvalLanes' child values, kBatch per slot, a slot per node

  /// Appends `spec` and its subtree to `nodes`; returns its index. @throws std::invalid_argument.
  int Compile(const ShapeSpec& spec);

  double Eval(int index) const {
    const Node& node = nodes[index];
    switch (node.op) {
      case ShapeSpec::Op::kExpr: {
        if (!fast[node.parser]) return parsers[node.parser]->Eval();
        double v;
        programs[node.parser].Run<1>(&x, &y, &z, &v);
        return v;
      }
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

  // ImplicitShape::Bound for node `index`: union = min, intersection = max of the children's enclosures (exact
  // operations). A smooth union of n children, m - k log(sum of exp(-(f_i - m) / k)) with m the least f_i and
  // the sum in [1, n], lies in [min f_i - k log n, min f_i]: the min of the children's enclosures, its lower end
  // lowered by k log n, both widened beyond the rounding of exp, log and the subtraction.
  bool BoundNode(int index, const double box_lo[3], const double box_hi[3], double* lo, double* hi) const {
    const Node& node = nodes[static_cast<size_t>(index)];
    if (node.op == ShapeSpec::Op::kExpr) return programs[node.parser].Bound(box_lo, box_hi, lo, hi);
    for (size_t i = 0; i < node.children.size(); ++i) {
      double cl, ch;
      if (!BoundNode(node.children[i], box_lo, box_hi, &cl, &ch)) return false;
      if (i == 0) *lo = cl, *hi = ch;
      else if (node.op == ShapeSpec::Op::kIntersection) *lo = std::max(*lo, cl), *hi = std::max(*hi, ch);
      else *lo = std::min(*lo, cl), *hi = std::min(*hi, ch);
    }
    if (node.op == ShapeSpec::Op::kSmoothUnion) {
      const double blend = node.k * std::log(static_cast<double>(node.children.size()));
      const double w = 1e-12 * (std::abs(*lo) + std::abs(*hi) + blend) + std::numeric_limits<double>::min();
      *lo -= blend + w;
      *hi += w;
    }
    return std::isfinite(*lo) && std::isfinite(*hi);
  }

  // out[l] = Eval(index) at (px[l], py[l], pz[l]), l < L <= kBatch, bitwise: the same operations lane by lane.
  // `slot`: the first of lanes' slots free for this subtree's children.
  template <int L>
  void EvalLanes(int index, const double* px, const double* py, const double* pz, double* out, size_t slot) const {
    const Node& node = nodes[index];
    if (node.op == ShapeSpec::Op::kExpr) {
      if (fast[node.parser]) {
        programs[node.parser].Run<L>(px, py, pz, out);
        return;
      }
      for (int l = 0; l < L; ++l) {
        x = px[l], y = py[l], z = pz[l];
        out[l] = parsers[node.parser]->Eval();
      }
      return;
    }
    const size_t n = node.children.size();
    // (lanes holds a slot per node: a subtree's children take slots after its parent's, never more.)
    for (size_t i = 0; i < n; ++i) EvalLanes<L>(node.children[i], px, py, pz, lanes.data() + (slot + i) * L, slot + n);
    const auto child = [&](size_t i, int l) { return lanes[(slot + i) * L + static_cast<size_t>(l)]; };
    for (int l = 0; l < L; ++l) {
      double v = child(0, l);
      switch (node.op) {
        case ShapeSpec::Op::kUnion:
          for (size_t i = 1; i < n; ++i) v = std::min(v, child(i, l));
          break;
        case ShapeSpec::Op::kIntersection:
          for (size_t i = 1; i < n; ++i) v = std::max(v, child(i, l));
          break;
        case ShapeSpec::Op::kSmoothUnion: {
          double m = v, sum = 1.0;
          for (size_t i = 1; i < n; ++i) {
            const double c = child(i, l);
            if (c < m) {
              sum = sum * std::exp(-(m - c) / node.k) + 1.0;
              m = c;
            } else {
              sum += std::exp(-(c - m) / node.k);
            }
          }
          v = m - node.k * std::log(sum);
          break;
        }
        case ShapeSpec::Op::kExpr:
          break;
      }
      out[l] = v;
    }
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
    // muparser reads a lone '=' as an assignment to x, y or z: "x=2" was the constant 2, "(y=0)*0+x^2+y^2+z^2-1"
    // a cylinder. Comparisons (==, <=, >=, !=) stay.
    for (size_t i = 0; i < spec.expr.size(); ++i) {
      if (spec.expr[i] != '=') continue;
      const char before = i > 0 ? spec.expr[i - 1] : ' ', after = i + 1 < spec.expr.size() ? spec.expr[i + 1] : ' ';
      if (after == '=') {
        ++i;
        continue;
      }
      if (before == '<' || before == '>' || before == '!') continue;
      Fail(spec, "expression \"" + spec.expr + "\": '=' at character " + std::to_string(i + 1) +
                     " assigns to a variable (compare with ==)");
    }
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
      if (!spec.params.empty()) {
        // A parameter the expression never reads is a typo or a leftover (--set world.shape.params.R=2 on a
        // shape without R): its names as variables, to ask which the expression uses.
        mu::Parser uses;
        std::vector<double> slots(spec.params.size() + 3, 0.0);
        uses.DefineVar("x", &slots[0]);
        uses.DefineVar("y", &slots[1]);
        uses.DefineVar("z", &slots[2]);
        for (size_t k = 0; k < spec.params.size(); ++k) uses.DefineVar(spec.params[k].first, &slots[k + 3]);
        uses.SetExpr(spec.expr);
        const mu::varmap_type used = uses.GetUsedVar();
        for (const auto& [name, value] : spec.params)
          if (used.count(name) == 0) Fail(spec, "parameter '" + name + "' is not used by \"" + spec.expr + "\"");
      }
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
    double* const xyz[3] = {&x, &y, &z};
    programs.emplace_back();
    fast.push_back(programs.back().Build(*parser, xyz));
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

std::shared_ptr<const ImplicitShape> ImplicitShape::Compile(const ShapeSpec& spec, bool own_bytecode) {
  auto impl = std::make_unique<Impl>();
  impl->Compile(spec);
  if (!own_bytecode) impl->fast.assign(impl->fast.size(), false);
  impl->lanes.assign(impl->nodes.size() * kBatch, 0.0);
  impl->boundable = std::all_of(impl->nodes.begin(), impl->nodes.end(), [&](const Impl::Node& n) {
    return n.op != ShapeSpec::Op::kExpr || (impl->fast[n.parser] && impl->programs[n.parser].boundable());
  });
  return std::shared_ptr<const ImplicitShape>(new ImplicitShape(std::move(impl)));
}

void ImplicitShape::Values(const Vec3* p, int n, double* out) const {
  evaluations_ += static_cast<uint64_t>(std::max(n, 0));
  double px[kBatch], py[kBatch], pz[kBatch], v[kBatch];
  for (int start = 0; start < n; start += kBatch) {
    const int m = std::min(kBatch, n - start);
    // As few lanes as hold the points (a move's march is often a few points); spare lanes repeat the last.
    const int lanes = m <= 2 ? 1 : m <= 4 ? 4 : m <= 8 ? 8 : kBatch;
    if (lanes == 1) {
      for (int k = 0; k < m; ++k) {
        impl_->x = p[start + k].x(), impl_->y = p[start + k].y(), impl_->z = p[start + k].z();
        out[start + k] = impl_->Eval(0);
      }
      continue;
    }
    for (int l = 0; l < lanes; ++l) {
      const Vec3& q = p[start + std::min(l, m - 1)];
      px[l] = q.x(), py[l] = q.y(), pz[l] = q.z();
    }
    if (lanes == 4) impl_->EvalLanes<4>(0, px, py, pz, v, 0);
    else if (lanes == 8) impl_->EvalLanes<8>(0, px, py, pz, v, 0);
    else impl_->EvalLanes<kBatch>(0, px, py, pz, v, 0);
    std::copy(v, v + m, out + start);
  }
}

bool ImplicitShape::Boundable() const { return impl_->boundable; }

bool ImplicitShape::Bound(const Vec3& box_lo, const Vec3& box_hi, double* lo, double* hi) const {
  if (!impl_->boundable) return false;  // decided once at compile time (a march asks at every minimum)
  const double blo[3] = {box_lo.x(), box_lo.y(), box_lo.z()}, bhi[3] = {box_hi.x(), box_hi.y(), box_hi.z()};
  return impl_->BoundNode(0, blo, bhi, lo, hi);
}

bool ImplicitShape::RunsOwnBytecode() const {
  return std::all_of(impl_->fast.begin(), impl_->fast.end(), [](bool f) { return f; });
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
  // The 12 points in one batch (Values gives Value's values bitwise, a few times faster).
  const double h = kGradientStep * (1.0 + p.cwiseAbs().maxCoeff());
  std::array<Vec3, 12> q;
  for (int i = 0; i < 3; ++i) {
    Vec3* a = &q[static_cast<size_t>(4 * i)];
    a[0] = a[1] = a[2] = a[3] = p;
    a[0][i] += h;
    a[1][i] -= h;
    a[2][i] += 2.0 * h;
    a[3][i] -= 2.0 * h;
  }
  std::array<double, 12> v;
  Values(q.data(), 12, v.data());
  Vec3 g;
  for (int i = 0; i < 3; ++i) {
    const double* f = &v[static_cast<size_t>(4 * i)];
    g[i] = (8.0 * (f[0] - f[1]) - (f[2] - f[3])) / (12.0 * h);
  }
  return g;
}

Vec3 ImplicitShape::NewtonGradient(const Vec3& p) const {
  // Second order is enough to steer Newton (its accuracy sets the rate, not the limit).
  const double h = kNewtonStep * (1.0 + p.cwiseAbs().maxCoeff());
  std::array<Vec3, 6> q;
  for (int i = 0; i < 3; ++i) {
    q[static_cast<size_t>(2 * i)] = q[static_cast<size_t>(2 * i + 1)] = p;
    q[static_cast<size_t>(2 * i)][i] += h;
    q[static_cast<size_t>(2 * i + 1)][i] -= h;
  }
  std::array<double, 6> v;
  Values(q.data(), 6, v.data());
  Vec3 g;
  for (int i = 0; i < 3; ++i) {
    const size_t k = static_cast<size_t>(2 * i);
    g[i] = (v[k] - v[k + 1]) / (q[k][i] - q[k + 1][i]);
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
