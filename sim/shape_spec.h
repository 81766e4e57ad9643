// Implicit shapes as scenario data (f < 0 inside, f = 0 on S): formulas parsed with muparser, composed in YAML.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace shapeprobe::sim {

/// A tree that mirrors the YAML `shape:` node. Leaves are formulas; inner nodes combine children.
struct ShapeSpec {
  enum class Op {
    kExpr,          ///< `expr` in x, y, z and `params`
    kUnion,         ///< min of children
    kIntersection,  ///< max of children
    kSmoothUnion,   ///< -k log(sum_i exp(-f_i / k))
  };
  Op op = Op::kExpr;
  std::string expr;
  std::vector<std::pair<std::string, double>> params;  ///< in file order
  double k = 0.1;                                      ///< kSmoothUnion blend width [m], > 0
  std::vector<ShapeSpec> children;
  std::string where;  ///< "file:line:col" of this node, for errors raised when compiling it
};

}  // namespace shapeprobe::sim
