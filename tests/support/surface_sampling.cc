#include "tests/support/surface_sampling.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <stdexcept>
#include <unordered_map>

namespace shapeprobe::test {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kRootTolerance = 1e-13;     // relative bracket width of a grid-edge root [-]
constexpr double kOnSurfaceResidual = 1e-10; // |f| / |grad f| accepted for a sample [m]
constexpr double kCrossingsPerTarget = 1.3;  // grid crossings aimed at per requested sample [-]
constexpr int kCoarseCells = 24;             // cells along the longest side in the coarse pass
constexpr int kMaxCells = 256;               // cells along the longest side, at most

// Platform-independent uniform double in [0, 1) (std distributions are implementation-defined).
double Uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

struct Box {
  Vec3 lo, hi;
};

Box Bounds(const Omega& omega) {
  const Vec3 h = omega.kind == Omega::Kind::kBall ? Vec3::Constant(omega.radius) : omega.half_extent;
  return Box{omega.center - h, omega.center + h};
}

bool InOmega(const Omega& omega, const Vec3& p) {
  if (omega.kind == Omega::Kind::kBall) return (p - omega.center).norm() <= omega.radius;
  return ((p - omega.center).cwiseAbs() - omega.half_extent).maxCoeff() <= 0.0;
}

// Root of f on [a, b] (f(a) and f(b) of different signs) by Illinois with forced bisection.
Vec3 EdgeRoot(const sim::ImplicitShape& shape, const Vec3& a, const Vec3& b, double fa, double fb) {
  double s0 = 0.0, s1 = 1.0;
  const Vec3 d = b - a;
  int side = 0;
  for (int it = 0; it < 200 && s1 - s0 > kRootTolerance; ++it) {
    double s = (s0 * fb - s1 * fa) / (fb - fa);
    if (it % 4 == 3 || !(s > s0 && s < s1)) s = 0.5 * (s0 + s1);
    const double fs = shape.Value(a + s * d);
    if (fs == 0.0) return a + s * d;
    if ((fs > 0.0) == (fa > 0.0)) {
      s0 = s;
      fa = fs;
      if (side == 1) fb *= 0.5;
      side = 1;
    } else {
      s1 = s;
      fb = fs;
      if (side == -1) fa *= 0.5;
      side = -1;
    }
  }
  return a + (std::abs(fa) < std::abs(fb) ? s0 : s1) * d;
}

// Grid-edge crossings of S with cell size `cell`, grid origin shifted by `offset` (components in [0, cell)).
std::vector<Vec3> GridCrossings(const sim::ImplicitShape& shape, const Omega& omega, double cell,
                                const Vec3& offset) {
  const Box box = Bounds(omega);
  const Vec3 origin = box.lo - offset;
  std::array<int, 3> n;
  for (int i = 0; i < 3; ++i) n[i] = static_cast<int>(std::ceil((box.hi[i] - origin[i]) / cell)) + 1;
  auto at = [&](int i, int j, int k) -> Vec3 { return origin + cell * Vec3(i, j, k); };
  std::vector<double> values(static_cast<size_t>(n[0]) * n[1] * n[2]);
  auto index = [&](int i, int j, int k) { return (static_cast<size_t>(k) * n[1] + j) * n[0] + i; };
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j)
      for (int i = 0; i < n[0]; ++i) values[index(i, j, k)] = shape.Value(at(i, j, k));
  std::vector<Vec3> points;
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j)
      for (int i = 0; i < n[0]; ++i) {
        const double f0 = values[index(i, j, k)];
        const std::array<std::array<int, 3>, 3> next = {{{i + 1, j, k}, {i, j + 1, k}, {i, j, k + 1}}};
        for (const auto& [a, b, c] : next) {
          if (a >= n[0] || b >= n[1] || c >= n[2]) continue;
          const double f1 = values[index(a, b, c)];
          if ((f0 > 0.0) == (f1 > 0.0)) continue;
          const Vec3 p = EdgeRoot(shape, at(i, j, k), at(a, b, c), f0, f1);
          if (InOmega(omega, p)) points.push_back(p);
        }
      }
  return points;
}

bool OnSurface(const sim::ImplicitShape& shape, const Vec3& p) {
  const double g = shape.Gradient(p).norm();
  return g > 0.0 && std::abs(shape.Value(p)) <= kOnSurfaceResidual * g;
}

// Uniform grid of cells over items with bounding boxes; nearest-item queries by growing shells of cells.
class CellGrid {
 public:
  CellGrid(const Vec3& lo, const Vec3& hi, double cell) : lo_(lo), cell_(cell) {
    for (int i = 0; i < 3; ++i) dims_[i] = std::max(1, static_cast<int>(std::ceil((hi[i] - lo[i]) / cell)));
    cells_.resize(static_cast<size_t>(dims_[0]) * dims_[1] * dims_[2]);
  }

  void Insert(int item, const Vec3& box_lo, const Vec3& box_hi) {
    const auto a = CellOf(box_lo), b = CellOf(box_hi);
    for (int k = a[2]; k <= b[2]; ++k)
      for (int j = a[1]; j <= b[1]; ++j)
        for (int i = a[0]; i <= b[0]; ++i) cells_[Index(i, j, k)].push_back(item);
  }

  /// min over items of distance(item); `distance` must be >= the distance from q to the item's box.
  double Nearest(const Vec3& q, const std::function<double(int)>& distance, std::vector<int>* stamp,
                 int query) const {
    const auto c = CellOf(q);
    double best = kInf;
    const int max_ring = std::max({dims_[0], dims_[1], dims_[2]});
    for (int ring = 0; ring <= max_ring; ++ring) {
      for (int k = c[2] - ring; k <= c[2] + ring; ++k)
        for (int j = c[1] - ring; j <= c[1] + ring; ++j)
          for (int i = c[0] - ring; i <= c[0] + ring; ++i) {
            if (std::max({std::abs(i - c[0]), std::abs(j - c[1]), std::abs(k - c[2])}) != ring) continue;
            if (i < 0 || j < 0 || k < 0 || i >= dims_[0] || j >= dims_[1] || k >= dims_[2]) continue;
            for (int item : cells_[Index(i, j, k)]) {
              if ((*stamp)[item] == query) continue;
              (*stamp)[item] = query;
              best = std::min(best, distance(item));
            }
          }
      // Every unvisited cell lies outside the block of visited cells: bound the distance to it from below.
      double bound = kInf;
      for (int a = 0; a < 3; ++a) {
        const double block_lo = lo_[a] + (c[a] - ring) * cell_;
        const double block_hi = lo_[a] + (c[a] + ring + 1) * cell_;
        if (c[a] - ring > 0) bound = std::min(bound, q[a] - block_lo);
        if (c[a] + ring + 1 < dims_[a]) bound = std::min(bound, block_hi - q[a]);
      }
      if (best <= std::max(bound, 0.0) || bound == kInf) break;
    }
    return best;
  }

 private:
  std::array<int, 3> CellOf(const Vec3& p) const {
    std::array<int, 3> c;
    for (int i = 0; i < 3; ++i) {
      c[i] = std::clamp(static_cast<int>(std::floor((p[i] - lo_[i]) / cell_)), 0, dims_[i] - 1);
    }
    return c;
  }
  size_t Index(int i, int j, int k) const { return (static_cast<size_t>(k) * dims_[1] + j) * dims_[0] + i; }

  Vec3 lo_;
  double cell_;
  std::array<int, 3> dims_;
  std::vector<std::vector<int>> cells_;
};

// Nearest-neighbour structure over a point set, for the sample-set distance and the gap filling.
class PointGrid {
 public:
  explicit PointGrid(double cell) : cell_(cell) {}
  void Add(const Vec3& p) { cells_[Key(p)].push_back(p); }
  /// True when a stored point is within `radius` (<= cell) of p.
  bool AnyWithin(const Vec3& p, double radius) const {
    const Vec3 c = (p / cell_).array().floor();
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = cells_.find(Key(c + Vec3(dx, dy, dz), true));
          if (it == cells_.end()) continue;
          for (const Vec3& q : it->second)
            if ((q - p).norm() <= radius) return true;
        }
    return false;
  }

 private:
  uint64_t Key(const Vec3& p, bool is_cell = false) const {
    const Vec3 c = is_cell ? p : Vec3((p / cell_).array().floor());
    auto part = [](double v) { return static_cast<uint64_t>(static_cast<int64_t>(v) + (1 << 20)) & 0x1FFFFF; };
    return (part(c.x()) << 42) | (part(c.y()) << 21) | part(c.z());
  }
  double cell_;
  std::unordered_map<uint64_t, std::vector<Vec3>> cells_;
};

}  // namespace

std::vector<Vec3> SampleSurface(const sim::ImplicitShape& shape, const Omega& omega, int n, uint64_t seed) {
  if (n <= 0) throw std::invalid_argument("SampleSurface: n = " + std::to_string(n) + " (allowed: > 0)");
  std::mt19937_64 rng(seed);
  const Box box = Bounds(omega);
  const double longest = (box.hi - box.lo).maxCoeff();
  auto jitter = [&](double cell) -> Vec3 { return cell * Vec3(Uniform(rng), Uniform(rng), Uniform(rng)); };

  // Coarse pass to estimate the area, then the pass at the cell size that yields ~1.3 n crossings.
  double coarse = longest / kCoarseCells;
  size_t found = GridCrossings(shape, omega, coarse, jitter(coarse)).size();
  if (found == 0) {
    coarse = longest / kMaxCells;
    found = GridCrossings(shape, omega, coarse, jitter(coarse)).size();
  }
  double cell = longest / kMaxCells;
  if (found > 0) cell = std::max(cell, coarse * std::sqrt(found / (kCrossingsPerTarget * n)));
  std::vector<Vec3> points = GridCrossings(shape, omega, cell, jitter(cell));

  // Gap filling: random points of Omega projected onto S where no grid sample is within one cell.
  PointGrid grid(cell);
  for (const Vec3& p : points) grid.Add(p);
  std::vector<Vec3> gaps;
  const int tries = std::max(100, n / 2);
  for (int i = 0; i < tries; ++i) {
    const Vec3 start = box.lo + (box.hi - box.lo).cwiseProduct(Vec3(Uniform(rng), Uniform(rng), Uniform(rng)));
    if (!InOmega(omega, start)) continue;
    Vec3 q;
    if (!shape.ProjectToSurface(start, &q) || !InOmega(omega, q) || !OnSurface(shape, q)) continue;
    if (grid.AnyWithin(q, cell)) continue;
    grid.Add(q);
    gaps.push_back(q);
  }
  if (points.empty() && gaps.empty()) {
    throw std::invalid_argument("SampleSurface: no point of S found in " + omega.Describe());
  }

  // Seeded partial Fisher-Yates: a uniform random subset of the grid samples, so that with the gap samples
  // (kept first: they stand for parts the grid missed) there are n points.
  auto subset = [&](std::vector<Vec3>* v, size_t keep) {
    if (v->size() <= keep) return;
    for (size_t i = 0; i < keep; ++i) {
      const size_t j = i + static_cast<size_t>(Uniform(rng) * (v->size() - i));
      std::swap((*v)[i], (*v)[j]);
    }
    v->resize(keep);
  };
  subset(&gaps, static_cast<size_t>(n));
  subset(&points, static_cast<size_t>(n) - gaps.size());
  gaps.insert(gaps.end(), points.begin(), points.end());
  return gaps;
}

double DistanceToSurface(const sim::ImplicitShape& shape, const Vec3& p) {
  Vec3 foot;
  if (!shape.FootPoint(p, p, &foot)) return kInf;
  return (p - foot).norm();
}

double HausdorffMeshToSurface(const TriMesh& mesh, const sim::ImplicitShape& shape, int samples_per_edge) {
  if (samples_per_edge < 1) throw std::invalid_argument("HausdorffMeshToSurface: samples_per_edge < 1");
  const int k = samples_per_edge;
  double worst = 0.0;
  for (const auto& t : mesh.triangles) {
    const Vec3& a = mesh.vertices[t[0]];
    const Vec3& b = mesh.vertices[t[1]];
    const Vec3& c = mesh.vertices[t[2]];
    for (int i = 0; i <= k; ++i)
      for (int j = 0; i + j <= k; ++j) {
        const Vec3 p = a + (b - a) * (static_cast<double>(i) / k) + (c - a) * (static_cast<double>(j) / k);
        worst = std::max(worst, DistanceToSurface(shape, p));
      }
  }
  return worst;
}


double HausdorffSurfaceToMesh(const std::vector<Vec3>& surface_samples, const TriMesh& mesh) {
  if (mesh.triangles.empty()) throw std::invalid_argument("HausdorffSurfaceToMesh: mesh without triangles");
  Vec3 lo = Vec3::Constant(kInf), hi = Vec3::Constant(-kInf);
  double extent = 0.0;
  for (const auto& t : mesh.triangles) {
    Vec3 tlo = mesh.vertices[t[0]], thi = tlo;
    for (int v : t) {
      tlo = tlo.cwiseMin(mesh.vertices[v]);
      thi = thi.cwiseMax(mesh.vertices[v]);
    }
    lo = lo.cwiseMin(tlo);
    hi = hi.cwiseMax(thi);
    extent += (thi - tlo).maxCoeff();
  }
  const double longest = std::max((hi - lo).maxCoeff(), 1e-12);
  const double cell = std::max(extent / mesh.triangles.size(), longest / 128.0);
  CellGrid grid(lo, hi + Vec3::Constant(1e-9 * longest), cell);
  for (size_t i = 0; i < mesh.triangles.size(); ++i) {
    const auto& t = mesh.triangles[i];
    const Vec3& a = mesh.vertices[t[0]];
    const Vec3& b = mesh.vertices[t[1]];
    const Vec3& c = mesh.vertices[t[2]];
    grid.Insert(static_cast<int>(i), a.cwiseMin(b).cwiseMin(c), a.cwiseMax(b).cwiseMax(c));
  }
  std::vector<int> stamp(mesh.triangles.size(), -1);
  double worst = 0.0;
  for (size_t s = 0; s < surface_samples.size(); ++s) {
    const Vec3& q = surface_samples[s];
    const double d = grid.Nearest(
        q,
        [&](int i) {
          const auto& t = mesh.triangles[i];
          return PointTriangleDistance(q, mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]]);
        },
        &stamp, static_cast<int>(s));
    worst = std::max(worst, d);
  }
  return worst;
}

double MaxDistanceToSampleSet(const std::vector<Vec3>& surface_samples, const std::vector<Vec3>& points) {
  if (points.empty()) throw std::invalid_argument("MaxDistanceToSampleSet: empty point set");
  Vec3 lo = points.front(), hi = points.front();
  for (const Vec3& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double longest = std::max((hi - lo).maxCoeff(), 1e-12);
  // About a few points per non-empty cell for points spread over a surface.
  const double cell = std::max(longest / 256.0, longest / std::sqrt(static_cast<double>(points.size())));
  CellGrid grid(lo, hi + Vec3::Constant(1e-9 * longest), cell);
  for (size_t i = 0; i < points.size(); ++i) grid.Insert(static_cast<int>(i), points[i], points[i]);
  std::vector<int> stamp(points.size(), -1);
  double worst = 0.0;
  for (size_t s = 0; s < surface_samples.size(); ++s) {
    const Vec3& q = surface_samples[s];
    worst = std::max(worst, grid.Nearest(q, [&](int i) { return (points[i] - q).norm(); }, &stamp,
                                         static_cast<int>(s)));
  }
  return worst;
}

}  // namespace shapeprobe::test
