// Implementation of the probing algorithm (Boissonnat, Guibas, Oudot, Sections 3.1, 3.2, 5, 6).
//
// Data: CGAL's 3D Delaunay triangulation of E. Every Delaunay cell is a Voronoi vertex; we give each cell
// a node id (cell info) into `nodes_`, where the node keeps its position, its status (prev), the stored
// free path link, and for each of its four facets what a ray cast from this node along the facet's dual
// line found. Nodes of cells destroyed by an insertion stay in `nodes_` (former Voronoi vertices), so every
// active vertex keeps its path to outside Omega (P1). CGAL recycles cell memory: nothing is ever keyed by a
// Cell_handle across insertions; surviving cells keep their info and vertex order, which makes the facet
// records (node, index) stable while the facet exists.
#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Delaunay_triangulation_cell_base_3.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_cell_base_with_info_3.h>
#include <CGAL/Triangulation_vertex_base_with_info_3.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <bit>
#include <cstdlib>
#include <chrono>
#include <deque>
#include <initializer_list>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <queue>
#include <random>
#include <sstream>
#include <stdexcept>
#include <tuple>
#include <unordered_map>
#include <unordered_set>

#include "core/prober.h"
#include "core/prober_state.h"

namespace shapeprobe {

const char* ToString(RunStatus status) {
  switch (status) {
    case RunStatus::kConverged: return "converged";
    case RunStatus::kBudgetExhausted: return "budget_exhausted";
    case RunStatus::kDeviceFault: return "device_fault";
    case RunStatus::kInvalidInput: return "invalid_input";
  }
  return "unknown";
}

UpdateOrder MeasuredUpdateOrder(RefineOrder order, double defer_beyond) {
  return order == RefineOrder::kNearestWithinFactor && defer_beyond == 0.0 ? UpdateOrder::kNearestFirst
                                                                          : UpdateOrder::kCreation;
}

void ProbeOptions::Validate() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
  auto finite = [](double v) { return std::isfinite(v); };
  if (!(epsilon > 0.0) || !finite(epsilon)) fail("epsilon must be > 0 and finite (got " + std::to_string(epsilon) + ")");
  if (!(epsilon_s > 0.0) || !finite(epsilon_s))
    fail("epsilon_s must be > 0 and finite (got " + std::to_string(epsilon_s) + ")");
  if (!(standoff > 0.0) || !finite(standoff)) fail("standoff must be > 0 (got " + std::to_string(standoff) + ")");
  if (omega.kind == Omega::Kind::kBall && !(omega.radius > 0.0))
    fail("omega.ball.radius must be > 0 (got " + std::to_string(omega.radius) + ")");
  if (omega.kind == Omega::Kind::kBox && !(omega.half_extent.minCoeff() > 0.0))
    fail("omega.box must have max > min on every axis");
  if (interior_points.empty()) fail("interior_points: at least one interior point is required (assumption A1)");
  for (const InteriorPoint& ip : interior_points) {
    if (!omega.Contains(ip.point) || omega.SignedDistance(ip.point) >= 0.0) {
      std::ostringstream msg;
      msg << "interior_points." << ip.name << ": (" << ip.point.transpose() << ") is not inside Omega "
          << omega.Describe();
      fail(msg.str());
    }
  }
  if (budgets.max_samples < 0 || budgets.max_probes < 0 || budgets.max_displacement < 0 ||
      budgets.max_wall_time_s < 0)
    fail("budgets must be >= 0 (0 = unlimited)");
  if (budgets.max_samples > 0 && budgets.max_samples < kInitialSamples)
    fail("budgets.max_samples must be 0 (unlimited) or >= 4: the initial construction inserts 4 samples (got " +
         std::to_string(budgets.max_samples) + ")");
  if (!(clearance >= 0.0) || !std::isfinite(clearance))
    fail("clearance must be >= 0 (got " + std::to_string(clearance) + ")");
  if (!(order_factor >= 1.0)) fail("strategy.order_factor must be >= 1 (got " + std::to_string(order_factor) + ")");
  if (!(ray_cost >= 0.0) || !std::isfinite(ray_cost))
    fail("strategy.ray_cost must be >= 0 and finite (got " + std::to_string(ray_cost) + ")");
  if (!(defer_beyond >= 0.0) || !std::isfinite(defer_beyond))
    fail("strategy.defer_beyond must be >= 0 and finite (got " + std::to_string(defer_beyond) + ")");
  if (!(serve_candidates >= 1 && serve_candidates <= kMaxServeCandidates))
    fail("strategy.serve_candidates must be 1 to " + std::to_string(kMaxServeCandidates) + " (got " +
         std::to_string(serve_candidates) + ")");
  if (defer_beyond > 0.0 && planner != Planner::kShortestKnownFree)
    fail("strategy.defer_beyond > 0 needs strategy.planner: shortest_known_free (the device moves lazily)");
  if (cast_from == CastFrom::kLine && planner != Planner::kShortestKnownFree)
    fail("strategy.cast_from: line needs strategy.planner: shortest_known_free (the device moves lazily)");
}

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using EK = CGAL::Exact_predicates_exact_constructions_kernel;

struct VertexInfo {
  int sample = -1;
};
struct CellInfo {
  int node = -1;  // -1: a cell CGAL just created
};
using Vb = CGAL::Triangulation_vertex_base_with_info_3<VertexInfo, K>;
using Cb = CGAL::Triangulation_cell_base_with_info_3<CellInfo, K, CGAL::Delaunay_triangulation_cell_base_3<K>>;
using Tds = CGAL::Triangulation_data_structure_3<Vb, Cb>;
using Dt = CGAL::Delaunay_triangulation_3<K, Tds>;
using Cell = Dt::Cell_handle;
using Vertex = Dt::Vertex_handle;
using Point = K::Point_3;

Vec3 ToVec(const Point& p) { return Vec3(p.x(), p.y(), p.z()); }
Point ToPoint(const Vec3& v) { return Point(v.x(), v.y(), v.z()); }

constexpr double kInf = std::numeric_limits<double>::infinity();

// What is known of the ray cast from a node along one facet's dual line (toward the neighbour).
// A physical ray answers every question asked along it from the same origin: when the facet's dual edge
// shrinks (its far vertex is replaced), the same record answers for the shorter edge.
// ProbeOptions::reuse_lines keeps this many rays per facet line (an edge is usually answered by its first).
constexpr size_t kLineMemoryDepth = 4;

// What is known of a live node's side (id, i): the ray answers along the side's own edge geometry,
// Side(id, i), which is fixed while the node lives (its origin and direction are not stored).
struct SideRecord {
  Vec3 point = Vec3::Zero();
  double t_hit = 0.0;    // [m] from origin, when hit
  double free_to = 0.0;  // [m] known free from origin (t_hit when hit)
  double free_from = 0.0;  // [m] known free on [free_from, free_to]; > 0 only for a ray cast from a point of
                           // the line past origin (CastFrom::kLine), which says nothing of [0, free_from]
  uint32_t version = 0;  // bumped whenever the record changes (lazy queue invalidation)
  bool cast = false;     // a ray's answer is known
  bool hit = false;
  bool exits = false;    // the hit is where S is left going along dir (seen by a ray cast the other way)
};
// A record kept by ProbeOptions::reuse_lines, with the line it is parametrized along.
struct LineRay {
  Vec3 origin;
  Vec3 dir;
  SideRecord rec;
  int next = -1;  // the next ray along the same line (LineMemory), -1: the last
};
using SideRecords = std::array<SideRecord, 4>;

// A roadmap node: a Voronoi vertex (a Delaunay cell's circumcentre), current (alive: Impl::Live) or former, or
// a waypoint (a free point without a cell). Only a live node has side records: they sit in a pool slot that goes back
// to the pool when the node dies (most nodes are former vertices kept for their stored paths).
struct Node {
  Vec3 pos = Vec3::Zero();  // circumcentre; unused for infinite nodes
  Vec3 anchor = Vec3::Zero();  // when prev is a root: where the path leaves Omega's boundary
  Cell cell;                // valid while alive
  int prev = -1;            // -1: inactive; self for roots; else the previous vertex on the stored path
  int records = -1;         // slot in the side-record pool while alive
  bool infinite = false;
  bool outside = false;     // outside Omega (infinite nodes too): a root, reachable by definition
  bool line_visited = false;  // a head cannot enter it; its edges are answered along their lines (LineDetect)
  // Activated by a head's line casts (Impl::head_lines) over a free edge the head never traversed: the way to
  // prev (or to the anchor) is free for a point, not known free for the head, so the planner does not take it.
  bool unwalked = false;
  bool blocked_up = false;  // the head's guard stopped its walk from prev down to this node (WalkDown)
  bool deep = false;          // inside Omega by more than Impl::omega_tolerance (Side needs no clipping)
};

// The dual edge of facet (node's cell, i) seen from the node, clipped to Omega.
struct SideGeometry {
  bool finite_facet = false;  // false for facets through the infinite vertex (no Voronoi edge)
  bool meets_omega = false;   // false: the edge lies outside Omega, free without a probe
  Vec3 origin = Vec3::Zero(); // where the ray starts: the node itself, or where the edge enters Omega
  Vec3 dir = Vec3::Zero();    // unit, toward the neighbour
  double length = 0.0;        // of the part inside Omega [m]
  int neighbor = -1;          // node id across the facet
  std::array<Vec3, 3> facet{};
};

// Sets a record for the edge g: S hit at t_hit (when hit, at `point`), free on [free_from, free_to].
void Fill(SideRecord* r, const SideGeometry& g, bool hit, double t_hit, const Vec3& point, double free_from,
          double free_to, bool exits = false) {
  r->cast = true;
  r->hit = hit;
  r->t_hit = hit ? t_hit : 0.0;
  r->free_to = free_to;
  r->free_from = free_from;
  r->point = hit ? point : Vec3::Zero();
  r->exits = hit && exits;
  ++r->version;
}

// Storage by index in chunks: growth neither copies the elements nor invalidates references to them, and
// allocates once per kChunk elements (a std::deque of Nodes allocates once per Node).
template <typename T, size_t kChunk = 1024>
class ChunkedVector {
 public:
  T& operator[](size_t i) { return chunks_[i / kChunk][i % kChunk]; }
  const T& operator[](size_t i) const { return chunks_[i / kChunk][i % kChunk]; }
  size_t size() const { return size_; }
  void push_back(T value) {
    if (size_ % kChunk == 0) chunks_.push_back(std::make_unique<T[]>(kChunk));
    (*this)[size_++] = std::move(value);
  }

 private:
  std::vector<std::unique_ptr<T[]>> chunks_;
  size_t size_ = 0;
};

// ProbeOptions::reuse_lines: the rays cast along each facet line (at most kLineMemoryDepth), by the line's key
// (Impl::LineKey, never 0), in the order they were cast. Open addressing with linear probing over a
// power-of-two table (at most half full) of 24-byte slots, the rays chained in one chunked store: a lookup
// is a multiply and usually one cache line, where std::unordered_map took a division and two or three
// misses (torus at 0.05 with line casts: ~7 % of the core's time in the lookups).
class LineMemory {
 public:
  // The first ray along `key`'s line (follow LineRay::next), or nullptr (always for key 0, never stored).
  const LineRay* Find(uint64_t key) const {
    if (slots_.empty() || key == 0) return nullptr;
    for (size_t k = Home(key);; k = (k + 1) & mask_) {
      const Slot& s = slots_[k];
      if (s.key == 0) return nullptr;
      if (s.key == key) return &rays_[static_cast<size_t>(s.head)];
    }
  }
  const LineRay& Next(const LineRay& r) const { return rays_[static_cast<size_t>(r.next)]; }
  // Appends a ray to `key`'s line unless it holds kLineMemoryDepth already; key 0 (an empty slot's) is ignored.
  void Add(uint64_t key, const LineRay& ray) {
    if (key == 0) return;
    if (2 * (used_ + 1) > slots_.size()) Grow();
    size_t k = Home(key);
    while (slots_[k].key != key && slots_[k].key != 0) k = (k + 1) & mask_;
    Slot& s = slots_[k];
    if (s.key == 0) {
      s.key = key;
      ++used_;
    } else if (s.count >= static_cast<int>(kLineMemoryDepth)) {
      return;
    }
    const int id = static_cast<int>(rays_.size());
    rays_.push_back(ray);
    rays_[static_cast<size_t>(id)].next = -1;
    if (s.tail >= 0) rays_[static_cast<size_t>(s.tail)].next = id;
    else s.head = id;
    s.tail = id;
    ++s.count;
  }

 private:
  struct Slot {
    uint64_t key = 0;  // 0: empty
    int head = -1, tail = -1, count = 0;
  };
  size_t Home(uint64_t key) const { return static_cast<size_t>((key * 0x9E3779B97F4A7C15ull) >> shift_); }
  void Grow() {
    std::vector<Slot> old = std::move(slots_);
    const size_t n = old.empty() ? 1024 : 2 * old.size();
    slots_.assign(n, Slot{});
    mask_ = n - 1;
    shift_ = 64 - static_cast<int>(std::countr_zero(n));
    for (const Slot& s : old) {
      if (s.key == 0) continue;
      size_t k = Home(s.key);
      while (slots_[k].key != 0) k = (k + 1) & mask_;
      slots_[k] = s;
    }
  }
  std::vector<Slot> slots_;
  size_t mask_ = 0;
  int shift_ = 64;
  size_t used_ = 0;
  ChunkedVector<LineRay> rays_;
};

struct BallEntry {
  double radius;
  int node;
  int side;
  uint32_t version;
  uint64_t seq;
  bool defect = false;  // queued by a manifold round (ProbeOptions::manifold), whatever its radius
  bool operator<(const BallEntry& o) const {  // priority_queue: top = largest radius, then oldest
    if (radius != o.radius) return radius < o.radius;
    return seq > o.seq;
  }
};

// Internal control flow: a run stops (budget, device fault, invalid input) from deep inside a traversal.
struct RunStopped {
  RunStatus status;
  std::string message;
};

using Clock = std::chrono::steady_clock;

}  // namespace

struct Prober::Impl {
  ProbeDevice& device;
  ProbeOptions opt;
  Dt dt;
  ChunkedVector<Node> nodes;  // growth neither copies the nodes nor invalidates references
  // Whether node id is alive (its cell is in the triangulation; Live), one bit per node (29 KB for 233 000
  // nodes): the set-aside pool's scans test it for every side they read, which in `nodes` (72 bytes a node, in
  // no order) would be a cache miss each.
  std::vector<uint64_t> live_bits;
  // Four bits per node, one per side: set whenever the side's record may have been filled (Filled), so a clear
  // bit says the record is not cast without reading it (HopNow, for each of a far search's candidates).
  std::vector<uint64_t> filled_bits;
  ChunkedVector<SideRecords> side_records;  // live nodes' records (Node::records), slots reused
  std::vector<int> free_side_records;
  std::vector<Vec3> samples;
  std::priority_queue<BallEntry> queue;
  uint64_t ball_seq = 0;
  Costs costs;
  std::vector<TrajectoryEvent> trajectory;
  int64_t trajectory_events = 0;  // recorded, kept or sent to opt.trajectory_sink
  RunStatus status = RunStatus::kConverged;
  std::string message;
  bool finished = false;
  // The mesh and component reports NextComponent found when it ended the run (no component left to start),
  // which Snapshot reuses: nothing changed in between (Step and Insert drop it). Extraction and the
  // components' evaluation were half the paper strategy's core time on the torus at 0.1.
  struct Evaluation {
    TriMesh mesh;
    std::vector<int> sample_index;
    std::vector<ComponentReport> reports;
  };
  std::optional<Evaluation> final_evaluation;
  bool initialized = false;
  int device_node = -1;  // node whose position the device occupies, -1: at a point outside Omega's interior
  int first_root = -1;   // some root (outside Omega), for waypoints reached from outside Omega
  bool pending_positioning = false;
  int component_run = 0;
  std::vector<ComponentReport> components;  // names and the run in which each was first meshed
  // Section 6: how many times a first facet was sought on each component, and whether the last search
  // inserted one (a component still unmeshed after one was inserted is sought again, kComponentAttempts in all).
  std::vector<int> attempts;
  std::vector<bool> last_built;
  static constexpr int kComponentAttempts = 4;
  Clock::time_point start_time = Clock::now();
  double device_seconds = 0.0;
  double sink_seconds = 0.0;  // in opt.trajectory_sink: neither the core's time nor the device's
  Clock::time_point last_progress = Clock::now();
  double progress_radius = 0.0;  // the largest ball refined since the last progress report [m]
  Clock::time_point last_progress_area = Clock::now();
  double progress_area = 0.0;    // DelVArea() when last measured for the progress reports [m^2]
  double max_range = 0.0;
  Vertex last_vertex;
  // Planner::kShortestKnownFree: every segment between two roadmap nodes known to be free.
  // Stored as per-node chains of small blocks in insertion order (a vector per node cost a heap block each).
  struct AdjBlock {
    int next = -1;  // the node's next block, -1: last
    int count = 0;
    std::array<int, 6> to{};
  };
  struct AdjList {
    int head = -1, tail = -1;
  };
  std::vector<AdjList> free_adj;
  ChunkedVector<AdjBlock> adj_blocks;
  // The free graph's connected components (union-find over node ids; free edges are only ever added): a
  // node's root, halving its way up. ShortestPath asks whether a move's two ends are joined at all.
  mutable std::vector<int> free_component;
  int FreeComponent(int a) const {
    while (free_component.size() <= static_cast<size_t>(a))
      free_component.push_back(static_cast<int>(free_component.size()));
    while (free_component[a] != a) a = free_component[a] = free_component[free_component[a]];
    return a;
  }
  template <typename F>
  void ForEachFreeNeighbor(int a, F f) const {
    for (int b = free_adj[a].head; b >= 0; b = adj_blocks[b].next)
      for (int k = 0; k < adj_blocks[b].count; ++k) f(adj_blocks[b].to[k]);
  }
  void AppendFreeNeighbor(int a, int b) {
    AdjList& l = free_adj[a];
    if (l.tail < 0 || adj_blocks[l.tail].count == static_cast<int>(AdjBlock{}.to.size())) {
      const int blk = static_cast<int>(adj_blocks.size());
      adj_blocks.push_back(AdjBlock{});
      if (l.tail >= 0) adj_blocks[l.tail].next = blk;
      else l.head = blk;
      l.tail = blk;
    }
    AdjBlock& t = adj_blocks[l.tail];
    t.to[t.count++] = b;
  }
  // ShortestPath's per-node state, valid when its stamp is the current search_id (one cache line per node).
  struct SearchState {
    double dist = 0.0;        // from the search's root
    double chain_dist = 0.0;  // down the device's chain to the device (when chain_stamp is current)
    int parent = -1;
    uint32_t stamp = 0;
    uint32_t chain_stamp = 0;
  };
  // Chunked: grown with the nodes without copying (a doubling vector faulted in twice its final size in fresh
  // pages, ~a quarter of the planner's time on the torus at 0.05 in this machine's VM).
  mutable ChunkedVector<SearchState, 4096> search;
  using SearchItem = std::pair<double, int>;
  mutable std::vector<SearchItem> search_open;
  mutable std::vector<std::pair<double, int64_t>> ring_scratch;  // VisitRings' whole-map walk
  mutable std::vector<int> search_chain;  // the device's chain, up to the bound
  mutable uint32_t search_id = 0;
  // Planner::kShortestKnownFree also moves lazily: DETECT_ACCESS visits vertices in the paper's order, but
  // the device travels (along known free segments) only to where a ray must physically be cast.
  bool lazy_motion = false;
  // CastFrom::kLine with a head (issue 9): the device moves lazily and answers every edge along its line from
  // points it reaches by straight guarded hops; the roadmap holds only segments it has traversed (every
  // activation is `unwalked`), so a planned way is one the head has moved along. See Resolve.
  bool head_lines = false;
  // head_lines: sides no point of their line the head reached could answer (HeadLineAnswer), by SideKey:
  // not tried again until the next insertion (which may open a way; Closure would loop otherwise), else
  // left unanswered (Costs::unanswered_edges).
  std::unordered_set<uint64_t> head_unanswered;
  static uint64_t SideKey(int id, int i) { return (static_cast<uint64_t>(id) << 2) | static_cast<uint64_t>(i); }
  // RefineOrder::kNearestWithinFactor: bad balls bucketed on a grid by centre. A bucket keeps an upper bound
  // on its entries' radii, so the nearest-ball search skips buckets of balls below the threshold unread:
  // without deferral far buckets fill with small balls that wait for the largest to shrink (chair at 0.1 with
  // vertex casts: 30 % of the run read them).
  struct BallBucket {
    std::vector<BallEntry> entries;
    double max_radius = 0.0;  // >= every entry's radius
    auto begin() const { return entries.begin(); }
    auto end() const { return entries.end(); }
  };
  std::unordered_map<int64_t, BallBucket> ball_grid;
  double grid_cell = 1.0;
  double omega_tolerance = 0.0;  // [m] how far off Omega's boundary a clipped edge's origin may lie (Side)
  double defer_cell = 1.0;  // the set-aside pool's grid
  int defer_split = 1;      // grid_cell / defer_cell
  // Head clearance (issue 5): max(opt.clearance, the device's head radius); 0 for a point probe.
  double clear = 0.0;
  // Surface points seen within 2 * clear beyond a Voronoi vertex that the head may therefore not enter,
  // inserted first-come first-served before any bad ball (see HasClearance).
  std::deque<Vec3> blocked_hits;
  // ProbeOptions::reuse_lines: the rays cast along each Delaunay facet's dual line, keyed by its samples.
  LineMemory line_memory;
  // A live side of the pool stored within ServeReach of the nearest one's distance, ordered by (d, seq): in
  // fine cell `key` at index k (FarFromCache's: at index k of far_cache).
  struct ServeCandidate {
    double d;
    uint64_t seq;
    int64_t key;
    size_t k;
    bool operator<(const ServeCandidate& o) const { return d != o.d ? d < o.d : seq < o.seq; }
  };
  // ProbeOptions::defer_beyond: sides whose ray would be cast far from the device, bucketed on a fine grid
  // (cells of about 2 defer_beyond epsilon, listed by the ball grid's cells) by where that ray would start;
  // served nearest first when the device comes near or no bad ball is left.
  struct DeferredSide {
    int node;
    int side;
    Vec3 where;
    uint64_t seq;
    // The edge when it was set aside (finite, meeting Omega): while the node and the neighbour across the
    // side are the same, Side gives these again bitwise (HopNow reads them instead).
    Vec3 origin = Vec3::Zero();
    Vec3 dir = Vec3::Zero();
    double length = 0.0;
    int neighbor = -1;
    int mirror = -1;       // the side's index in the neighbour's cell
    bool outside = false;  // the node's (Node::outside)
  };
  std::unordered_map<int64_t, std::vector<DeferredSide>> deferred;  // by GridKey(where, defer_cell)
  // A non-empty fine cell of the pool, as its coarse cell lists it (unordered_map keeps its values in place).
  struct FineRef {
    int64_t key;
    std::vector<DeferredSide>* sides;
    Vec3 lo;  // the cell's lowest corner in fine cells from Omega's centre (its index; FineCellGap2)
  };
  std::unordered_map<int64_t, std::vector<FineRef>> deferred_coarse;  // grid_cell -> its non-empty fine cells
  // Which coarse cells list fine cells, one bit each over a box around Omega (OccupiedBit), and their lists
  // (null: none): 32 KB and 2 MB, with defer_beyond > 0 only. The far searches walk these (VisitOccupied).
  std::vector<uint64_t> deferred_occupied;
  std::vector<const std::vector<FineRef>*> coarse_at;
  std::vector<uint64_t> columns_occupied;  // bit y of word x: column (x, y) of deferred_occupied is not empty
  std::vector<int64_t> deferred_emptied_scratch;  // PopDeferred's fine cells emptied by a coarse walk (storage reused)
  uint64_t deferred_seq = 0;
  size_t deferred_count = 0;  // entries in `deferred`, stale ones included
  // The pool's latest entry of each side set aside, by SideKey: its fine cell and seq (an earlier entry of the
  // same side, set aside again by Update, is served the usual way). TakeAnsweredMirror finds it here.
  std::unordered_map<uint64_t, std::pair<int64_t, uint64_t>> deferred_of_side;
  // The far searches' cache (line casts): every live side of the pool stored nearer than far_cache_radius to
  // far_cache_at, the device when the last far walk ran (that walk keeps kFarCacheFactor times the
  // serve_candidates); AddDeferred and TakeDeferred keep it current, sides whose node died are dropped where
  // read. A far search from a point within reach of it needs no walk (FarFromCache). Radius <= 0: none.
  std::vector<DeferredSide> far_cache;
  // DetectAccess's depth-first stack (storage reused; it is not re-entered: `detecting`).
  struct DetectFrame {
    int node;
    int next;
    int end;
  };
  std::vector<DetectFrame> detect_stack;
  bool detecting = false;
  Vec3 far_cache_at = Vec3::Zero();
  double far_cache_radius = -1.0;
  std::vector<ServeCandidate> far_cache_scratch;  // FarFromCache's candidates (storage reused)

  Impl(ProbeDevice& d, const ProbeOptions& o) : device(d), opt(o) {
    opt.Validate();
    max_range = device.max_range();
    const double needed = 2.0 * opt.omega.Inflated(opt.standoff).CircumRadius();
    if (!(max_range >= needed)) {
      std::ostringstream msg;
      msg << "device max_range " << max_range << " m is shorter than the standoff shell's diameter " << needed
          << " m: rays across Omega could not be answered";
      throw std::invalid_argument(msg.str());
    }
    components.resize(opt.interior_points.size());
    attempts.assign(components.size(), 0);
    last_built.assign(components.size(), false);
    grid_cell = opt.omega.CircumRadius() / 16.0;
    omega_tolerance = 1e-9 * opt.omega.CircumRadius();
    // The pool's fine cells tile the ball grid's: defer_cell = grid_cell / m, m <= 32, near D epsilon (or
    // larger): a search within D epsilon then reads the 27 cells around the device, which hold 1/8 of what
    // 27 cells of 2 D epsilon hold (torus at 0.05: 7 % fewer instructions in the core, costs unchanged).
    const double split = std::floor(grid_cell / (opt.defer_beyond * opt.epsilon));
    defer_split = static_cast<int>(std::clamp(split, 1.0, 32.0));
    defer_cell = grid_cell / defer_split;
    if (opt.defer_beyond > 0.0) {
      constexpr size_t n = 2 * kOccupiedHalf;
      deferred_occupied.assign(n * n, 0);
      columns_occupied.assign(n, 0);
      coarse_at.assign(n * n * n, nullptr);
    }
    lazy_motion = opt.planner == Planner::kShortestKnownFree;
    clear = std::max(opt.clearance, device.head_radius());
    // A head travels only along segments it has traversed once (guarded), and the planner's graph holds only
    // traversed edges; with vertex casts it moves eagerly, to every vertex it activates.
    head_lines = clear > 0.0 && opt.cast_from == CastFrom::kLine && lazy_motion;
    if (clear > 0.0 && !head_lines) lazy_motion = false;
    for (size_t k = 0; k < components.size(); ++k) components[k].name = opt.interior_points[k].name;
  }

  // ---------------------------------------------------------------- device access and accounting
  double Elapsed() const { return std::chrono::duration<double>(Clock::now() - start_time).count(); }

  // A budget as written: the fewest significant digits that read back as the same number (50, not 50.000000;
  // 0.05, not 0.050000000000000003).
  static std::string BudgetText(double v) {
    for (int digits = 1;; ++digits) {
      std::ostringstream out;
      out.precision(digits);
      out << v;
      if (digits >= 17 || std::strtod(out.str().c_str(), nullptr) == v) return out.str();
    }
  }

  void CheckBudgets() {
    const Budgets& b = opt.budgets;
    if (b.max_probes > 0 && costs.probes >= b.max_probes)
      throw RunStopped{RunStatus::kBudgetExhausted, "probe budget of " + std::to_string(b.max_probes) + " reached"};
    if (b.max_displacement > 0 && costs.displacement_total >= b.max_displacement)
      throw RunStopped{RunStatus::kBudgetExhausted,
                       "displacement budget of " + BudgetText(b.max_displacement) + " m reached (the move under way ends first)"};
    if (b.max_wall_time_s > 0 && Elapsed() >= b.max_wall_time_s)
      throw RunStopped{RunStatus::kBudgetExhausted,
                       "wall-time budget of " + BudgetText(b.max_wall_time_s) + " s reached"};
  }

  // Moves the device along `path`. A guarded move (the first traversal of a Voronoi edge by a head) returns
  // false when the device's proximity guard stopped it before a contact; every other stop ends the run.
  bool MoveAlong(Polyline path, TrajectoryEvent::Motion motion, bool guarded = false) {
    // Drop repeated points; nothing to do for a path that goes nowhere.
    Polyline clean;
    clean.reserve(path.size());
    for (const Vec3& p : path)
      if (clean.empty() || (p - clean.back()).norm() > 0.0) clean.push_back(p);
    if (clean.size() < 2) return true;
    if (pending_positioning) {
      motion = TrajectoryEvent::Motion::kPositioning;
      pending_positioning = false;
    }
    const auto t0 = Clock::now();
    const MoveReport report = device.Move(clean);
    device_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
    if (!report.ok) clean = ExecutedPrefix(clean, device.position());
    const double length = PathLength(clean);
    costs.displacement_total += length;
    if (motion == TrajectoryEvent::Motion::kDetection) costs.displacement_detection += length;
    else costs.displacement_positioning += length;
    if (opt.record_trajectory) {
      TrajectoryEvent e;
      e.kind = TrajectoryEvent::Kind::kMove;
      e.motion = motion;
      e.path = std::move(clean);
      Emit(std::move(e));
    }
    if (!report.ok && !(guarded && report.blocked))
      throw RunStopped{RunStatus::kDeviceFault, "move failed: " + report.message};
    CheckBudgets();
    return report.ok;
  }

  RayHit Cast(const Vec3& dir) {
    CheckBudgets();
    const auto t0 = Clock::now();
    const RayHit hit = device.Cast(dir);
    device_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
    ++costs.probes;
    if (opt.record_trajectory) {
      TrajectoryEvent e;
      e.kind = TrajectoryEvent::Kind::kProbe;
      e.origin = device.position();
      e.dir = dir;
      e.result = hit;
      Emit(std::move(e));
    }
    if (hit.hit && !(hit.distance > 0.0)) {
      std::ostringstream msg;
      msg << "ray cast from inside or on the object at (" << device.position().transpose() << ")";
      throw RunStopped{RunStatus::kDeviceFault, msg.str()};
    }
    return hit;
  }

  // ---------------------------------------------------------------- nodes and Voronoi geometry
  Vec3 Circumcenter(Cell c) const {
    const Point& p0 = c->vertex(0)->point();
    const Point& p1 = c->vertex(1)->point();
    const Point& p2 = c->vertex(2)->point();
    const Point& p3 = c->vertex(3)->point();
    const Vec3 a = ToVec(p0), b = ToVec(p1), cc = ToVec(p2), d = ToVec(p3);
    const double vol6 = (b - a).dot((cc - a).cross(d - a));
    double scale = 0.0;
    for (const Vec3& e : std::initializer_list<Vec3>{b - a, cc - a, d - a, cc - b, d - b, d - cc})
      scale = std::max(scale, e.norm());
    // Near-flat cells put the circumcentre far away where the inexact construction is noise and can land on
    // the wrong side of the cell's plane: construct those exactly (shared/DESIGN.md).
    constexpr double kFlatRelativeVolume = 1e-7;
    if (std::abs(vol6) > kFlatRelativeVolume * scale * scale * scale) return ToVec(CGAL::circumcenter(p0, p1, p2, p3));
    const auto to_exact = [](const Point& p) { return EK::Point_3(p.x(), p.y(), p.z()); };
    const EK::Point_3 e = CGAL::circumcenter(to_exact(p0), to_exact(p1), to_exact(p2), to_exact(p3));
    return Vec3(CGAL::to_double(CGAL::exact(e.x())), CGAL::to_double(CGAL::exact(e.y())),
                CGAL::to_double(CGAL::exact(e.z())));
  }

  bool Live(int id) const { return (live_bits[static_cast<size_t>(id) >> 6] >> (id & 63)) & 1; }
  // Appends node n to `nodes`, alive or not (a waypoint); returns its id.
  int PushNode(const Node& n, bool alive) {
    const int id = static_cast<int>(nodes.size());
    nodes.push_back(n);
    if (static_cast<size_t>(id >> 6) >= live_bits.size()) live_bits.push_back(0);
    if (static_cast<size_t>(id >> 4) >= filled_bits.size()) filled_bits.push_back(0);
    if (alive) live_bits[static_cast<size_t>(id) >> 6] |= uint64_t{1} << (id & 63);
    return id;
  }

  SideRecord& Rec(int id, int i) { return side_records[nodes[id].records][i]; }
  // The record of side (id, i), to be filled: every write to a record goes through here.
  SideRecord& Filled(int id, int i) {
    filled_bits[static_cast<size_t>(id) >> 4] |= uint64_t{1} << ((id & 15) * 4 + i);
    return Rec(id, i);
  }
  bool MaybeFilled(int id, int i) const {
    return (filled_bits[static_cast<size_t>(id) >> 4] >> ((id & 15) * 4 + i)) & 1;
  }
  const SideRecord& Rec(int id, int i) const { return side_records[nodes[id].records][i]; }

  int CreateNode(Cell c) {
    Node n;
    if (free_side_records.empty()) {
      n.records = static_cast<int>(side_records.size());
      side_records.push_back(SideRecords{});
    } else {
      n.records = free_side_records.back();
      free_side_records.pop_back();
      side_records[n.records] = SideRecords{};
    }
    n.cell = c;
    n.infinite = dt.is_infinite(c);
    if (n.infinite) {
      n.outside = true;
    } else {
      n.pos = Circumcenter(c);
      const double depth = opt.omega.SignedDistance(n.pos);
      n.outside = depth > 0.0;  // !Contains
      n.deep = depth < -omega_tolerance;
    }
    const int id = static_cast<int>(nodes.size());
    if (n.outside) n.prev = id;
    if (n.outside && first_root < 0) first_root = id;
    PushNode(n, true);
    free_adj.emplace_back();
    c->info().node = id;
    ++costs.voronoi_vertices_created;
    return id;
  }

  SideGeometry Side(int id, int i) const {
    SideGeometry g;
    const Node& n = nodes[id];
    const Cell c = n.cell;
    if (n.infinite && c->vertex(i) != dt.infinite_vertex()) return g;  // facet through infinity
    g.finite_facet = true;
    const Cell nb = c->neighbor(i);
    g.neighbor = nb->info().node;
    int idx[3], k = 0;
    for (int j = 0; j < 4; ++j)
      if (j != i) idx[k++] = j;
    const Point& pj = c->vertex(idx[0])->point();
    const Point& pk = c->vertex(idx[1])->point();
    const Point& pl = c->vertex(idx[2])->point();
    g.facet = {ToVec(pj), ToVec(pk), ToVec(pl)};
    Vec3 u = (g.facet[1] - g.facet[0]).cross(g.facet[2] - g.facet[0]).normalized();
    // Orient u exactly: away from this cell's opposite vertex, or, from an infinite cell, toward the finite
    // neighbour's opposite vertex. Only the sign is decided by the predicate, so u is bitwise stable.
    if (!n.infinite) {
      // A finite cell of a 3-dimensional triangulation is positively oriented (CGAL's invariant, which
      // CheckInvariants' is_valid checks), so the predicate's answer follows from i: the facet's vertices in
      // increasing index order, then vertex i, are an even permutation of the cell's for odd i.
      const bool positive = dt.dimension() == 3 ? i % 2 == 1
                                                : CGAL::orientation(pj, pk, pl, c->vertex(i)->point()) == CGAL::POSITIVE;
      if (positive) u = -u;
    } else {
      const Point& q = nb->vertex(nb->index(c))->point();
      if (CGAL::orientation(pj, pk, pl, q) != CGAL::POSITIVE) u = -u;
    }
    g.dir = u;
    Vec3 base;
    double s_lo, s_hi;
    if (!n.infinite) {
      base = n.pos;
      s_lo = 0.0;
      s_hi = nodes[g.neighbor].infinite ? kInf : std::max(0.0, (nodes[g.neighbor].pos - base).dot(u));
    } else {
      // The infinite vertex is clipped on the facet's own dual line (shared/DESIGN.md): it survives while
      // its finite neighbour is replaced.
      base = ToVec(CGAL::circumcenter(pj, pk, pl));
      s_lo = -kInf;
      s_hi = (nodes[g.neighbor].pos - base).dot(u);
    }
    if (!n.infinite && n.deep && s_hi < kInf) {
      // Without the clip when both ends of the edge, the node and its far end on this line, lie inside Omega
      // by more than the tolerance: Omega is convex, so the clip would give lo = 0 and hi = s_hi (its roots
      // are off by far less than the margin), and the origin is the node itself. (Torus 0.05: ~5 % of the
      // core's instructions.)
      if (!(s_hi > 0.0)) return g;
      if (opt.omega.SignedDistance(base + s_hi * u) < -omega_tolerance) {
        g.meets_omega = true;
        g.origin = base;
        g.length = s_hi;
        return g;
      }
    }
    double s_in = 0, s_out = 0;
    if (!opt.omega.ClipLine(base, u, &s_in, &s_out)) return g;
    const double lo = std::max(s_lo, s_in);
    const double hi = std::min(s_hi, s_out);
    if (!(hi > lo)) return g;
    const Vec3 origin = lo == 0.0 ? base : Vec3(base + lo * u);
    // A nearly degenerate facet puts its circumcentre (the base of the line) so far away that the clip loses
    // all precision: an origin off Omega's boundary is noise (measured: 1.0 m from the centre of an Omega of
    // radius 0.1 m, on the mug), and such a line is taken as missing Omega.
    if (opt.omega.SignedDistance(origin) > omega_tolerance) return g;
    g.meets_omega = true;
    g.origin = origin;
    g.length = hi - lo;
    return g;
  }

  void Record(SideRecord* r, const SideGeometry& g, const RayHit& hit) const {
    Fill(r, g, hit.hit, hit.distance, hit.point, 0.0, hit.hit ? hit.distance : max_range);
  }

  // What a record says of the current edge: +1 hit within, 0 free, -1 unknown.
  static int Answer(const SideRecord& r, const SideGeometry& g) {
    if (!r.cast) return -1;
    if (r.hit && r.t_hit <= g.length) return 1;
    if (r.free_from <= 0.0 && r.free_to >= g.length) return 0;
    return -1;
  }

  double BallRadius(const SideGeometry& g, const Vec3& center) const { return (center - g.facet[0]).norm(); }

  // ---------------------------------------------------------------- motion planning (paper's strategy)
  // Node ids from `id` up its prev chain to the last vertex inside Omega.
  std::vector<int> Chain(int id) const {
    std::vector<int> chain;
    int x = id;
    while (true) {
      chain.push_back(x);
      const int p = nodes[x].prev;
      if (p < 0) throw std::logic_error("Chain: inactive vertex on a stored path");
      if (nodes[p].outside) break;
      x = p;
    }
    return chain;
  }

  // A free path from the device's current location to `target_node` (inside Omega, active) or, when
  // target_node < 0, to the point `target` outside Omega's interior. Up the prev chain, around the shell,
  // down; when the two chains meet, through their common vertex instead.
  Polyline PlanPath(int target_node, const Vec3& target) const {
    Polyline path{device.position()};
    std::vector<int> up = device_node >= 0 ? Chain(device_node) : std::vector<int>{};
    std::vector<int> down = target_node >= 0 ? Chain(target_node) : std::vector<int>{};
    std::unordered_map<int, int> in_up;
    for (size_t k = 0; k < up.size(); ++k) in_up.emplace(up[k], static_cast<int>(k));
    int meet_up = -1, meet_down = -1;
    for (size_t k = 0; k < down.size(); ++k) {
      auto it = in_up.find(down[k]);
      if (it != in_up.end()) {
        meet_up = it->second;
        meet_down = static_cast<int>(k);
        break;
      }
    }
    if (meet_up >= 0) {
      for (int k = 1; k <= meet_up; ++k) path.push_back(nodes[up[k]].pos);
      for (int k = meet_down - 1; k >= 0; --k) path.push_back(nodes[down[k]].pos);
      return path;
    }
    for (size_t k = 1; k < up.size(); ++k) path.push_back(nodes[up[k]].pos);
    if (!up.empty()) path.push_back(nodes[up.back()].anchor);
    const Vec3 exit = path.back();
    const Vec3 entry = down.empty() ? target : nodes[down.back()].anchor;
    const Polyline shell = Shell(exit, entry);
    path.insert(path.end(), shell.begin() + 1, shell.end());
    for (int k = static_cast<int>(down.size()) - 1; k >= 0; --k) path.push_back(nodes[down[k]].pos);
    return path;
  }

  double ShellStep() const { return 0.1 * opt.omega.CircumRadius(); }

  // The way around Omega from a to b. Planner::kShortestKnownFree rises only as far as a short hop needs (a
  // quarter of the chord; at least kMinLift of the standoff, at most the standoff): anything outside Omega is
  // free (A2). A head rises at least four radii: ShellPath's chords dip by up to half the lift toward Omega,
  // so it keeps two radii from Omega, which holds O (measured, MuJoCo scenarios with a 1 mm head, nearest +
  // shortest with reuse, deferral and nearest-first visits: ellipsoid 16.3 -> 14.7, two spheres 28.0 -> 24.1,
  // torus 33.0 -> 31.9 displacement per sample and epsilon). The paper's planner keeps the full standoff.
  Polyline Shell(const Vec3& a, const Vec3& b) const {
    constexpr double kMinLift = 0.05, kLiftPerChord = 0.25;
    const double low = std::min(std::max(kMinLift * opt.standoff, 4.0 * clear), opt.standoff);
    const double lift = opt.planner == Planner::kPaper ? opt.standoff
                                                       : std::clamp(kLiftPerChord * (b - a).norm(), low, opt.standoff);
    return ShellPath(opt.omega, lift, a, b, ShellStep());
  }

  // Planner::kShortestKnownFree (issue 9): Dijkstra over every segment known to be free (stored paths and
  // free Voronoi edges between roadmap nodes, current and former), grown from the inside end of the move,
  // completed either through the other end's prev chain or out through an anchor and along the shell.
  // Bounded: after kMaxExpansions settled nodes the best completion found so far is taken, and the paper's
  // path when there is none.
  // A path is wanted only when shorter than `bound` [m]: the search stops at that distance and returns an
  // empty path when it found none (CastFrom::kLine compares the planned way with a hop onto the line).
  Polyline ShortestPath(int target_node, const Vec3& target, double bound = kInf) const {
    bool capped = false;
    Polyline path = ShortestPathSearch(target_node, target, bound, /*components=*/true, &capped);
    if (opt.check_invariants) {  // the components' bound against the search without it (same length, or shorter)
      bool capped_without = false;
      const Polyline without = ShortestPathSearch(target_node, target, bound, /*components=*/false, &capped_without);
      const double a = path.empty() ? kInf : PathLength(path), b = without.empty() ? kInf : PathLength(without);
      const bool same = a == b || std::abs(a - b) <= 1e-9 * (1.0 + std::min(a, b));
      // A search stopped at its cap proves nothing; once the other one stopped there, this one may be shorter.
      const bool wrong = !capped && (capped_without ? a > b && !same : !same);
      if (wrong)
        throw std::logic_error("ShortestPath: the free graph's components changed the way found");
    }
    return path;
  }
  // `components`: bound the search by the free graph's components (ShortestPath checks it against none).
  // *capped: the search stopped at kMaxExpansions.
  Polyline ShortestPathSearch(int target_node, const Vec3& target, double bound, bool components,
                              bool* capped) const {
    // With line casts a move that must be made (no bound) is rare and searches wider: when the search gives
    // up, the paper's way is taken, which can cross the whole shell (chair at 0.05: 53 moves of 46 m on
    // average; 11.8 -> 11.4 displacement per sample and epsilon, at the same core time). With vertex casts
    // every ray needs such a move: 100000 took the torus at 0.025 from 91.8 to 73.8 at 1.5-2x the core time.
    // A bounded search (is there a way shorter than a hop of a few epsilon?) settles in a few dozen nodes
    // when there is one; 8 % of them ran into the thousands and made 81 % of the planner's work (torus
    // 0.025): capped at 100, the costs stay within 1 % on the seven default shapes (at 40 the torus at 0.2
    // went from 9.3 to 10.4 displacement per sample and epsilon).
    // A head's line casts have no paper's way to fall back on (it may climb edges the head never moved
    // along): an unbounded search for them runs to the end.
    const int kMaxExpansions = bound < kInf ? 100
                               : head_lines ? std::numeric_limits<int>::max()
                               : opt.cast_from != CastFrom::kLine ? 4000
                                                                  : 100000;
    const bool to_node = target_node >= 0;
    const int root = to_node ? target_node : device_node;
    if (root < 0) return PlanPath(target_node, target);
    // The other end of the move: the device's chain (to a node) or an outside point.
    while (search.size() < nodes.size()) search.push_back(SearchState{});
    ++search_id;
    Vec3 other_exit = to_node ? device.position() : target;
    double other_exit_cost = 0.0;
    std::vector<int>& chain = search_chain;
    chain.clear();
    if (to_node && device_node >= 0) {
      // Up the chain only as far as `bound`: a way through a vertex farther up (or around Omega from its
      // top) is longer than the bound, and the bounded search returns only shorter ones.
      double d = 0.0;
      bool truncated = false;
      for (int x = device_node;;) {
        if (!chain.empty()) d += (nodes[x].pos - nodes[chain.back()].pos).norm();
        if (d > bound) {
          truncated = true;
          break;
        }
        chain.push_back(x);
        if (search[x].chain_stamp != search_id) search[x].chain_stamp = search_id, search[x].chain_dist = d;
        if (nodes[x].unwalked) {  // the head never moved up from here: the chain ends for it
          truncated = true;
          break;
        }
        const int p = nodes[x].prev;
        if (p < 0) throw std::logic_error("ShortestPath: inactive vertex on a stored path");
        if (nodes[p].outside) break;
        x = p;
      }
      other_exit = nodes[chain.back()].anchor;
      other_exit_cost = truncated ? kInf : d + (nodes[chain.back()].pos - other_exit).norm();
    }
    // A*: every completion ends at `goal` (the device, or the outside target), so the straight distance
    // to it bounds the rest of the way from below (and is consistent).
    const Vec3 goal = to_node ? device.position() : target;
    // When no free edges join the two ends (a point's chain lies in the device's component: its links are free
    // edges; a head's may not be), every completion leaves through an anchor and along the shell to
    // other_exit and down the chain: the straight way to other_exit plus the chain's part bounds it too
    // (also consistent). Before, such a search settled every node nearer than the shell's way (chair at 0.1:
    // 43 moves, 1.6 M settled nodes, 7 at the 100000 cap; 7 % of the run's time).
    const bool apart = components && to_node && device_node >= 0 && !head_lines &&
                       FreeComponent(root) != FreeComponent(device_node);
    if (apart && !(other_exit_cost < kInf)) return bound < kInf ? Polyline{} : PlanPath(target_node, target);
    const auto rest = [&](const Vec3& x) {
      const double straight = (x - goal).norm();
      return apart ? std::max(straight, (x - other_exit).norm() + other_exit_cost) : straight;
    };
    // A min-heap of (distance so far + rest's bound, node), its storage reused.
    std::vector<SearchItem>& open = search_open;
    open.clear();
    auto relax = [&](int x, double d, int parent) {
      SearchState& st = search[x];
      if (st.stamp == search_id && st.dist <= d) return;
      st.stamp = search_id;
      st.dist = d;
      st.parent = parent;
      const double f = d + rest(nodes[x].pos);
      // An item at or past the bound would only be popped to end the search: not queued. The heap's order
      // of the others is that of their (f, node) pairs, so the search is the same.
      if (f >= bound) return;
      open.emplace_back(f, x);
      std::push_heap(open.begin(), open.end(), std::greater<SearchItem>());
    };
    relax(root, 0.0, -1);
    double best = kInf;
    int best_node = -1;
    bool best_via_shell = false;
    int expansions = 0;
    while (!open.empty()) {
      std::pop_heap(open.begin(), open.end(), std::greater<SearchItem>());
      const auto [f, x] = open.back();
      open.pop_back();
      const double d = search[x].dist;
      if (f > d + rest(nodes[x].pos)) continue;  // superseded
      if (f >= best || f >= bound) break;
      if (++expansions > kMaxExpansions) {
        *capped = true;
        break;
      }
      if (search[x].chain_stamp == search_id && d + search[x].chain_dist < best)
        best = d + search[x].chain_dist, best_node = x, best_via_shell = false;
      const int p = nodes[x].prev;
      if (p >= 0 && nodes[p].outside && !nodes[x].unwalked) {
        // The way around Omega is at least its chord: build it only when that could beat the best.
        const double out = d + (nodes[x].pos - nodes[x].anchor).norm() + other_exit_cost;
        if (out + (other_exit - nodes[x].anchor).norm() < std::min(best, bound)) {
          const double c = out + PathLength(Shell(nodes[x].anchor, other_exit));
          if (c < best) best = c, best_node = x, best_via_shell = true;
        }
      }
      ForEachFreeNeighbor(x, [&](int y) { relax(y, d + (nodes[y].pos - nodes[x].pos).norm(), x); });
    }
    // With a head's line casts the paper's way may climb edges the head never traversed: none then.
    if (best_node < 0) return bound < kInf || head_lines ? Polyline{} : PlanPath(target_node, target);
    // x -> ... -> root, following the search tree.
    std::vector<int> tree;
    for (int x = best_node; x >= 0; x = search[x].parent) tree.push_back(x);
    Polyline path{device.position()};
    if (to_node) {
      if (best_via_shell) {
        if (device_node >= 0) {
          for (size_t k = 1; k < chain.size(); ++k) path.push_back(nodes[chain[k]].pos);
          path.push_back(other_exit);
        }
        const Polyline shell = Shell(path.back(), nodes[best_node].anchor);
        path.insert(path.end(), shell.begin() + 1, shell.end());
      } else {
        for (size_t k = 1; k < chain.size() && chain[k - 1] != best_node; ++k) path.push_back(nodes[chain[k]].pos);
      }
      for (int x : tree) path.push_back(nodes[x].pos);
    } else {
      for (int k = static_cast<int>(tree.size()) - 1; k >= 0; --k) path.push_back(nodes[tree[k]].pos);
      path.push_back(nodes[best_node].anchor);
      const Polyline shell = Shell(nodes[best_node].anchor, target);
      path.insert(path.end(), shell.begin() + 1, shell.end());
    }
    return path;
  }

  Polyline Plan(int target_node, const Vec3& target) const {
    return opt.planner == Planner::kShortestKnownFree ? ShortestPath(target_node, target)
                                                      : PlanPath(target_node, target);
  }

  // @returns whether the device is at node id: always, but with a head's line casts (head_lines), where the
  // planner knows no way the head traversed to it and no straight guarded move reached it.
  bool GoToNode(int id, TrajectoryEvent::Motion motion) {
    if (device_node == id) return true;
    const Polyline planned = Plan(id, Vec3::Zero());
    const int from = device_node;
    const Vec3 here = device.position();
    if (Shortcut(nodes[id].pos, planned, motion)) {
      JoinTraversed(from, here, id);  // traversed: the roadmap may use it
    } else if (!planned.empty()) {
      MoveAlong(planned, motion);
    } else {
      // head_lines: the way the head traversed to node id may leave Omega elsewhere than the device's (the
      // search from id completes through the device's chain, which stops at a vertex the head never moved
      // up from): out of Omega first, nearest to id, then in from there.
      if (!head_lines || device_node < 0 || free_adj[id].head < 0) return false;
      const Vec3 out = nodes[id].pos - opt.omega.center;
      GoToOutsidePoint(opt.omega.BoundaryPoint(out.norm() > 0.0 ? Vec3(out.normalized()) : Vec3::UnitZ()), motion);
      const Polyline in = Plan(id, Vec3::Zero());
      if (in.empty()) return false;
      MoveAlong(in, motion);
    }
    device_node = id;
    return true;
  }

  // The device moved straight from `here` (at node `from`, or outside Omega when from < 0) to node `to`: the
  // segment joins the roadmap. For a head's line casts a move from outside Omega hangs a waypoint at `here`
  // off a root (its way out), so every node the head stands at has a way out the head traversed.
  void JoinTraversed(int from, const Vec3& here, int to) {
    if (from >= 0 && !nodes[from].outside) {
      AddFreeEdge(from, to);
    } else if (head_lines && from < 0) {
      const int entry = CreateWaypoint(here, first_root);
      nodes[entry].anchor = here;
      AddFreeEdge(entry, to);
    }
  }

  // With a head the planner's way runs over segments the head has traversed (stored paths, earlier
  // traversals), which wind along former Voronoi edges, and around Omega. Straight to `to` (an active node,
  // which the head has entered, or a point of Omega's boundary) is tried instead when that saves more than
  // ProbeOptions::ray_cost epsilon: under a ray that finds the way free for twice the clearance beyond `to`
  // (as for entering a vertex), guarded like every first traversal. Stopped by the guard, the device comes
  // back along what it traversed, and the caller takes the planned way. Measured (MuJoCo, 1 mm head, nearest
  // + shortest with reuse, deferral and nearest-first visits; to nodes, then to boundary points too): two
  // spheres 28.0 -> 24.1 -> 19.0 displacement per sample and epsilon at 6.94 -> 6.94 -> 7.58 rays per sample,
  // torus 33.0 -> 32.0 -> 31.2, ellipsoid 14.7 either way.
  // @returns whether the device is at `to`.
  bool Shortcut(const Vec3& to, const Polyline& planned, TrajectoryEvent::Motion motion) {
    if (!(clear > 0.0) || opt.planner != Planner::kShortestKnownFree) return false;
    const Vec3 here = device.position();
    const double d = (to - here).norm();
    const double known = planned.empty() ? kInf : PathLength(planned);  // empty: no known way (head_lines)
    if (!(d > 0.0) || known <= d + opt.ray_cost * opt.epsilon) return false;
    const RayHit way = Cast((to - here) / d);
    if (way.hit && way.distance <= d + 2.0 * clear) return false;
    if (!MoveAlong({here, to}, motion, /*guarded=*/true)) {
      ++costs.guarded_stops;
      MoveAlong({device.position(), here}, motion);
      return false;
    }
    ++costs.shortcuts;
    return true;
  }

  void GoToOutsidePoint(const Vec3& p, TrajectoryEvent::Motion motion) {
    if (device_node < 0 && device.position() == p) return;
    const Polyline planned = Plan(-1, p);
    if (!Shortcut(p, planned, motion)) {
      // The head came along segments it traversed, which lead out of Omega (JoinTraversed).
      if (planned.empty()) throw std::logic_error("GoToOutsidePoint: no traversed way out of Omega");
      MoveAlong(planned, motion);
    }
    device_node = -1;
  }

  // ---------------------------------------------------------------- PROBE and DETECT_ACCESS (Figure 2)
  // Answers PROBE for the edge dual to facet (id, i) from node id, casting only when no record answers.
  // @pre the device is at node id when id is inside Omega, unless it moves lazily.
  // @returns 1 (the dual facet is in Del^v), 0 (the edge is free), -1 (a head's line casts found no point
  // of the line to cast from: the edge stays unanswered, Costs::unanswered_edges).
  int Resolve(int id, int i, const SideGeometry& g) {
    // An edge known free from its other end need not be cast again; one crossing S seen from the other end
    // is not free either, and its dual facet is already in Del^v through that end's record.
    const int known = KnownAnswer(id, i, g);
    if (known >= 0) return known;
    const int w = g.neighbor;
    const uint64_t key = opt.reuse_lines ? LineKey(id, i) : 0;
    if (key != 0 && Remember(key, g, &Filled(id, i))) {
      ++costs.reused_answers;
    } else {
      const bool answered =
          opt.cast_from == CastFrom::kLine && (clear == 0.0 || head_lines) && CastAlongLine(id, i, g);
      if (!answered) {
        if (!nodes[id].outside && head_lines && device_node != id) {
          if (head_unanswered.count(SideKey(id, i)) != 0) return -1;
          if (!HeadLineAnswer(id, i, g)) {
            head_unanswered.insert(SideKey(id, i));
            return -1;
          }  // it filled the record
        } else {
          if (nodes[id].outside) GoToOutsidePoint(g.origin, TrajectoryEvent::Motion::kDetection);
          else if (lazy_motion) GoToNode(id, TrajectoryEvent::Motion::kDetection);
          Record(&Filled(id, i), g, Cast(g.dir));
        }
      }
      if (key != 0) line_memory.Add(key, LineRay{g.origin, g.dir, Rec(id, i)});
    }
    SideRecord& rec = Rec(id, i);
    if (rec.hit && rec.t_hit <= g.length) {
      const double radius = BallRadius(g, rec.point);
      if (radius > opt.epsilon) PushBall(BallEntry{radius, id, i, rec.version, ball_seq++});
      TakeAnsweredMirror(id, i, g);
      return 1;
    }
    if (!nodes[id].outside && !nodes[w].outside && clear == 0.0) AddFreeEdge(id, w);
    TakeAnsweredMirror(id, i, g);
    return 0;
  }

  // ProbeOptions::reuse_lines: the facet of side (id, i) by its samples' indices (0 when they do not fit).
  uint64_t LineKey(int id, int i) const {
    const Cell c = nodes[id].cell;
    std::array<uint64_t, 3> v{};
    int k = 0;
    for (int j = 0; j < 4; ++j)
      if (j != i) v[k++] = static_cast<uint64_t>(c->vertex(j)->info().sample);
    std::sort(v.begin(), v.end());
    if (v[2] >= (uint64_t{1} << 21)) return 0;
    return ((v[0] << 42) | (v[1] << 21) | v[2]) + 1;
  }

  // Fills *r from an earlier ray along the same line when one answers the edge g: a hit of S on it by a ray
  // cast along g's direction (+1; any point of e and S is a surface Delaunay ball's centre, and the ray enters
  // O there, as ExtractMesh's orientation assumes), or a free stretch covering it (0). A record's line is
  // parametrized from its own origin along its own direction, which is g's or its opposite.
  bool Remember(uint64_t key, const SideGeometry& g, SideRecord* r) const {
    for (const LineRay* it = line_memory.Find(key); it != nullptr; it = it->next >= 0 ? &line_memory.Next(*it) : nullptr) {
      const LineRay& ray = *it;
      const SideRecord& m = ray.rec;
      const double same = ray.dir.dot(g.dir) > 0.0 ? 1.0 : -1.0;
      const double t0 = (g.origin - ray.origin).dot(ray.dir);  // g's start on m's line
      const double t1 = t0 + same * g.length;
      const double lo = std::min(t0, t1), hi = std::max(t0, t1);
      // A hit is taken from a ray cast the same way only: the ray enters O there, which orients the facet.
      const bool hit = same > 0.0 && m.hit && m.t_hit >= lo && m.t_hit <= hi;
      if (!hit && !(lo >= m.free_from && hi <= m.free_to)) continue;
      const double t_hit = hit ? std::clamp(same * (m.t_hit - t0), 0.0, g.length) : 0.0;
      // Free as far along g as m saw (HasClearance asks how far past g's end the line is free).
      const double free_to = same > 0.0 ? m.free_to - t0 : t0 - m.free_from;
      Fill(r, g, hit, t_hit, m.point, 0.0, hit ? t_hit : std::max(free_to, g.length));
      return true;
    }
    return false;
  }

  // CastFrom::kLine (issue 9): answers PROBE for the edge dual to facet (id, i) with rays from the point x of
  // the edge that is nearest to the device, instead of travelling to the edge's active end (for a root: out
  // to where the edge enters Omega). A ray from the device to x certifies the hop; x becomes a waypoint of
  // the roadmap (a node without a cell, joined to where the device stood). The ray from x along the edge
  // answers when it meets S on the edge (Del_|S holds the facet; the hit enters O, as a cast from the edge's
  // start would); otherwise a ray from x back toward the edge's start must find that part free too. When x
  // would lie past the far end, x is the far end and only the ray back answers (the edge free). When the
  // hop (ProbeOptions::ray_cost epsilon per extra ray) is not the cheapest way, or fails, the device goes to
  // the edge's start straight under a ray when that ray is free, else along the planned way.
  // Fills the record and returns true when it answered; false (record untouched) to cast the paper's way
  // from the edge's start, where the device then usually stands.
  bool CastAlongLine(int id, int i, const SideGeometry& g) {
    if (device_node == id) return false;  // at the vertex: the paper's ray is the cheapest
    const Vec3 here = device.position();
    const bool root = nodes[id].outside;
    // Behind an active vertex (s < 0) the line is fine too: a ray from there whose first hit lies beyond the
    // vertex answers exactly as the vertex's own. Behind a root's start the line leaves Omega: not used.
    double s = (here - g.origin).dot(g.dir);
    if (root) s = std::max(0.0, s);
    // A head's device reaches only so far past Omega (a gantry's travel): x stays inside Omega behind it too.
    double s_in = 0.0, s_out = 0.0;
    if (clear > 0.0 && s < 0.0) s = opt.omega.ClipLine(g.origin, g.dir, &s_in, &s_out) ? std::max(s, s_in) : 0.0;
    // Past the edge's far end the far end is the edge's point nearest to the device: a ray from there back
    // along the edge answers it when it finds the edge free (a hit there is where a ray cast the other way
    // enters O, which would misorient the facet: then the edge's start is used instead).
    const bool past_end = s >= g.length;
    if (past_end) s = g.length;
    const Vec3 x = g.origin + s * g.dir;
    const double d = (x - here).norm();
    // Hop onto the line (one extra ray), straight to the edge's start (one extra ray), or the planned way
    // (known free segments; for a root out of Omega and along the shell), which is at least `direct` long:
    // the cheapest is taken, and the planner runs only when the hop does not beat `direct`.
    const double ray = opt.ray_cost * opt.epsilon;
    const double hop = d + ray;
    const double direct = (g.origin - here).norm();
    if (hop >= direct) {
      if (hop >= direct + ray && GoStraightToStart(id, g)) return false;
      if (past_end) {
        // No planner for the far end (it would run for most sides of a vertex the device left): straight to
        // the start when that is free, else the hop (measured: torus 0.05, 42.1 -> 33.9 displacement per
        // sample and epsilon at the old core time; with the planner 32.6 at twice the core time).
        if (GoStraightToStart(id, g)) return false;
      } else {
        const Polyline planned = root ? ShortestPath(-1, g.origin, hop) : ShortestPath(id, Vec3::Zero(), hop);
        if (!planned.empty() && hop >= PathLength(planned)) {
          MoveAlong(planned, TrajectoryEvent::Motion::kDetection);
          device_node = root ? -1 : id;
          return false;
        }
      }
    }
    if (d > 0.0) {
      // A point's hop is certified by a ray. A head's is certified by its guard, which stops it free beside S
      // (with a ray that must find room for twice the clearance past x: MuJoCo torus 19.7 -> 11.1 rays per
      // sample, 7.38 -> 7.53 displacement per sample and epsilon, 11 -> 35 guarded stops without it).
      if (!head_lines) {
        const RayHit way = Cast((x - here) / d);
        if (way.hit && way.distance <= d) {  // S lies between the device and the edge
          GoStraightToStart(id, g);
          return false;
        }
      }
      if (!MoveAlong({here, x}, TrajectoryEvent::Motion::kDetection, clear > 0.0)) {
        ++costs.guarded_stops;
        MoveAlong({device.position(), here}, TrajectoryEvent::Motion::kDetection);
        GoStraightToStart(id, g);
        return false;
      }
      // From outside Omega (device_node < 0, the device on Omega's boundary) the waypoint hangs off a root.
      const int from = device_node >= 0 ? device_node : nodes[id].outside ? id : first_root;
      const int waypoint = CreateWaypoint(x, from);
      if (device_node < 0) nodes[waypoint].anchor = here;
      device_node = waypoint;
    }
    SideRecord& r = Filled(id, i);
    if (past_end) {
      const RayHit back = Cast(-g.dir);
      if (back.hit && back.distance <= g.length) {  // S on the edge, seen from its far end
        GoStraightToStart(id, g);
        return false;
      }
      Fill(&r, g, false, 0.0, Vec3::Zero(), 0.0, g.length);
      return true;
    }
    const RayHit ahead = Cast(g.dir);
    const double t_ahead = ahead.hit ? s + ahead.distance : kInf;
    if (s < 0.0 && t_ahead <= 0.0) {  // S between x and the vertex
      GoStraightToStart(id, g);
      return false;
    }
    double free_from = std::max(0.0, s);
    if (!(t_ahead <= g.length) && s > 0.0) {
      const RayHit back = Cast(-g.dir);
      if (back.hit && back.distance <= s) {  // S between the edge's start and x (twice)
        GoStraightToStart(id, g);
        return false;
      }
      free_from = 0.0;
    }
    Fill(&r, g, ahead.hit, t_ahead, ahead.point, free_from, ahead.hit ? t_ahead : s + max_range);
    return true;
  }

  // CastFrom::kLine: moves straight to the start of the edge dual to facet (id, i) (the vertex, or where a
  // root's edge enters Omega) when a ray finds the segment free (a head: and twice its clearance past the
  // start, guarded); the segment joins the roadmap.
  // @returns whether the device is there.
  bool GoStraightToStart(int id, const SideGeometry& g) {
    const Vec3 here = device.position();
    const double length = (g.origin - here).norm();
    if (!(length > 0.0)) return false;
    const RayHit way = Cast((g.origin - here) / length);
    if (way.hit && way.distance <= length + 2.0 * clear) return false;
    const int from = device_node;
    if (!MoveAlong({here, g.origin}, TrajectoryEvent::Motion::kDetection, clear > 0.0)) {  // a head's guard
      ++costs.guarded_stops;
      MoveAlong({device.position(), here}, TrajectoryEvent::Motion::kDetection);
      return false;
    }
    if (nodes[id].outside) {
      device_node = -1;
    } else {
      JoinTraversed(from, here, id);
      device_node = id;
    }
    return true;
  }

  // A head's line casts (head_lines) when CastAlongLine did not answer the edge of vertex id (inside Omega)
  // and the device is not at id: from a point of the line behind the vertex that a straight guarded hop
  // reaches (LineHop), from the vertex along a way the head traversed or a straight guarded move, else from
  // where the line crosses Omega's boundary (LineFromOmega) or from the vertex reached down its stored path
  // (WalkDown). A first hit past the vertex answers as the vertex's own cast would. Fills the record; false
  // when S hides the edge from all of them.
  bool HeadLineAnswer(int id, int i, const SideGeometry& g) {
    if (LineHop(id, i, g) >= 0) {
      ++costs.line_answers;
      return true;
    }
    if (GoToNode(id, TrajectoryEvent::Motion::kDetection)) {
      Record(&Filled(id, i), g, Cast(g.dir));
      return true;
    }
    // Down the stored path, or from Omega's boundary: the shorter of the two first, by straight distances
    // (mujoco_torus: 61.1 -> 54.9 m beside walking first).
    std::vector<int> down;
    int top = -1;
    const bool walkable = StoredPathDown(id, &down, &top);
    double walk = kInf, trip = kInf;
    if (walkable) {
      Polyline way{device.position(), top >= 0 ? nodes[top].pos : nodes[down.back()].anchor};
      for (auto k = down.rbegin(); k != down.rend(); ++k) way.push_back(nodes[*k].pos);
      walk = PathLength(way);
    }
    double s_in = 0.0, s_out = 0.0;
    if (opt.omega.ClipLine(g.origin, g.dir, &s_in, &s_out)) trip = (g.origin + s_in * g.dir - device.position()).norm();
    const auto walked = [&] {
      if (!walkable || !WalkDown(down, top)) return false;
      Record(&Filled(id, i), g, Cast(g.dir));
      return true;
    };
    const auto from_omega = [&] {
      if (LineFromOmega(id, i, g) < 0) return false;
      ++costs.line_answers;
      return true;
    };
    return walk <= trip ? walked() || from_omega() : from_omega() || walked();
  }

  // head_lines: the stored path of vertex id (its prev chain, free edges a point would have walked) up to the
  // nearest node on it that the head reaches (one on the roadmap: *top; -1: the anchor where the path
  // enters Omega), as *down = id, prev(id), ... (the nodes to walk to, last first). False when a link of it
  // stopped the head's guard before (WalkDown).
  bool StoredPathDown(int id, std::vector<int>* down, int* top) const {
    *top = -1;
    for (int x = id;;) {
      if (nodes[x].blocked_up) return false;
      down->push_back(x);
      const int p = nodes[x].prev;
      if (p < 0 || p == x) return false;
      if (nodes[p].outside) return true;
      if (p == device_node || free_adj[p].head >= 0) {
        *top = p;
        return true;
      }
      x = p;
    }
  }

  // head_lines: walks down a stored path (StoredPathDown), each link a guarded first traversal that then
  // joins the roadmap. A link the guard stops is marked and not tried again. @returns whether the device is
  // at down[0].
  bool WalkDown(const std::vector<int>& down, int top) {
    if (top >= 0) {
      if (!GoToNode(top, TrajectoryEvent::Motion::kDetection)) return false;
    } else {
      GoToOutsidePoint(nodes[down.back()].anchor, TrajectoryEvent::Motion::kDetection);
    }
    for (int k = static_cast<int>(down.size()) - 1; k >= 0; --k) {
      const int c = down[static_cast<size_t>(k)];
      const Vec3 here = device.position();
      const int from = device_node;
      if (!MoveAlong({here, nodes[c].pos}, TrajectoryEvent::Motion::kDetection, /*guarded=*/true)) {
        // As for a first traversal with vertex casts (TurnBack): the surface point found there is inserted
        // (while farther than epsilon / 2 from every sample), which removes the edge where it is current.
        QueueNearbySurfacePoint();
        ++costs.guarded_stops;
        MoveAlong({device.position(), here}, TrajectoryEvent::Motion::kDetection);
        nodes[c].blocked_up = true;
        return false;
      }
      JoinTraversed(from, here, c);
      device_node = c;
    }
    return true;
  }

  // A roadmap node without a cell at a free point x, joined to node `from` by a free segment: its stored path
  // goes through `from` (P1 holds for it as for `from`).
  int CreateWaypoint(const Vec3& x, int from) {
    Node n;
    n.pos = x;
    n.prev = from;
    const int id = PushNode(n, false);
    free_adj.emplace_back();
    if (!nodes[from].outside) AddFreeEdge(from, id);
    return id;
  }

  // A head of radius `clear` may enter the far vertex of this free edge: S is not within 2 * clear ahead of
  // it along the edge (casting the edge's ray from here if only its other end had answered), and its empty
  // Delaunay ball is wider than 2 * clear. When S is seen just beyond the vertex, the hit h is queued for
  // insertion: it lies inside the vertex's empty ball (|h - v| < 2 clear < R), so inserting it destroys the
  // vertex. It is inserted only while farther than epsilon / 2 from every sample (a bad ball's centre is
  // farther than epsilon), so samples stay epsilon / 2 apart and a packing argument still bounds their
  // number: the run terminates, and the output guarantees, which hold for any samples of S once no bad ball
  // is left, are untouched. (With spacing epsilon, the reference torus at gantry scale kept vertices no head
  // could enter and ended with 36 boundary edges; with epsilon / 2 it closes.)
  bool HasClearance(int id, int i, const SideGeometry& g) {
    const Node& far = nodes[g.neighbor];
    const Cell fc = far.cell;
    if ((far.pos - ToVec(fc->vertex(0)->point())).norm() <= 2.0 * clear) return false;
    SideRecord& r = Filled(id, i);
    if (!r.cast) {
      if (nodes[id].outside) GoToOutsidePoint(g.origin, TrajectoryEvent::Motion::kDetection);
      else if (lazy_motion) GoToNode(id, TrajectoryEvent::Motion::kDetection);
      Record(&r, g, Cast(g.dir));
    }
    if (r.free_to >= g.length + 2.0 * clear) return true;
    if (r.hit) blocked_hits.push_back(r.point);
    return false;
  }

  // A blocked hit still farther than epsilon / 2 from every sample, oldest first; false when there is none.
  bool PopBlockedHit(Vec3* p, double* spacing, Cell* hint) {
    while (!blocked_hits.empty()) {
      const Vec3 h = blocked_hits.front();
      blocked_hits.pop_front();
      const Vertex v = dt.nearest_vertex(ToPoint(h));
      const double d = (ToVec(v->point()) - h).norm();
      if (d > 0.5 * opt.epsilon) {
        *p = h;
        *spacing = d;
        *hint = v->cell();
        return true;
      }
    }
    return false;
  }

  // The head's guard stopped the move along the free edge (id, i) beside S: a surface point near where it
  // stopped (the nearest first hit of a pencil of 14 rays, axes and diagonals, within 8 head radii: S lies
  // within about two head radii, and for S locally a plane one of the 14 rays meets it within 2.5 of them)
  // is queued for insertion like a blocked hit (see HasClearance); it lies inside the empty balls of the
  // edge's points, so inserting it removes the edge. Then the device goes back where the move started.
  void TurnBack(int id, const SideGeometry& g) {
    QueueNearbySurfacePoint();
    ++costs.guarded_stops;
    const Vec3 back = nodes[id].outside ? g.origin : nodes[id].pos;
    MoveAlong({device.position(), back}, TrajectoryEvent::Motion::kDetection);
    device_node = nodes[id].outside ? -1 : id;
  }

  // Where the guard stopped the head: the nearest first hit of the pencil (TurnBack), queued as a blocked hit.
  void QueueNearbySurfacePoint() {
    static const std::array<Vec3, 14> kPencil = [] {
      std::array<Vec3, 14> d{};
      int k = 0;
      for (int axis = 0; axis < 3; ++axis)
        for (double s : {1.0, -1.0}) d[k++] = s * Vec3::Unit(axis);
      for (double x : {1.0, -1.0})
        for (double y : {1.0, -1.0})
          for (double z : {1.0, -1.0}) d[k++] = Vec3(x, y, z).normalized();
      return d;
    }();
    double best = 8.0 * clear;
    Vec3 nearest;
    for (const Vec3& d : kPencil) {
      const RayHit h = Cast(d);
      ++costs.probe_requests;
      if (h.hit && h.distance < best) best = h.distance, nearest = h.point;
    }
    if (best < 8.0 * clear) blocked_hits.push_back(nearest);
  }

  // Issue 5: a free vertex that no head can enter (HasClearance failed, or the guard stopped the move to it)
  // still has edges whose dual facets may be in Del_|S; a point probe would have answered them from there.
  // Each is answered by a ray along its own line from a point of the line behind the vertex: first from
  // points the head reaches by a straight hop from where the device stands (certified by a ray, guarded,
  // and back), then, for the rest, from where the line enters Omega behind the vertex (a first hit past
  // the vertex answers as the vertex's own cast would), else from where it leaves Omega past the far end
  // (a hit on the edge puts its facet in Del^v; no hit up to the vertex makes the edge free). A free edge to
  // a vertex that is neither active nor visited visits that one too (breadth first), so a region behind a
  // narrow passage is answered as a point probe would answer it. The device comes back to where it was.
  // `revisit`: answer the new edges of a vertex visited before (Update).
  void LineDetect(int start, bool revisit = false) {
    if (!Live(start) || nodes[start].outside || nodes[start].prev >= 0) return;
    if (nodes[start].line_visited && !revisit) return;
    nodes[start].line_visited = true;
    const Vec3 home = device.position();
    const int home_node = device_node;
    bool away = false;  // the device left `home` for Omega's boundary
    std::deque<int> frontier{start};
    std::vector<std::pair<int, int>> hard;  // sides no hop could answer
    auto settle = [&](int b, int j, const SideGeometry& g, int known) {
      if (known < 0) return;
      if (known == 1) {
        const SideRecord& r = Rec(b, j);
        const double radius = BallRadius(g, r.point);
        if (radius > opt.epsilon) PushBall(BallEntry{radius, b, j, r.version, ball_seq++});
      }
      const int n = g.neighbor;
      if (known == 0 && !nodes[n].outside && nodes[n].prev < 0 && !nodes[n].line_visited) {
        nodes[n].line_visited = true;
        frontier.push_back(n);
      }
    };
    while (!frontier.empty() || !hard.empty()) {
      if (!frontier.empty()) {
        if (away) {
          away = false;
          if (home_node >= 0) GoToNode(home_node, TrajectoryEvent::Motion::kDetection);
          else GoToOutsidePoint(home, TrajectoryEvent::Motion::kDetection);
        }
        const int b = frontier.front();
        frontier.pop_front();
        for (int j = 0; j < 4; ++j) {
          const SideGeometry g = Side(b, j);
          if (!g.finite_facet) continue;
          int known = KnownAnswer(b, j, g);
          if (known < 0) {
            known = LineHop(b, j, g);
            if (known < 0) {
              hard.emplace_back(b, j);
              continue;
            }
            ++costs.line_answers;
          }
          settle(b, j, g, known);
        }
        continue;
      }
      // The hard side whose line enters Omega nearest to the device next (the trips go around the shell).
      size_t next = 0;
      double best = kInf;
      for (size_t k = 0; k < hard.size(); ++k) {
        if (!Live(hard[k].first)) {  // none dies while LineDetect runs; cheap to keep it safe
          next = k;
          break;
        }
        const SideGeometry gk = Side(hard[k].first, hard[k].second);
        double s_in = 0.0, s_out = 0.0;
        if (!opt.omega.ClipLine(gk.origin, gk.dir, &s_in, &s_out)) continue;
        const double d = (gk.origin + s_in * gk.dir - device.position()).squaredNorm();
        if (d < best) best = d, next = k;
      }
      const auto [b, j] = hard[next];
      hard.erase(hard.begin() + static_cast<std::ptrdiff_t>(next));
      if (!Live(b)) continue;
      const SideGeometry g = Side(b, j);
      if (KnownAnswer(b, j, g) >= 0) continue;
      away = true;
      const int known = LineFromOmega(b, j, g);
      if (known >= 0) ++costs.line_answers;
      settle(b, j, g, known);
    }
    if (!away) return;
    if (home_node >= 0) GoToNode(home_node, TrajectoryEvent::Motion::kDetection);
    else GoToOutsidePoint(home, TrajectoryEvent::Motion::kDetection);
  }

  // What the records of either end say of the edge dual to side (b, j): +1, 0, or -1 (unknown).
  int KnownAnswer(int b, int j, const SideGeometry& g) const {
    if (!g.meets_omega) return 0;
    const int known = Answer(Rec(b, j), g);
    if (known >= 0) return known;
    const Cell c = nodes[b].cell;
    const Cell nc = c->neighbor(j);
    const int n = g.neighbor, nj = nc->index(c);
    if (!Rec(n, nj).cast) return -1;  // nothing known from that end either (Answer's first test, before Side)
    const SideGeometry gn = Side(n, nj);
    return gn.finite_facet && gn.meets_omega ? Answer(Rec(n, nj), gn) : -1;
  }

  // Fills the record of side (b, j) from a ray cast along g.dir from s behind the edge's start; returns the
  // answer, or -1 when S lies between that point and the start (nothing farther behind sees the edge).
  int CastFromBehind(int b, int j, const SideGeometry& g, double s) {
    const RayHit ahead = Cast(g.dir);
    if (ahead.hit && ahead.distance <= s) return -1;
    SideRecord& r = Filled(b, j);
    Fill(&r, g, ahead.hit, ahead.distance - s, ahead.point, 0.0, ahead.hit ? ahead.distance - s : max_range - s);
    return Answer(r, g);
  }

  // LineDetect's hops: points of the line behind the vertex (nearest to the device, then 4 and 16 head
  // radii behind), each tried when a ray from the device finds the way free 2 head radii past it.
  int LineHop(int b, int j, const SideGeometry& g) {
    double s_in = 0.0, s_out = 0.0;
    if (!opt.omega.ClipLine(g.origin, g.dir, &s_in, &s_out)) return -1;
    const Vec3 here = device.position();
    const double behind = -s_in;
    const double nearest = (g.origin - here).dot(g.dir);
    double tried[3];
    int n_tried = 0;
    for (double s : {nearest, 4.0 * clear, 16.0 * clear}) {
      if (!(s >= 4.0 * clear && s < behind)) continue;
      bool seen = false;
      for (int k = 0; k < n_tried; ++k) seen = seen || std::abs(tried[k] - s) < clear;
      if (seen) continue;
      tried[n_tried++] = s;
      const Vec3 q = g.origin - s * g.dir;
      const double d = (q - here).norm();
      if (d > 0.0) {
        const RayHit way = Cast((q - here) / d);
        if (way.hit && way.distance <= d + 2.0 * clear) continue;
      }
      if (!MoveAlong({here, q}, TrajectoryEvent::Motion::kDetection, true)) {
        ++costs.guarded_stops;
        MoveAlong({device.position(), here}, TrajectoryEvent::Motion::kDetection);
        continue;
      }
      const int a = CastFromBehind(b, j, g, s);
      MoveAlong({q, here}, TrajectoryEvent::Motion::kDetection);
      if (a >= 0) return a;
      return -1;  // S between q and the vertex: the points farther behind are hidden too
    }
    return -1;
  }

  // LineDetect's last resort: rays along the line from where it crosses Omega's boundary, behind the vertex
  // and past the far end (reached around the shell). The device stays there.
  int LineFromOmega(int b, int j, const SideGeometry& g) {
    double s_in = 0.0, s_out = 0.0;
    if (!opt.omega.ClipLine(g.origin, g.dir, &s_in, &s_out)) return -1;
    GoToOutsidePoint(g.origin + s_in * g.dir, TrajectoryEvent::Motion::kDetection);
    const int a = CastFromBehind(b, j, g, -s_in);
    if (a >= 0) return a;
    // The far end may lie on Omega's boundary itself (s_out == length).
    GoToOutsidePoint(g.origin + s_out * g.dir, TrajectoryEvent::Motion::kDetection);
    const RayHit back = Cast(-g.dir);
    if (back.hit && back.distance < s_out - g.length) return -1;  // S between the far end and the boundary
    // On the edge: any point of e and S centres a surface ball. The far end lies on the ray's free part, so
    // both ends are outside O and the ray's hit is where S is left going along the edge (`exits`).
    SideRecord& r = Filled(b, j);
    const bool hit = back.hit && back.distance <= s_out;
    Fill(&r, g, hit, s_out - back.distance, back.point, 0.0, hit ? s_out - back.distance : s_out, true);
    return Answer(r, g);
  }

  void AddFreeEdge(int a, int b) {
    if (opt.planner != Planner::kShortestKnownFree || a == b) return;
    bool known = false;
    ForEachFreeNeighbor(a, [&](int y) { known = known || y == b; });
    if (known) return;
    AppendFreeNeighbor(a, b);
    AppendFreeNeighbor(b, a);
    const int ra = FreeComponent(a), rb = FreeComponent(b);
    if (ra != rb) free_component[std::max(ra, rb)] = std::min(ra, rb);
  }

  int64_t GridKey(const Vec3& p, double cell) const {
    const Vec3 q = (p - opt.omega.center) / cell;
    const int64_t x = static_cast<int64_t>(std::floor(q.x())) + (1 << 20);
    const int64_t y = static_cast<int64_t>(std::floor(q.y())) + (1 << 20);
    const int64_t z = static_cast<int64_t>(std::floor(q.z())) + (1 << 20);
    return (x << 42) | (y << 21) | z;
  }

  // Visits the keys of the grid cells (side `cell`) around p ring by ring (cells at Chebyshev distance
  // k = 0, 1, ..., `rings` from p's cell), skipping every cell farther from p than bound() (the callers' best
  // distance so far, kInf before one is found) and stopping before a ring that lies wholly farther. A cell's
  // lower bound comes from p's position in its own cell and the cell's offset, per axis: a whole plane or row
  // of a ring is skipped unread (a near nearest entry leaves only the cells by the nearest faces of ring 1).
  // `map` holds the non-empty cells: once the rings would visit more cells than it has, its keys are visited
  // instead (some a second time, which the callers do not mind), nearest cell first, stopping at the first
  // farther than bound(). (A far nearest ball: chair at 0.1 with vertex casts read all ~300 cells and ~3400
  // balls per search in hash order.)
  // The squared gap, in cells, between a point at f (0 <= f < 1) in its own cell and the cells o cells away
  // along one axis (0 for its own row).
  static double OffsetGap2(double f, int64_t o) {
    const double g = o > 0 ? static_cast<double>(o - 1) + (1.0 - f) : (o < 0 ? static_cast<double>(-o - 1) + f : 0.0);
    return g * g;
  }

  template <typename Map, typename Bound, typename Visit>
  void VisitRings(const Vec3& p, double cell, int rings, const Map& map, Bound bound, Visit visit) const {
    const Vec3 q = (p - opt.omega.center) / cell;
    const int64_t c[3] = {static_cast<int64_t>(std::floor(q.x())), static_cast<int64_t>(std::floor(q.y())),
                          static_cast<int64_t>(std::floor(q.z()))};
    double f[3];  // p's position in its own cell, in cells
    double margin = 1.0;  // p's distance to its own cell's boundary: ring k lies at least k - 1 + margin away
    for (int a = 0; a < 3; ++a) {
      f[a] = q[a] - static_cast<double>(c[a]);
      margin = std::min({margin, f[a], 1.0 - f[a]});
    }
    const auto gap = [&](int a, int o) { return OffsetGap2(f[a], o); };
    // The squared bound in cells, widened by 1e-9 cells: rounding in q stays far below it.
    const auto reach2 = [&]() {
      const double t = bound() / cell + 1e-9;
      return t * t;
    };
    const auto at = [&](int dx, int dy, int dz) {
      visit(((c[0] + dx + (1 << 20)) << 42) | ((c[1] + dy + (1 << 20)) << 21) | (c[2] + dz + (1 << 20)));
    };
    size_t visited = 0;
    for (int k = 0; k <= rings && !(k > 0 && (k - 1 + margin) * cell * (1.0 - 1e-12) > bound()); ++k) {
      const size_t ring = k == 0 ? 1 : static_cast<size_t>(24 * k * k + 2);  // (2k+1)^3 - (2k-1)^3
      if (visited + ring > map.size()) {
        // Nearest first through a heap: the walk usually stops after a few cells (a full sort was most of
        // the far searches' work when the pool was spread over a few hundred cells).
        std::vector<std::pair<double, int64_t>>& keys = ring_scratch;
        keys.clear();
        keys.reserve(map.size());
        for (const auto& kv : map) keys.emplace_back(CellDistance(p, kv.first, cell), kv.first);
        const auto later = std::greater<std::pair<double, int64_t>>();
        std::make_heap(keys.begin(), keys.end(), later);
        for (auto end = keys.end(); end != keys.begin(); --end) {
          std::pop_heap(keys.begin(), end, later);
          const auto [d, key] = *(end - 1);
          if (d > bound()) return;
          visit(key);
        }
        return;
      }
      visited += ring;
      if (k == 0) {
        at(0, 0, 0);
        continue;
      }
      for (int dx = -k; dx <= k; ++dx) {
        const double gx = gap(0, dx);
        if (gx > reach2()) continue;
        for (int dy = -k; dy <= k; ++dy) {
          const double gxy = gx + gap(1, dy);
          if (gxy > reach2()) continue;
          const bool face = std::abs(dx) == k || std::abs(dy) == k;  // else only dz = -k, k are on the ring
          for (int dz = -k; dz <= k; dz += face ? 1 : 2 * k)
            if (gxy + gap(2, dz) <= reach2()) at(dx, dy, dz);
        }
      }
    }
  }

  void PushBall(const BallEntry& e) {
    queue.push(e);
    if (opt.order == RefineOrder::kNearestWithinFactor) {
      BallBucket& b = ball_grid[GridKey(Rec(e.node, e.side).point, grid_cell)];
      b.entries.push_back(e);
      b.max_radius = std::max(b.max_radius, e.radius);
    }
  }

  // ProbeOptions::defer_beyond (issue 9): puts side (id, i) aside when no record answers it and its ray would
  // start farther than defer_beyond epsilon from the device (at the edge's start, or, with line casts, at the
  // point of its line nearest to the device). Most such sides are far parts of a new sample's Voronoi cell,
  // which the next samples nearby cut away: served later, most are gone or shorter. Sound in any order:
  // every insertion is still the centre of a surface Delaunay ball larger than epsilon, and the run ends
  // only once no side is set aside and Closure() finds every edge of every active vertex answered.
  bool Defer(int id, int i, const SideGeometry& g) {
    if (!(opt.defer_beyond > 0.0) || (!lazy_motion && !nodes[id].outside)) return false;
    const Vec3 here = device.position();
    Vec3 x = g.origin;
    if (opt.cast_from == CastFrom::kLine) {
      double s = (here - g.origin).dot(g.dir);
      if (nodes[id].outside) s = std::max(0.0, s);
      x = g.origin + std::min(s, g.length) * g.dir;
    }
    // Near sides first (most are): Resolve asks KnownAnswer of them anyway.
    if ((x - here).norm() <= opt.defer_beyond * opt.epsilon) return false;
    if (KnownAnswer(id, i, g) >= 0) return false;
    // An earlier ray along the line answers it without a move (Resolve asks again: only for far sides).
    const uint64_t key = opt.reuse_lines ? LineKey(id, i) : 0;
    SideRecord remembered;
    if (key != 0 && Remember(key, g, &remembered)) return false;
    const Cell c = nodes[id].cell;
    AddDeferred(DeferredSide{id, i, x, deferred_seq++, g.origin, g.dir, g.length, g.neighbor,
                             c->neighbor(i)->index(c), nodes[id].outside});
    ++costs.deferred_sides;
    return true;
  }

  // Lower bound on the distance from p to the grid cell `key` (side `cell`).
  double CellDistance(const Vec3& p, int64_t key, double cell) const {
    const int64_t mask = (int64_t{1} << 21) - 1;
    const int64_t idx[3] = {(key >> 42) - (1 << 20), ((key >> 21) & mask) - (1 << 20), (key & mask) - (1 << 20)};
    double d2 = 0.0;
    for (int a = 0; a < 3; ++a) {
      const double lo = opt.omega.center[a] + static_cast<double>(idx[a]) * cell, hi = lo + cell;
      const double out = p[a] < lo ? lo - p[a] : (p[a] > hi ? p[a] - hi : 0.0);
      d2 += out * out;
    }
    return std::sqrt(d2) * (1.0 - 1e-12);  // rounding must not make it exceed the distance to a point inside
  }

  // The squared distance, in fine cells, from q (a point's offset from Omega's centre in fine cells) to the
  // pool's fine cell `key`.
  static Vec3 FineCellCorner(int64_t key) {
    const int64_t mask = (int64_t{1} << 21) - 1, off = int64_t{1} << 20;
    return Vec3(static_cast<double>((key >> 42) - off), static_cast<double>(((key >> 21) & mask) - off),
                static_cast<double>((key & mask) - off));
  }
  static double FineCellGap2(const Vec3& q, const Vec3& lo) {
    double d2 = 0.0;
    for (int a = 0; a < 3; ++a) {
      const double out = q[a] < lo[a] ? lo[a] - q[a] : (q[a] > lo[a] + 1.0 ? q[a] - lo[a] - 1.0 : 0.0);
      d2 += out * out;
    }
    return d2;
  }

  // The ball-grid cell holding the pool's fine cell `key` (fine cells nest in it: grid_cell = m defer_cell).
  int64_t CoarseOf(int64_t key) const {
    const int64_t mask = (int64_t{1} << 21) - 1, off = int64_t{1} << 20;
    const auto c = [&](int64_t i) {
      const int64_t j = i - off;
      return (j >= 0 ? j / defer_split : -((-j + defer_split - 1) / defer_split)) + off;
    };
    return (c(key >> 42) << 42) | (c((key >> 21) & mask) << 21) | c(key & mask);
  }

  // The index of coarse cell `key` in coarse_at (and its bit in deferred_occupied, whose word x n + y is the
  // column of the cells (x, y, 0..n-1)), or -1 outside their box: kOccupiedHalf cells each way from Omega's
  // centre, two circumradii (a side's point lies in Omega, on its clipped edge).
  static constexpr int64_t kOccupiedHalf = 32;
  static int64_t OccupiedBit(int64_t key) {
    const int64_t mask = (int64_t{1} << 21) - 1, off = int64_t{1} << 20;
    const int64_t x = (key >> 42) - off + kOccupiedHalf, y = ((key >> 21) & mask) - off + kOccupiedHalf,
                  z = (key & mask) - off + kOccupiedHalf, n = 2 * kOccupiedHalf;
    if (x < 0 || y < 0 || z < 0 || x >= n || y >= n || z >= n) return -1;
    return (x * n + y) * n + z;
  }
  // Coarse cell `coarse` now lists `list`'s fine cells (null: none).
  void SetOccupied(int64_t coarse, const std::vector<FineRef>* list) {
    const int64_t b = OccupiedBit(coarse);
    if (b < 0) throw std::logic_error("the set-aside pool: a side's point lies outside the occupancy box");
    const uint64_t m = uint64_t{1} << (b & 63);
    const size_t w = static_cast<size_t>(b >> 6);
    if (list) deferred_occupied[w] |= m;
    else deferred_occupied[w] &= ~m;
    const uint64_t y = uint64_t{1} << (w % (2 * kOccupiedHalf));
    if (deferred_occupied[w] != 0) columns_occupied[w / (2 * kOccupiedHalf)] |= y;
    else columns_occupied[w / (2 * kOccupiedHalf)] &= ~y;
    coarse_at[static_cast<size_t>(b)] = list;
  }

  // The far searches' walk of the pool's coarse cells: visits the list of every non-empty one that may lie
  // within bound() of p (and a few farther), reading the occupancy bitmap a column of 64 cells at a time.
  // Columns go out from p's in square rings (only the non-empty ones, from columns_occupied, one word per
  // row of columns: torus at 0.1, -5 % of the core's instructions); within a column the cells go out from
  // p's height, nearest first, each cut off once farther than bound() (re-read after every visit). A walk
  // of the rings of cells (VisitRings) tests every cell of the ball, occupied or not, and finds each list by
  // hashing: most of the far searches' time (torus at 0.1: 14,000 instructions per search).
  template <typename Bound, typename Visit>
  void VisitOccupied(const Vec3& p, Bound bound, Visit visit) const {
    static_assert(2 * kOccupiedHalf == 64, "a column is one word");
    const Vec3 q = (p - opt.omega.center) / grid_cell;
    constexpr int64_t n = 2 * kOccupiedHalf;
    int64_t b[3];
    double f[3];
    for (int a = 0; a < 3; ++a) {
      const double c = std::floor(q[a]);
      f[a] = q[a] - c;
      b[a] = static_cast<int64_t>(c) + kOccupiedHalf;  // p's cell in the box's coordinates
    }
    const auto gap = [&](int a, int64_t o) { return OffsetGap2(f[a], o); };
    const auto reach2 = [&]() {
      const double t = bound() / grid_cell + 1e-9;
      return t * t;
    };
    const double margin = std::min({f[0], 1.0 - f[0], f[1], 1.0 - f[1]});
    const int64_t last = std::max({b[0], n - 1 - b[0], b[1], n - 1 - b[1]});  // the farthest ring meeting the box
    // Bits at or above p's height, and below it.
    const int64_t split = std::clamp<int64_t>(b[2], 0, n);
    const uint64_t up_mask = split >= n ? 0 : ~uint64_t{0} << split;
    const auto column = [&](int64_t dx, int64_t dy) {
      const int64_t x = b[0] + dx, y = b[1] + dy;
      if (x < 0 || y < 0 || x >= n || y >= n) return;
      const size_t w = static_cast<size_t>(x * n + y);
      const uint64_t bits = deferred_occupied[w];
      if (bits == 0) return;
      const double gxy = gap(0, dx) + gap(1, dy);
      if (gxy > reach2()) return;
      uint64_t up = bits & up_mask, down = bits & ~up_mask;
      while (up != 0 || down != 0) {
        const int64_t zu = up != 0 ? __builtin_ctzll(up) : -1, zd = down != 0 ? 63 - __builtin_clzll(down) : -1;
        const double gu = up != 0 ? gap(2, zu - b[2]) : kInf, gd = down != 0 ? gap(2, zd - b[2]) : kInf;
        const bool take_up = gu <= gd;
        if (gxy + (take_up ? gu : gd) > reach2()) return;  // the rest of the column is farther still
        const int64_t z = take_up ? zu : zd;
        if (take_up) up &= up - 1;
        else down &= ~(uint64_t{1} << zd);
        visit(*coarse_at[w * n + static_cast<size_t>(z)]);
      }
    };
    for (int64_t m = 0; m <= last; ++m) {
      if (m > 0) {
        const double g = static_cast<double>(m - 1) + margin;
        if (g * g > reach2()) return;
      }
      if (m == 0) {
        column(0, 0);
        continue;
      }
      // Ring m: the rows x = b0 -/+ m whole, then the other columns of y = b1 -/+ m; only the non-empty
      // columns (columns_occupied) are read.
      const int64_t ylo = std::max<int64_t>(b[1] - m, 0), yhi = std::min<int64_t>(b[1] + m, n - 1);
      if (ylo <= yhi) {
        const uint64_t range = (yhi - ylo == 63 ? ~uint64_t{0} : ((uint64_t{1} << (yhi - ylo + 1)) - 1)) << ylo;
        for (const int64_t dx : {-m, m}) {
          const int64_t x = b[0] + dx;
          if (x < 0 || x >= n) continue;
          for (uint64_t rows = columns_occupied[static_cast<size_t>(x)] & range; rows != 0; rows &= rows - 1)
            column(dx, __builtin_ctzll(rows) - b[1]);
        }
      }
      for (const int64_t dy : {-m, m}) {
        const int64_t y = b[1] + dy;
        if (y < 0 || y >= n) continue;
        const int64_t xlo = std::max<int64_t>(b[0] - m + 1, 0), xhi = std::min<int64_t>(b[0] + m - 1, n - 1);
        for (int64_t x = xlo; x <= xhi; ++x)
          if (columns_occupied[static_cast<size_t>(x)] >> y & 1) column(x - b[0], dy);
      }
    }
  }

  void AddDeferred(const DeferredSide& d) {
    const int64_t key = GridKey(d.where, defer_cell);
    std::vector<DeferredSide>& v = deferred[key];
    if (v.empty()) {
      const int64_t coarse = CoarseOf(key);
      std::vector<FineRef>& refs = deferred_coarse[coarse];
      if (refs.empty()) SetOccupied(coarse, &refs);
      refs.push_back({key, &v, FineCellCorner(key)});
    }
    v.push_back(d);
    ++deferred_count;
    deferred_of_side[SideKey(d.node, d.side)] = {key, d.seq};
    if (far_cache_radius > 0.0 && (d.where - far_cache_at).norm() < far_cache_radius) far_cache.push_back(d);
  }

  // Removes the live side at index k of fine cell `it` from the pool (and from the far cache, where the caller
  // may know its index: `cached`) into *out.
  void TakeDeferred(std::unordered_map<int64_t, std::vector<DeferredSide>>::iterator it, size_t k,
                    DeferredSide* out, size_t cached = SIZE_MAX) {
    std::vector<DeferredSide>& v = it->second;
    *out = v[k];
    v[k] = v.back();
    v.pop_back();
    --deferred_count;
    ForgetDeferred(*out);
    if (v.empty()) EraseDeferredCell(it);
    if (far_cache_radius > 0.0) {
      const auto c = cached < far_cache.size() && far_cache[cached].seq == out->seq
                         ? far_cache.begin() + static_cast<std::ptrdiff_t>(cached)
                         : std::find_if(far_cache.begin(), far_cache.end(),
                                        [&](const DeferredSide& x) { return x.seq == out->seq; });
      if (c != far_cache.end()) {
        *c = far_cache.back();
        far_cache.pop_back();
      }
    }
  }

  void ForgetDeferred(const DeferredSide& d) {
    const auto it = deferred_of_side.find(SideKey(d.node, d.side));
    if (it != deferred_of_side.end() && it->second.second == d.seq) deferred_of_side.erase(it);
  }

  // Resolve has just answered side (id, i) of edge g with a ray (or a remembered one). The side across it, when
  // set aside, is then answered too (KnownAnswer, from this end's record): serving it would move nothing and
  // cast nothing, only cost a search of the pool (44 % of the far searches on the torus at 0.05 with line
  // casts). It is taken from the pool now, its request counted, when its serving would do nothing else: the
  // dual facet in Del^v (its ball was pushed with this end's record), or the edge free with this end active
  // (DetectAccess would not enter it). Should its edge change before it would have been served, Update visits
  // its node again, as it visits every active node whose neighbour an insertion replaced.
  void TakeAnsweredMirror(int id, int i, const SideGeometry& g) {
    if (deferred_count == 0 || !g.finite_facet || !g.meets_omega) return;
    const Cell c = nodes[id].cell;
    const int w = g.neighbor, m = c->neighbor(i)->index(c);
    const auto at = deferred_of_side.find(SideKey(w, m));
    if (at == deferred_of_side.end()) return;
    const auto cell = deferred.find(at->second.first);
    if (cell == deferred.end()) throw std::logic_error("TakeAnsweredMirror: a side's fine cell is not in the pool");
    const uint64_t seq = at->second.second;
    const auto k = std::find_if(cell->second.begin(), cell->second.end(),
                                [&](const DeferredSide& x) { return x.seq == seq; });
    if (k == cell->second.end()) throw std::logic_error("TakeAnsweredMirror: a side is not in its fine cell");
    const SideGeometry gw = Side(w, m);
    if (!gw.finite_facet || !gw.meets_omega) return;
    const int a = KnownAnswer(w, m, gw);
    if (a < 0 || (a == 0 && nodes[id].prev < 0)) return;
    ++costs.probe_requests;
    ++costs.answered_while_set_aside;
    DeferredSide taken;
    TakeDeferred(cell, static_cast<size_t>(k - cell->second.begin()), &taken);
  }

  // Removes the pool's (empty) fine cell `it` and its key from its coarse cell's list.
  void EraseDeferredCell(std::unordered_map<int64_t, std::vector<DeferredSide>>::iterator it) {
    const int64_t coarse = CoarseOf(it->first);
    std::vector<FineRef>& refs = deferred_coarse[coarse];
    refs.erase(std::find_if(refs.begin(), refs.end(), [&](const FineRef& r) { return r.key == it->first; }));
    if (refs.empty()) {
      deferred_coarse.erase(coarse);
      SetOccupied(coarse, nullptr);
    }
    deferred.erase(it);
  }

  // check_invariants: the nearest entry (the oldest among equally near ones) of a grid's buckets closer to p
  // than `within` among those `ok` accepts, found by looking at every entry: {found, distance, seq}.
  template <typename Map, typename Ok, typename Where>
  std::tuple<bool, double, uint64_t> NearestByBruteForce(const Map& map, const Vec3& p, double within, Ok ok,
                                                         Where where) const {
    bool any = false;
    double d_min = within;
    uint64_t seq_min = 0;
    for (const auto& kv : map)
      for (const auto& x : kv.second) {
        if (!ok(x)) continue;
        const double d = (where(x) - p).norm();
        if (d < d_min || (any && d == d_min && x.seq < seq_min)) d_min = d, seq_min = x.seq, any = true;
      }
    return {any, d_min, seq_min};
  }

  // The set-aside side nearest to the device within `within` [m] (kInf: any), removed from the pool; ties go
  // to the side set aside first. Near searches walk the pool's fine grid (cells of ~defer_beyond epsilon);
  // far ones walk the coarse ball grid, whose cells list their non-empty fine cells.
  bool PopDeferred(double within, DeferredSide* out) {
    if (deferred_count == 0) return false;
    const Vec3 dev = device.position();
    const double span = std::min(within, 2.0 * opt.omega.Inflated(opt.standoff).CircumRadius());
    double best_d = within;
    int64_t best_key = 0;
    size_t best_k = 0;
    uint64_t best_seq = 0;
    bool found = false;
    // A far search with line casts also keeps the sides nearest to the device within ServeReach(best_d) as it
    // goes (the far cache's, and the serve_candidates nearest of them for ChooseByHop): one walk of the coarse
    // cells (each visited once), as far as that reach. From near the last walk's point the far cache answers.
    const bool by_hop = within == kInf && opt.cast_from == CastFrom::kLine && span > 4.0 * defer_cell;
    if (by_hop) {
      ++costs.far_searches;
      if (FarFromCache(dev, out)) {
        ++costs.far_cache_answers;
        return true;
      }
    }
    // The walk keeps kFarCacheFactor times the serve_candidates nearest (at least kFarCacheLeast).
    std::array<ServeCandidate, kFarCacheFactor * kMaxServeCandidates> near;  // [0, n_near) written before read
    const size_t n_cand = static_cast<size_t>(opt.serve_candidates),
                 n_keep = std::max(kFarCacheFactor * n_cand, kFarCacheLeast);
    size_t n_near = 0;
    // near[0, n_near) is a max-heap by (d, seq): its top is the farthest kept.
    const auto offer = [&](const ServeCandidate& c) {
      if (c.d > ServeReach(best_d) || (n_near == n_keep && !(c < near[0]))) return;
      if (n_near == n_keep) std::pop_heap(near.begin(), near.begin() + n_near--);
      near[n_near++] = c;
      std::push_heap(near.begin(), near.begin() + n_near);
    };
    // Scans fine cell `key`, dropping sides whose node died. A cell left empty is erased at once, or, during
    // the coarse walk (which reads the coarse cells' lists of fine cells in place), once the walk is done.
    std::vector<int64_t>& emptied = deferred_emptied_scratch;
    emptied.clear();
    // Scans the sides v of fine cell `key`; true when it left v empty.
    auto scan_sides = [&](int64_t key, std::vector<DeferredSide>& v) {
      if (v.empty()) return false;  // emptied earlier in this walk (the whole-map walk may visit a cell twice)
      size_t keep = 0;
      for (size_t k = 0; k < v.size(); ++k) {
        if (!Live(v[k].node)) {
          --deferred_count;
          ForgetDeferred(v[k]);
          continue;
        }
        if (keep != k) v[keep] = v[k];
        const double d = (v[keep].where - dev).norm();
        if (d < best_d || (found && d == best_d && v[keep].seq < best_seq)) {
          best_d = d, best_key = key, best_k = keep, best_seq = v[keep].seq, found = true;
        }
        if (by_hop) offer({d, v[keep].seq, key, keep});
        ++keep;
      }
      v.resize(keep);
      if (!v.empty()) return false;
      if (found && best_key == key) found = false;  // cannot happen (a kept side was best); kept safe
      return true;
    };
    auto scan = [&](int64_t key) {
      const auto it = deferred.find(key);
      if (it != deferred.end() && scan_sides(key, it->second)) EraseDeferredCell(it);
    };
    const auto bound = [&]() {
      if (!by_hop || !found) return best_d;
      return n_near < n_keep ? ServeReach(best_d) : std::min(ServeReach(best_d), near[0].d);
    };
    if (span <= 4.0 * defer_cell) {
      const int rings = static_cast<int>(std::ceil(span / defer_cell)) + 2;
      VisitRings(dev, defer_cell, rings, deferred, bound, [&](int64_t key) { scan(key); });
    } else {
      // A fine cell is read unless it lies wholly farther than bound() (FineCellGap2, widened by 1e-9 cells
      // as in VisitRings).
      const Vec3 q = (dev - opt.omega.center) / defer_cell;
      const auto reach2 = [&]() {
        const double t = bound() / defer_cell + 1e-9;
        return t * t;
      };
      const auto visit = [&](const std::vector<FineRef>& refs) {
        double t2 = reach2();
        for (const FineRef& r : refs) {
          if (FineCellGap2(q, r.lo) > t2) continue;
          if (scan_sides(r.key, *r.sides)) emptied.push_back(r.key);
          t2 = reach2();
        }
      };
      VisitOccupied(dev, bound, visit);
      for (int64_t key : emptied) EraseDeferredCell(deferred.find(key));
    }
    if (opt.check_invariants) {  // the grid walk against every side in the pool
      const auto [any, d_min, seq_min] = NearestByBruteForce(
          deferred, dev, within, [&](const DeferredSide& x) { return Live(x.node); },
          [](const DeferredSide& x) { return x.where; });
      if (any != found || (found && (d_min != best_d || seq_min != best_seq)))
        throw std::logic_error("PopDeferred: the grid walk missed the nearest set-aside side");
    }
    if (by_hop) far_cache_radius = -1.0;
    if (!found) return false;
    if (by_hop) {
      // Every live side nearer than the walk's final bound is among those kept: the far cache. Those found
      // beyond the final reach (the nearest one's distance fell during the walk) are dropped; the
      // serve_candidates nearest of the rest are compared by their hop.
      const double reach = ServeReach(best_d);
      far_cache_radius = n_near == n_keep ? std::min(near[0].d, reach) : reach;
      far_cache_at = dev;
      far_cache.clear();
      for (size_t j = 0; j < n_near; ++j)
        if (near[j].d < far_cache_radius) far_cache.push_back(deferred.find(near[j].key)->second[near[j].k]);
      n_near = NearestWithin(near.data(), n_near, reach);
      const size_t j = ChooseByHop(dev, best_d, n_near, [&](size_t i) -> const DeferredSide& {
        return deferred.find(near[i].key)->second[near[i].k];
      });
      best_key = near[j].key, best_k = near[j].k;
    }
    TakeDeferred(deferred.find(best_key), best_k, out);
    return true;
  }

  // Of c[0, n): those within `reach` [m], of which the serve_candidates nearest (by (d, seq)), moved to the
  // front in any order; returns how many. Kept or dropped without branching (about half are kept: a branch
  // would be mispredicted).
  size_t NearestWithin(ServeCandidate* c, size_t n, double reach) const {
    size_t kept = 0;
    for (size_t i = 0; i < n; ++i) {
      c[kept] = c[i];
      kept += !(c[i].d > reach);
    }
    const size_t n_cand = static_cast<size_t>(opt.serve_candidates);
    if (kept > n_cand) {
      std::nth_element(c, c + n_cand, c + kept);
      kept = n_cand;
    }
    return kept;
  }

  // A far search (line casts) answered from the far cache, as the walk would answer it, when the device at
  // `dev` stands within far_cache_radius of far_cache_at: every live side of the pool nearer to dev than
  // `certain` (the radius less the way from far_cache_at, less a margin for rounding) is in the cache, so
  // the nearest and the serve_candidates nearest within ServeReach are known once the nearest lies within
  // `certain` and either the reach does or serve_candidates sides do. Else false (the walk runs).
  bool FarFromCache(const Vec3& dev, DeferredSide* out) {
    if (!(far_cache_radius > 0.0)) return false;
    const double certain = far_cache_radius - (dev - far_cache_at).norm() - 1e-9 * (1.0 + far_cache_radius);
    if (!(certain > 0.0)) return false;
    // Sides whose node died are looked for only among those chosen (they are rare: a scan again without them).
    // The scan keeps or drops without branching, as NearestWithin does.
    std::vector<ServeCandidate>& c = far_cache_scratch;
    const size_t n_cand = static_cast<size_t>(opt.serve_candidates);
    double nearest = kInf;
    for (;;) {
      c.resize(far_cache.size());
      size_t n = 0;
      nearest = kInf;
      for (size_t j = 0; j < far_cache.size(); ++j) {
        const double d = (far_cache[j].where - dev).norm();
        c[n] = {d, far_cache[j].seq, 0, j};
        const bool in = d < certain;
        n += in;
        nearest = std::min(nearest, in ? d : kInf);
      }
      if (n == 0) return false;
      const double reach = ServeReach(nearest);
      c.resize(NearestWithin(c.data(), n, reach));
      if (!(reach < certain) && c.size() < n_cand) return false;
      bool dead = false;
      for (const ServeCandidate& x : c) dead |= !Live(far_cache[x.k].node);
      if (!dead) break;
      far_cache.erase(std::remove_if(far_cache.begin(), far_cache.end(),
                                     [&](const DeferredSide& x) { return !Live(x.node); }),
                      far_cache.end());
    }
    if (opt.check_invariants) {  // the cache against every side in the pool (the nearest is a candidate)
      const auto [any, d_min, seq_min] = NearestByBruteForce(
          deferred, dev, kInf, [&](const DeferredSide& x) { return Live(x.node); },
          [](const DeferredSide& x) { return x.where; });
      const ServeCandidate first = *std::min_element(c.begin(), c.end());
      if (!any || d_min != nearest || first.d != nearest || seq_min != first.seq)
        throw std::logic_error("FarFromCache: the far cache missed the nearest set-aside side");
    }
    const size_t j =
        ChooseByHop(dev, nearest, c.size(), [&](size_t i) -> const DeferredSide& { return far_cache[c[i].k]; });
    const DeferredSide& chosen = far_cache[c[j].k];
    const auto it = deferred.find(GridKey(chosen.where, defer_cell));
    if (it == deferred.end()) throw std::logic_error("FarFromCache: a cached side is not in the pool");
    const auto k = std::find_if(it->second.begin(), it->second.end(),
                                [&](const DeferredSide& x) { return x.seq == chosen.seq; });
    if (k == it->second.end()) throw std::logic_error("FarFromCache: a cached side is not in the pool");
    TakeDeferred(it, static_cast<size_t>(k - it->second.begin()), out, c[j].k);
    return true;
  }

  // CastFrom::kLine: the device hops onto a side's line at the line's point nearest to it, which since the side
  // was set aside has usually come nearer than the point stored then (`where`, nearest to where the device
  // stood). Among the serve_candidates live sides stored nearest to the device within min(kServeWindow d,
  // d + kServeReach epsilon), d the nearest one's distance, the far search takes the one whose hop is
  // shortest now (a side that needs no move counts as 0; the oldest among equally short ones), and points
  // *key, *k at it. Measured (bench/README.md): 8 candidates within min(2 d, d + 2 epsilon) took the chair at
  // 0.025 from 11.88 to 11.03 displacement per sample and epsilon; within min(8 d, d + 16 epsilon), 8 / 16 / 32
  // candidates 10.21 / 9.93 / 9.29 (the count matters once the window rarely cuts); at stop 25, 10.4 / 9.77 /
  // 9.40.
  // The far walk keeps this many times the serve_candidates, and at least kFarCacheLeast.
  static constexpr size_t kFarCacheFactor = 2, kFarCacheLeast = 16;
  static_assert(kFarCacheLeast <= kFarCacheFactor * kMaxServeCandidates, "PopDeferred's array holds them");
  static constexpr double kServeWindow = 8.0;
  static constexpr double kServeReach = 16.0;  // [epsilon] at most this beyond the nearest (the walk's cost)
  // @pre d's node is alive.
  double HopNow(const DeferredSide& d, const Vec3& dev) const {
    const auto hop = [&](const Vec3& origin, const Vec3& dir, double length) {
      double s = (dev - origin).dot(dir);
      if (d.outside) s = std::max(0.0, s);
      return (origin + std::min(s, length) * dir - dev).norm();
    };
    // The same neighbour (two live cells keep the facet they share): the same edge as when set aside, and with
    // no record filled at either end, none answers it (KnownAnswer would say -1): the stored edge gives the hop
    // without Side (a third of the walk's time), from bits only (the cells and records would be cache misses).
    if (Live(d.neighbor) && !MaybeFilled(d.node, d.side) && !MaybeFilled(d.neighbor, d.mirror))
      return hop(d.origin, d.dir, d.length);
    const SideGeometry g = Side(d.node, d.side);
    // Served at once, without a move: no edge to answer, or one a record answers (from its other end).
    if (!g.finite_facet || !g.meets_omega || KnownAnswer(d.node, d.side, g) >= 0) return 0.0;
    return hop(g.origin, g.dir, g.length);
  }
  double ServeReach(double nearest) const {
    return std::min(kServeWindow * nearest, nearest + kServeReach * opt.epsilon);
  }
  // side(0 .. n - 1): the serve_candidates (or fewer) live sides stored nearest to the device within
  // ServeReach(nearest), in any order. Returns the index of the one whose hop is shortest now.
  template <typename SideOf>
  size_t ChooseByHop(const Vec3& dev, double nearest, size_t n, SideOf side) const {
    const double reach = ServeReach(nearest);
    double best_hop = kInf;
    uint64_t best_seq = 0;
    size_t best = 0;
    for (size_t j = 0; j < n; ++j) {
      const DeferredSide& x = side(j);
      const double h = HopNow(x, dev);
      if (h < best_hop || (h == best_hop && x.seq < best_seq)) best_hop = h, best_seq = x.seq, best = j;
    }
    if (opt.check_invariants) {  // the search against every side in the pool
      std::vector<std::pair<ServeCandidate, double>> all;
      for (const auto& kv : deferred)
        for (size_t k = 0; k < kv.second.size(); ++k) {
          const DeferredSide& x = kv.second[k];
          const ServeCandidate c{(x.where - dev).norm(), x.seq, kv.first, k};
          if (Live(x.node) && c.d <= reach) all.emplace_back(c, HopNow(x, dev));
        }
      std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
      double hop = kInf;
      uint64_t seq = 0;
      for (size_t j = 0; j < std::min(all.size(), static_cast<size_t>(opt.serve_candidates)); ++j)
        if (all[j].second < hop || (all[j].second == hop && all[j].first.seq < seq)) hop = all[j].second, seq = all[j].first.seq;
      if (hop != best_hop || seq != best_seq)
        throw std::logic_error("ChooseByHop: the search missed the side with the shortest hop");
    }
    return best;
  }

  // Serves the set-aside sides within `within` of the device, nearest first, at most `limit` (0: all).
  void ServeDeferred(double within, size_t limit) {
    DeferredSide d;
    for (size_t served = 0; (limit == 0 || served < limit) && PopDeferred(within, &d); ++served) {
      const SideGeometry g = Side(d.node, d.side);
      if (!g.finite_facet || !g.meets_omega) continue;
      if (!lazy_motion && !nodes[d.node].outside) GoToNode(d.node, TrajectoryEvent::Motion::kPositioning);
      pending_positioning = true;
      DetectAccess(d.node, d.side, &g);  // moving the device changes no cell: g is still the side's
      pending_positioning = false;
    }
  }

  // Once nothing is set aside and no bad ball is left: the invariant of the paper's DETECT_ACCESS (every
  // edge of an active vertex that meets Omega is answered, and a free one's other end is active), restored
  // wherever a side set aside died with its node before it was served while its region lived on. Returns
  // true when it answered something (the run then goes on).
  bool Closure() {
    if (!(opt.defer_beyond > 0.0)) return false;
    const int64_t before = costs.probe_requests;
    for (int id = 0; id < static_cast<int>(nodes.size()); ++id) {
      if (!Live(id) || nodes[id].prev < 0) continue;
      for (int i = 0; i < 4; ++i) {
        const SideGeometry g = Side(id, i);
        if (!g.finite_facet || !g.meets_omega) continue;
        const int a = KnownAnswer(id, i, g);
        if (a == 1 || (a == 0 && nodes[g.neighbor].prev >= 0)) continue;
        if (head_lines && head_unanswered.count(SideKey(id, i)) != 0) continue;
        ++costs.closure_sides;
        if (!lazy_motion && !nodes[id].outside) GoToNode(id, TrajectoryEvent::Motion::kPositioning);
        DetectAccess(id, i);
      }
    }
    return costs.probe_requests > before;
  }

  // DETECT_ACCESS(v_start) of Figure 2, without recursion.
  // @pre v_start is active; the device is at v_start when it is inside Omega.
  // only_side >= 0: start with that side of v_start alone (a deferred side), never deferred again.
  // `first`: when given, Side(start, only_side), computed by the caller.
  void DetectAccess(int start, int only_side = -1, const SideGeometry* first = nullptr) {
    if (detecting) throw std::logic_error("DetectAccess re-entered (its stack is shared)");
    struct Entered {
      bool& flag;
      explicit Entered(bool& f) : flag(f) { flag = true; }
      ~Entered() { flag = false; }
    } entered(detecting);
    std::vector<DetectFrame>& stack = detect_stack;
    stack.assign(1, DetectFrame{start, std::max(only_side, 0), only_side < 0 ? 4 : only_side + 1});
    while (!stack.empty()) {
      if (stack.back().next == stack.back().end) {
        const int child = stack.back().node;
        stack.pop_back();
        if (!stack.empty() && !lazy_motion) {  // MOVE the probing device from v back to v_start
          const int parent = stack.back().node;
          if (nodes[parent].outside) {
            MoveAlong({nodes[child].pos, nodes[child].anchor}, TrajectoryEvent::Motion::kDetection);
            device_node = -1;
          } else {
            MoveAlong({nodes[child].pos, nodes[parent].pos}, TrajectoryEvent::Motion::kDetection);
            device_node = parent;
          }
        }
        continue;
      }
      const int id = stack.back().node;
      const int i = stack.back().next++;
      const SideGeometry g = first && stack.size() == 1 && i == only_side ? *first : Side(id, i);
      if (!g.finite_facet) continue;
      if (g.meets_omega && !(only_side >= 0 && stack.size() == 1) && Defer(id, i, g)) continue;
      ++costs.probe_requests;
      if (!g.meets_omega) continue;  // outside Omega: free, and the neighbour is outside too (a root)
      if (Resolve(id, i, g) != 0) continue;  // the dual facet is in Del^v (or, -1, the edge is unanswered)
      const int nb = g.neighbor;
      if (nodes[nb].prev >= 0) continue;
      // A head's line casts never enter a vertex: every edge is answered along its line, as for a point.
      if (clear > 0.0 && !head_lines && !HasClearance(id, i, g)) {
        LineDetect(nb);
        continue;
      }
      if (!lazy_motion) {  // MOVE the probing device from v_start to v
        if (nodes[id].outside) GoToOutsidePoint(g.origin, TrajectoryEvent::Motion::kDetection);
        if (!MoveAlong({device.position(), nodes[nb].pos}, TrajectoryEvent::Motion::kDetection, clear > 0.0)) {
          TurnBack(id, g);
          LineDetect(nb);
          continue;
        }
        device_node = nb;
      }
      // v becomes active: it is inside Omega (else it would be a root) and the free edge reaches it.
      nodes[nb].prev = id;
      if (head_lines) nodes[nb].unwalked = true;  // free for a point; the head has not moved along it
      else if (!nodes[id].outside) AddFreeEdge(id, nb);
      if (nodes[id].outside) nodes[nb].anchor = g.origin;
      stack.push_back({nb, 0, 4});
    }
  }

  // ---------------------------------------------------------------- insertion and update (Section 3.1)
  std::vector<int> Insert(const Vec3& p, Cell hint) {
    final_evaluation.reset();
    Dt::Locate_type lt;
    int li = 0, lj = 0;
    const Point pt = ToPoint(p);
    const Cell located = dt.locate(pt, lt, li, lj, hint);
    if (lt == Dt::VERTEX) throw std::logic_error("Insert: the refined ball's centre coincides with a sample");
    std::vector<Cell> conflicts;
    std::vector<Dt::Facet> boundary;
    dt.find_conflicts(pt, located, std::back_inserter(boundary), std::back_inserter(conflicts));
    for (Cell c : conflicts) {
      Node& n = nodes[c->info().node];
      live_bits[static_cast<size_t>(c->info().node) >> 6] &= ~(uint64_t{1} << (c->info().node & 63));
      n.cell = Cell();
      free_side_records.push_back(n.records);
      n.records = -1;
    }
    const Vertex v = last_vertex = dt.insert_in_hole(pt, conflicts.begin(), conflicts.end(), boundary.front().first,
                                       boundary.front().second);
    v->info().sample = static_cast<int>(samples.size());
    samples.push_back(p);
    if (!head_unanswered.empty()) head_unanswered.clear();  // head_lines: the next insertion may open a way
    std::vector<Cell> created;
    dt.incident_cells(v, std::back_inserter(created));
    std::vector<int> ids;
    ids.reserve(created.size());
    for (Cell c : created) {
      if (c->info().node >= 0 && Live(c->info().node) && nodes[c->info().node].cell == c)
        throw std::logic_error("Insert: a cell incident to the new vertex already has a live node");
      ids.push_back(CreateNode(c));
    }
    return ids;
  }

  // Section 3.1, "Update": make the new vertices reachable through free edges.
  void Update(std::vector<int> created, Vertex new_vertex) {
    if (opt.update_order == UpdateOrder::kNearestFirst) GreedyOrder(&created, new_vertex);
    for (int v : created) {
      if (nodes[v].prev >= 0 && !nodes[v].outside) continue;  // reached already during this update
      if (nodes[v].outside) {
        if (AllSidesKnown(v)) continue;
        pending_positioning = true;
        DetectAccess(v);
        pending_positioning = false;
        continue;
      }
      const Cell c = nodes[v].cell;
      const int j = c->index(new_vertex);
      const Cell nb = c->neighbor(j);
      const int w = nb->info().node;
      if (nodes[w].prev < 0) {
        if (nodes[w].line_visited) LineDetect(w, /*revisit=*/true);
        continue;
      }
      const int mirror = nb->index(c);
      const SideGeometry g = Side(w, mirror);
      if (g.finite_facet && g.meets_omega && Answer(Rec(w, mirror), g) == 1) continue;  // not free
      if (!nodes[w].outside && !lazy_motion) GoToNode(w, TrajectoryEvent::Motion::kPositioning);
      else pending_positioning = true;
      DetectAccess(w);
      pending_positioning = false;
    }
  }

  // Where Update's visit of created node v starts the device: v's first side to answer when v is a root,
  // else the neighbour across the new sample's facet (its first side when that is a root).
  Vec3 UpdateEntry(int v, Vertex new_vertex) const {
    int t = v;
    if (!nodes[v].outside) {
      const Cell c = nodes[v].cell;
      t = c->neighbor(c->index(new_vertex))->info().node;
      if (!nodes[t].outside) return nodes[t].pos;
    }
    for (int i = 0; i < 4; ++i) {
      const SideGeometry g = Side(t, i);
      if (g.finite_facet && g.meets_omega) return g.origin;
    }
    return device.position();
  }

  // Orders Update's visits as a nearest-neighbour chain from the device over their entry points.
  void GreedyOrder(std::vector<int>* created, Vertex new_vertex) const {
    const size_t n = created->size();
    std::vector<Vec3> entry(n);
    for (size_t k = 0; k < n; ++k) entry[k] = UpdateEntry((*created)[k], new_vertex);
    Vec3 at = device.position();
    for (size_t k = 0; k < n; ++k) {
      size_t best = k;
      double best_d = (entry[k] - at).squaredNorm();
      for (size_t m = k + 1; m < n; ++m) {
        const double d = (entry[m] - at).squaredNorm();
        if (d < best_d) best = m, best_d = d;
      }
      std::swap((*created)[k], (*created)[best]);
      std::swap(entry[k], entry[best]);
      at = entry[k];
    }
  }

  // A root all of whose edges are already answered needs no visit.
  bool AllSidesKnown(int id) const {
    for (int i = 0; i < 4; ++i) {
      const SideGeometry g = Side(id, i);
      if (!g.finite_facet || !g.meets_omega) continue;
      const int a = Answer(Rec(id, i), g);
      if (a < 0) return false;
      if (a == 0 && nodes[g.neighbor].prev < 0) return false;
    }
    return true;
  }

  // ---------------------------------------------------------------- initialization (Section 3.2)
  static Vec3 AnyOrthogonal(const Vec3& u) {
    const Vec3 axis = std::abs(u.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    return u.cross(axis).normalized();
  }
  static double Circumradius(const Vec3& a, const Vec3& b, const Vec3& c) {
    const double ab = (b - a).norm(), bc = (c - b).norm(), ca = (a - c).norm();
    const double area2 = (b - a).cross(c - a).norm();
    return area2 > 0.0 ? ab * bc * ca / (2.0 * area2) : kInf;
  }

  // Steps 1-3 of Section 3.2 from the device's current (free) position toward `target`: finds a facet
  // (a, b, c) on S of circumradius <= epsilon/3 with probes only (the device returns points, not normals),
  // and brings the device back to where it started.
  // @returns nothing when a head's guard stopped one of its moves: the head is back where it started (along
  // every move it made, backwards) and the caller tries another approach.
  std::optional<std::array<Vec3, 3>> PersistentFacet(const Vec3& target, const std::string& name) {
    const TrajectoryEvent::Motion kInit = TrajectoryEvent::Motion::kInitialization;
    const Vec3 from = device.position();
    const int from_node = device_node;
    // A ray certifies a point's way, not a head's: one that grazes S brings S nearer the head than its hit.
    // A head's moves here are guarded; the way back after a stop is the way it came, which it has swept.
    Polyline trail{from};
    const auto move = [&](const Polyline& path) {
      if (MoveAlong(path, kInit, /*guarded=*/clear > 0.0)) {
        trail.insert(trail.end(), path.begin() + 1, path.end());
        return true;
      }
      ++costs.guarded_stops;
      const Polyline done = ExecutedPrefix(path, device.position());
      trail.insert(trail.end(), done.begin() + 1, done.end());
      MoveAlong(Polyline(trail.rbegin(), trail.rend()), kInit);
      device_node = from_node;
      return false;
    };
    const double eps = opt.epsilon;
    const Vec3 d0 = (target - from).normalized();
    const double to_target = (target - from).norm();
    // Step 1: probe toward the interior point.
    const RayHit a = Cast(d0);
    ++costs.probe_requests;
    if (!a.hit || a.distance > to_target) {
      std::ostringstream msg;
      msg << "interior point '" << name << "' at (" << target.transpose() << ") is not inside the object: the ray from ("
          << from.transpose() << ") toward it " << (a.hit ? "first hit the surface beyond it" : "hit nothing");
      throw RunStopped{RunStatus::kInvalidInput, msg.str()};
    }
    // Step 3: a second hit a'' close to a; the bisector plane P of [a, a''] nearly contains n(a).
    const Vec3 w = AnyOrthogonal(d0);
    Vec3 a2 = a.point;
    bool have_a2 = false;
    double theta = 0.1 * eps / a.distance;
    for (int attempt = 0; attempt < 6 && !have_a2; ++attempt, theta *= 0.25) {
      const RayHit h = Cast((std::cos(theta) * d0 + std::sin(theta) * w).normalized());
      ++costs.probe_requests;
      if (h.hit && (h.point - a.point).norm() <= eps && (h.point - a.point).norm() > 0.0) {
        a2 = h.point;
        have_a2 = true;
      }
    }
    if (!have_a2) {
      throw RunStopped{RunStatus::kDeviceFault, "initialization: no second hit within epsilon of the first one near (" +
                                                    VecStr(a.point) + ")"};
    }
    const Vec3 m = (a2 - a.point).normalized();
    const Vec3 e1 = AnyOrthogonal(m);
    const Vec3 e2 = m.cross(e1);
    // Back off from a along the free ray, then probe an O(eps)-net of directions in the plane through that
    // point parallel to P; the selected ones (hitting S right there) span about half the circle, and the
    // direction farthest from them estimates the normal.
    const double eta = std::min(0.5 * a.distance, std::max(opt.epsilon / 20.0, 3.0 * device.head_radius()));
    const Vec3 ab = a.point - eta * d0;
    if (!move({from, ab})) return std::nullopt;
    constexpr int kDirections = 64;
    std::array<bool, kDirections> selected{};
    int n_selected = 0;
    for (int k = 0; k < kDirections; ++k) {
      const double t = 2.0 * M_PI * k / kDirections;
      const RayHit h = Cast((std::cos(t) * e1 + std::sin(t) * e2).normalized());
      ++costs.probe_requests;
      // A head's eta (three radii) can reach another part of S across a gap, whose hits would fill the gap
      // the normal is read from: a head takes only hits within 2 eta of a (the near part's hits nearest it).
      selected[k] = h.hit && h.distance <= 4.0 * eta && (clear == 0.0 || (h.point - a.point).norm() <= 2.0 * eta);
      n_selected += selected[k];
    }
    if (n_selected == 0 || n_selected == kDirections) {
      throw RunStopped{RunStatus::kDeviceFault,
                       "initialization: normal estimation failed near (" + VecStr(a.point) + ")"};
    }
    int best_start = 0, best_len = 0;
    for (int k = 0; k < kDirections; ++k) {
      if (selected[k] || !selected[(k + kDirections - 1) % kDirections]) continue;  // gap starts at k
      int len = 0;
      while (!selected[(k + len) % kDirections]) ++len;
      if (len > best_len) best_len = len, best_start = k;
    }
    const double t_mid = 2.0 * M_PI * (best_start + 0.5 * (best_len - 1)) / kDirections;
    const Vec3 n = (std::cos(t_mid) * e1 + std::sin(t_mid) * e2).normalized();
    // Step 2: up the free ray along n, then an equilateral triangle in the plane orthogonal to n.
    const RayHit up = Cast(n);
    ++costs.probe_requests;
    const double free_up = up.hit ? up.distance : max_range;
    const double h = std::min(0.5 * free_up, eps);
    const Vec3 a1 = ab + h * n;
    if (!move({ab, a1})) return std::nullopt;
    const Vec3 t1 = AnyOrthogonal(n);
    const Vec3 t2 = n.cross(t1);
    const Vec3 to_c = (0.5 * t1 + 0.5 * std::sqrt(3.0) * t2).normalized();
    double side = 0.4 * eps;  // circumradius side/sqrt(3) < eps/3
    for (int attempt = 0; attempt < 8; ++attempt, side *= 0.5) {
      const RayHit toward_b = Cast(t1);
      const RayHit toward_c = Cast(to_c);
      costs.probe_requests += 2;
      const double margin = side + 2.0 * device.head_radius();
      if ((toward_b.hit && toward_b.distance <= margin) || (toward_c.hit && toward_c.distance <= margin)) continue;
      const Vec3 b1 = a1 + side * t1, c1 = a1 + side * to_c;
      const RayHit ha = Cast(-n);
      if (!move({a1, b1})) return std::nullopt;
      const RayHit hb = Cast(-n);
      if (!move({b1, a1, c1})) return std::nullopt;
      const RayHit hc = Cast(-n);
      if (!move({c1, a1})) return std::nullopt;
      costs.probe_requests += 3;
      if (!ha.hit || !hb.hit || !hc.hit) continue;
      if (Circumradius(ha.point, hb.point, hc.point) > eps / 3.0) continue;
      if (!move({a1, ab, from})) return std::nullopt;
      device_node = from_node;
      return std::array<Vec3, 3>{ha.point, hb.point, hc.point};
    }
    throw RunStopped{RunStatus::kDeviceFault,
                     "initialization: no facet of circumradius <= epsilon/3 found near (" + VecStr(a.point) + ")"};
  }

  static std::string VecStr(const Vec3& v) {
    std::ostringstream out;
    out << v.x() << ", " << v.y() << ", " << v.z();
    return out.str();
  }

  Vertex InsertFirst(const Vec3& p) {
    const Vertex v = dt.insert(ToPoint(p));
    v->info().sample = static_cast<int>(samples.size());
    samples.push_back(p);
    RecordSample(p, 0.0);
    return v;
  }

  // The trajectory's next event: to ProbeOptions::trajectory_sink when there is one, else kept.
  void Emit(TrajectoryEvent&& e) {
    ++trajectory_events;
    if (!opt.trajectory_sink) {
      trajectory.push_back(std::move(e));
      return;
    }
    const auto t0 = Clock::now();
    opt.trajectory_sink(e);
    sink_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
  }

  void RecordSample(const Vec3& p, double radius) {
    if (!opt.record_trajectory) return;
    TrajectoryEvent e;
    e.kind = TrajectoryEvent::Kind::kSample;
    e.origin = p;
    e.radius = radius;
    Emit(std::move(e));
  }

  // Three samples make the triangulation 2-dimensional: no tetrahedra to hang data on. Probe the facet's
  // dual line from both of its clip points on the boundary of Omega; insert the far hit (shared/DESIGN.md).
  void LeaveDimensionTwo(const std::array<Vec3, 3>& f) {
    const Vec3 fc = ToVec(CGAL::circumcenter(ToPoint(f[0]), ToPoint(f[1]), ToPoint(f[2])));
    const Vec3 nrm = (f[1] - f[0]).cross(f[2] - f[0]).normalized();
    double t_in = 0, t_out = 0;
    if (!opt.omega.ClipLine(fc, nrm, &t_in, &t_out)) throw std::logic_error("initial facet outside Omega");
    Vec3 best = Vec3::Zero();
    double best_radius = -1.0;
    for (int side = 0; side < 2; ++side) {
      const Vec3 start = side == 0 ? Vec3(fc + t_in * nrm) : Vec3(fc + t_out * nrm);
      GoToOutsidePoint(start, TrajectoryEvent::Motion::kPositioning);
      const RayHit h = Cast(side == 0 ? nrm : Vec3(-nrm));
      ++costs.probe_requests;
      if (!h.hit) continue;
      const double r = (h.point - f[0]).norm();
      if (r > best_radius) best_radius = r, best = h.point;
    }
    if (best_radius < 0.0)
      throw RunStopped{RunStatus::kDeviceFault, "initialization: the initial facet's dual line hit nothing"};
    InsertFirst(best);
    if (dt.dimension() != 3)
      throw RunStopped{RunStatus::kDeviceFault, "initialization: the first four samples are coplanar"};
  }

  // Section 3.1, "Initial construction": every vertex outside Omega is a root; DETECT_ACCESS from each.
  void InitialConstruction() {
    std::vector<Cell> cells;
    for (auto c = dt.all_cells_begin(); c != dt.all_cells_end(); ++c) cells.push_back(c);
    for (Cell c : cells) CreateNode(c);
    const int count = static_cast<int>(nodes.size());
    for (int id = 0; id < count; ++id) {
      if (!nodes[id].outside || !Live(id) || AllSidesKnown(id)) continue;
      pending_positioning = true;
      DetectAccess(id);
      pending_positioning = false;
    }
  }

  // A direction uniform on the unit sphere from two draws of gen (its height, then its azimuth).
  static Vec3 UniformDirection(std::mt19937_64& gen) {
    const auto uniform = [&gen]() { return static_cast<double>(gen() >> 11) * 0x1.0p-53; };
    const double z = 2.0 * uniform() - 1.0;
    const double phi = 2.0 * M_PI * uniform();
    const double rxy = std::sqrt(std::max(0.0, 1.0 - z * z));
    return Vec3(rxy * std::cos(phi), rxy * std::sin(phi), z);
  }

  static constexpr int kInitialApproaches = 16;  // starts a head tries when its guard stops the approach
  bool Initialize() {
    if (initialized) return !finished;
    initialized = true;
    try {
      std::mt19937_64 gen(opt.seed);
      const Vec3 dir = UniformDirection(gen);
      const Vec3 start = opt.omega.Inflated(opt.standoff).BoundaryPoint(dir);
      device.Reset(start);
      device_node = -1;
      MoveAlong({start, opt.omega.BoundaryPoint(dir)}, TrajectoryEvent::Motion::kInitialization);
      std::optional<std::array<Vec3, 3>> f =
          PersistentFacet(opt.interior_points[0].point, opt.interior_points[0].name);
      // A head's guard stopped it (its approach grazed S): another start on Omega's boundary, around outside.
      for (int attempt = 1; !f && attempt < kInitialApproaches; ++attempt) {
        const Vec3 q = opt.omega.BoundaryPoint(UniformDirection(gen));
        MoveAlong(Shell(device.position(), q), TrajectoryEvent::Motion::kInitialization);
        f = PersistentFacet(opt.interior_points[0].point, opt.interior_points[0].name);
      }
      if (!f) {
        throw RunStopped{RunStatus::kDeviceFault,
                         "initialization: the head's guard stopped every approach toward interior point '" +
                             opt.interior_points[0].name + "' (" + std::to_string(kInitialApproaches) + " starts)"};
      }
      for (const Vec3& p : *f) InsertFirst(p);
      LeaveDimensionTwo(*f);
      InitialConstruction();
      if (opt.check_invariants) CheckInvariants();
      return true;
    } catch (const RunStopped& s) {
      Stop(s);
      return false;
    }
  }

  void Stop(const RunStopped& s) {
    finished = true;
    status = s.status;
    message = s.message;
  }

  // ---------------------------------------------------------------- refinement (Section 3.2)
  bool ValidBall(const BallEntry& e) const {
    if (!Live(e.node) || Rec(e.node, e.side).version != e.version) return false;
    return Answer(Rec(e.node, e.side), Side(e.node, e.side)) == 1;
  }

  bool PopBall(BallEntry* out) {
    while (!queue.empty() && !ValidBall(queue.top())) queue.pop();
    if (queue.empty()) return false;
    if (opt.order == RefineOrder::kLargestFirst || !NearestBall(queue.top().radius / opt.order_factor, out)) {
      *out = queue.top();
      queue.pop();
    }
    return true;
  }

  // Issue 9: the valid bad ball nearest to the device among those within `threshold` of the largest radius.
  // Any such order keeps the guarantees (Section 5's bounds survive a constant factor).
  bool NearestBall(double threshold, BallEntry* out) {
    const Vec3 dev = device.position();
    const int rings = static_cast<int>(std::ceil(2.0 * opt.omega.Inflated(opt.standoff).CircumRadius() / grid_cell)) + 2;
    bool found = false;
    double best_d = kInf;
    auto visit = [&](int64_t key) {
      auto it = ball_grid.find(key);
      if (it == ball_grid.end() || it->second.max_radius < threshold) return;
      std::vector<BallEntry>& v = it->second.entries;
      double max_radius = 0.0;
      size_t keep = 0;
      for (size_t k = 0; k < v.size(); ++k) {
        const BallEntry e = v[k];
        // A ball below the threshold is kept unread (its record is a cache miss); a stale one goes once the
        // threshold comes down to it.
        if (e.radius >= threshold) {
          if (!Live(e.node) || Rec(e.node, e.side).version != e.version) continue;  // stale: dropped
          const double d = (Rec(e.node, e.side).point - dev).norm();
          // The record's answer (which needs the side's geometry) is checked only for a ball that would win.
          if (d < best_d || (found && d == best_d && e.seq < out->seq)) {
            if (!ValidBall(e)) continue;
            best_d = d;
            *out = e;
            found = true;
          }
        }
        v[keep++] = e;
        max_radius = std::max(max_radius, e.radius);
      }
      v.resize(keep);
      it->second.max_radius = max_radius;
      if (v.empty()) ball_grid.erase(it);
    };
    VisitRings(dev, grid_cell, rings, ball_grid, [&]() { return found ? best_d : kInf; }, visit);
    if (opt.check_invariants) {  // the grid walk against every ball in the grid
      const auto [any, d_min, seq_min] = NearestByBruteForce(
          ball_grid, dev, kInf, [&](const BallEntry& e) { return e.radius >= threshold && ValidBall(e); },
          [&](const BallEntry& e) { return Rec(e.node, e.side).point; });
      if (any != found || (found && (d_min != best_d || seq_min != out->seq)))
        throw std::logic_error("NearestBall: the grid walk missed the nearest bad ball");
    }
    return found;
  }

  bool Step() {
    final_evaluation.reset();
    if (!initialized && !Initialize()) return false;
    if (finished) return false;
    try {
      Vec3 p;
      double radius = 0.0;
      Cell hint;
      BallEntry e;
      const bool blocked = PopBlockedHit(&p, &radius, &hint);
      if (!blocked && !PopBall(&e)) {
        // ProbeOptions::defer_beyond: no bad ball known; the sides set aside may hold some.
        if (deferred_count > 0) {
          ServeDeferred(kInf, 1);
          return true;
        }
        return Closure();
      }
      if (opt.budgets.max_samples > 0 && static_cast<int64_t>(samples.size()) >= opt.budgets.max_samples) {
        if (blocked) blocked_hits.push_front(p);
        else queue.push(e);
        throw RunStopped{RunStatus::kBudgetExhausted,
                         "sample budget of " + std::to_string(opt.budgets.max_samples) + " reached"};
      }
      if (blocked) {
        ++costs.clearance_samples;
      } else {
        p = Rec(e.node, e.side).point;
        radius = e.radius;
        costs.manifold_samples += e.defect;
        hint = nodes[e.node].cell;
        ++Rec(e.node, e.side).version;  // this ball is consumed, whatever the insertion leaves of it
      }
      std::vector<int> created = Insert(p, hint);
      RecordSample(p, radius);
      Update(std::move(created), last_vertex);
      if (deferred_count > 0) ServeDeferred(opt.defer_beyond * opt.epsilon, 0);
      Progress(radius);
      if (opt.check_invariants) CheckInvariants();
      return true;
    } catch (const RunStopped& s) {
      Stop(s);
      return false;
    }
  }

  void Progress(double radius) {
    if (!opt.progress) return;
    progress_radius = std::max(progress_radius, radius);
    const auto now = Clock::now();
    if (std::chrono::duration<double>(now - last_progress).count() < 0.2) return;
    last_progress = now;
    radius = progress_radius;
    progress_radius = 0.0;
    // Set-aside sides hide facets (the area of a run that defers far edges grows with the work done, not
    // towards S's): no area then.
    if (opt.progress_area_period_s > 0.0 && opt.defer_beyond == 0.0 &&
        std::chrono::duration<double>(now - last_progress_area).count() >= opt.progress_area_period_s) {
      last_progress_area = now;
      progress_area = DelVArea();
    }
    ProbeProgress p;
    p.samples = static_cast<int64_t>(samples.size());
    p.probes = costs.probes;
    p.bad_balls = static_cast<int64_t>(queue.size());
    p.largest_bad_radius = radius;
    p.displacement = costs.displacement_total;
    p.component_run = component_run;
    p.area = progress_area;
    opt.progress(p);
  }

  // ---------------------------------------------------------------- output
  // A side answers "the dual facet is in Del^v" when its record hits within the current edge.
  bool SideInDelV(Cell c, int i, SideGeometry* g_out) const {
    const int id = c->info().node;
    const SideRecord& r = Rec(id, i);
    if (!r.cast || !r.hit) return false;  // Answer(r, g) == 1 needs a hit: most sides have none (no Side)
    const SideGeometry g = Side(id, i);
    if (!g.finite_facet || !g.meets_omega) return false;
    if (Answer(r, g) != 1) return false;
    if (g_out) *g_out = g;
    return true;
  }

  // When both sides saw S (an edge crossing S twice, possible only before the theory's regime), the side of
  // the older node speaks for the facet, so that the choice does not depend on CGAL's memory layout.
  bool FacetInDelV(const Dt::Facet& f, Dt::Facet* probed_side, SideGeometry* g) const {
    const Dt::Facet m = dt.mirror_facet(f);
    SideGeometry gf, gm;
    const bool in_f = SideInDelV(f.first, f.second, &gf);
    const bool in_m = SideInDelV(m.first, m.second, &gm);
    if (!in_f && !in_m) return false;
    const bool use_f = in_f && (!in_m || f.first->info().node < m.first->info().node);
    if (probed_side) *probed_side = use_f ? f : m;
    if (g) *g = use_f ? gf : gm;
    return true;
  }

  // Calls visit(side, g, tri) for each facet of Del^v_|S(E): its probed side, that side's geometry and the sample
  // indices of its three vertices (in the cell's vertex order).
  template <typename Visit>
  void ForEachDelVFacet(Visit visit) const {
    if (dt.dimension() < 3) return;
    for (auto f = dt.finite_facets_begin(); f != dt.finite_facets_end(); ++f) {
      Dt::Facet side;
      SideGeometry g;
      if (!FacetInDelV(*f, &side, &g)) continue;
      std::array<int, 3> tri;
      int k = 0;
      for (int j = 0; j < 4; ++j)
        if (j != side.second) tri[k++] = side.first->vertex(j)->info().sample;
      visit(side, g, tri);
    }
  }

  // The area of Del^v_|S(E) [m^2] (ExtractMesh's facets, summed).
  double DelVArea() const {
    double area = 0.0;
    ForEachDelVFacet([&](const Dt::Facet&, const SideGeometry&, const std::array<int, 3>& t) {
      area += 0.5 * (samples[t[1]] - samples[t[0]]).cross(samples[t[2]] - samples[t[0]]).norm();
    });
    return area;
  }

  // The output mesh in a canonical form: CGAL reports each facet from whichever of its two cells comes first
  // in memory, so vertices are numbered by sample index and triangles rotated and sorted, which makes the
  // mesh bitwise reproducible.
  // probed (optional): each triangle's probed side (node, side), in the mesh's order.
  TriMesh ExtractMesh(std::vector<int>* sample_index, std::vector<std::pair<int, int>>* probed = nullptr) const {
    TriMesh mesh;
    sample_index->clear();
    if (probed) probed->clear();
    if (dt.dimension() < 3) return mesh;
    std::vector<std::array<int, 3>> tris;  // sample indices, outward
    std::vector<std::pair<std::array<int, 3>, std::pair<int, int>>> tagged;  // with probed only
    ForEachDelVFacet([&](const Dt::Facet& side, const SideGeometry& g, std::array<int, 3> tri) {
      // Going along the edge, S is entered at the ball centre (left, for a hit seen from the far end): the
      // outward normal opposes the edge's direction (follows it).
      const bool exits = Rec(side.first->info().node, side.second).exits;
      const Vec3 nrm = (samples[tri[1]] - samples[tri[0]]).cross(samples[tri[2]] - samples[tri[0]]);
      if ((nrm.dot(g.dir) > 0.0) != exits) std::swap(tri[1], tri[2]);
      std::rotate(tri.begin(), std::min_element(tri.begin(), tri.end()), tri.end());
      if (probed) tagged.push_back({tri, {side.first->info().node, side.second}});
      else tris.push_back(tri);
    });
    if (probed) {
      std::sort(tagged.begin(), tagged.end());  // triangles are distinct: the order of tris alone
      for (const auto& t : tagged) tris.push_back(t.first), probed->push_back(t.second);
    } else {
      std::sort(tris.begin(), tris.end());
    }
    std::vector<int> map(samples.size(), -1);
    for (const auto& t : tris)
      for (int s : t) map[s] = 0;
    for (size_t s = 0; s < samples.size(); ++s) {
      if (map[s] < 0) continue;
      map[s] = static_cast<int>(mesh.vertices.size());
      mesh.vertices.push_back(samples[s]);
      sample_index->push_back(static_cast<int>(s));
    }
    for (const auto& t : tris) mesh.triangles.push_back({map[t[0]], map[t[1]], map[t[2]]});
    return mesh;
  }

  // Section 6, (C2): label the regions that Del^v bounds by flooding tetrahedra across facets not in Del^v;
  // label 0 is the exterior (it holds the infinite cells). Every tetrahedron lies wholly inside or outside.
  // Labels by node id (a live cell's node): -1 for ids of dead nodes.
  std::vector<int> RegionLabels() const {
    std::vector<int> label(nodes.size(), -1);
    const auto at = [&label](Cell c) -> int& { return label[c->info().node]; };
    int next = 1;
    std::vector<Cell> frontier;
    auto flood = [&](Cell seed, int id) {
      frontier.assign(1, seed);
      at(seed) = id;
      while (!frontier.empty()) {
        const Cell c = frontier.back();
        frontier.pop_back();
        for (int i = 0; i < 4; ++i) {
          const Cell nb = c->neighbor(i);
          if (at(nb) >= 0 || FacetInDelV(Dt::Facet(c, i), nullptr, nullptr)) continue;
          at(nb) = id;
          frontier.push_back(nb);
        }
      }
    };
    flood(dt.infinite_cell(), 0);
    for (auto c = dt.all_cells_begin(); c != dt.all_cells_end(); ++c)
      if (at(c) < 0) flood(c, next++);
    return label;
  }

  static double DistanceToMesh(const Vec3& p, const TriMesh& mesh) {
    double best = kInf;
    for (const auto& t : mesh.triangles)
      best = std::min(best, shapeprobe::PointTriangleDistance(p, mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]]));
    return best;
  }

  // Which components are meshed (Section 6, (C1) and (C2)), with per-component counts from the mesh.
  std::vector<ComponentReport> EvaluateComponents(const TriMesh& mesh, const std::vector<int>& sample_index) const {
    std::vector<ComponentReport> reports = components;
    if (dt.dimension() < 3) return reports;
    const std::vector<int> region = RegionLabels();
    std::vector<int> sample_to_mesh(samples.size(), -1);
    for (size_t k = 0; k < sample_index.size(); ++k) sample_to_mesh[sample_index[k]] = static_cast<int>(k);
    // Mesh components through shared vertices (union-find), to attribute facets to interior points.
    std::vector<int> parent(mesh.vertices.size());
    for (size_t k = 0; k < parent.size(); ++k) parent[k] = static_cast<int>(k);
    const auto find = [&parent](int x) {
      while (parent[x] != x) x = parent[x] = parent[parent[x]];
      return x;
    };
    for (const auto& t : mesh.triangles) {
      parent[find(t[1])] = find(t[0]);
      parent[find(t[2])] = find(t[0]);
    }
    for (size_t k = 0; k < reports.size(); ++k) {
      ComponentReport& r = reports[k];
      const Vec3& o = opt.interior_points[k].point;
      const Vertex nearest = dt.nearest_vertex(ToPoint(o));
      r.c1 = (ToVec(nearest->point()) - o).norm() < opt.epsilon_s;
      r.region = region[dt.locate(ToPoint(o))->info().node];
      r.c2 = r.region > 0;
      // (C1) alone can report a component that holds orphan samples but no facets (shared/DESIGN.md).
      const int mesh_vertex = sample_to_mesh[nearest->info().sample];
      r.meshed = r.c2 || (r.c1 && mesh_vertex >= 0);
      // Under A1 a point of O lies in the region bounded by Del^v or within epsilon of it (Lemma 6.2):
      // farther outside, it is in no object at all.
      if (!r.c2 && r.meshed && DistanceToMesh(o, mesh) > opt.epsilon) r.meshed = false;
      if (r.meshed && r.run < 0) r.run = component_run;
      r.samples = r.facets = 0;
      r.genus = -1;
      if (!r.meshed || mesh_vertex < 0) continue;
      const int label = find(mesh_vertex);
      TriMesh part;
      part.vertices = mesh.vertices;
      for (const auto& t : mesh.triangles)
        if (find(t[0]) == label) part.triangles.push_back(t);
      const MeshTopology topo = AnalyzeTopology(part);
      r.samples = topo.vertices;
      r.facets = topo.faces;
      if (topo.closed_manifold() && topo.genus.size() == 1) r.genus = topo.genus[0];
    }
    return reports;
  }

  // Costs::final_edges, the edges VoronoiEdges() reports with meets_omega && (a_active || b_active), and
  // Costs::unanswered_edges, those meeting Omega beside an active or line-visited vertex whose records answer
  // nothing (a facet of Del_|S could hide there; 0 when the device reached what a point probe would have):
  // one pass, without building the views.
  void CountFinalEdges(int64_t* final_edges, int64_t* unanswered) const {
    *final_edges = *unanswered = 0;
    if (dt.dimension() != 3) return;
    for (auto f = dt.finite_facets_begin(); f != dt.finite_facets_end(); ++f) {
      Dt::Facet side = *f;
      if (dt.is_infinite(side.first)) side = dt.mirror_facet(side);  // view from the finite cell
      const int id = side.first->info().node;
      const Node &a = nodes[id], &b = nodes[side.first->neighbor(side.second)->info().node];
      if (a.prev < 0 && !a.line_visited && b.prev < 0 && !b.line_visited) continue;  // counts in neither
      const SideGeometry g = Side(id, side.second);
      if (!g.meets_omega) continue;
      if (a.prev >= 0 || b.prev >= 0) ++*final_edges;
      if ((a.prev >= 0 || a.line_visited || b.prev >= 0 || b.line_visited) && KnownAnswer(id, side.second, g) < 0)
        ++*unanswered;
    }
  }

  ProbeResult Snapshot() const {
    ProbeResult out;
    out.status = status;
    out.message = message;
    // Section 3.2's guarantees are those of a finished refinement: a run stopped by a budget, a fault or bad
    // input is not certified whatever its epsilon.
    out.certified = status == RunStatus::kConverged && opt.epsilon < 0.091 * opt.epsilon_s;
    out.samples = samples;
    if (final_evaluation) {
      out.mesh = final_evaluation->mesh;
      out.mesh_sample_index = final_evaluation->sample_index;
      out.components = final_evaluation->reports;
    } else {
      out.mesh = ExtractMesh(&out.mesh_sample_index);
      out.components = EvaluateComponents(out.mesh, out.mesh_sample_index);
    }
    out.costs = costs;
    out.costs.samples = static_cast<int64_t>(samples.size());
    out.costs.facets = static_cast<int64_t>(out.mesh.triangles.size());
    out.costs.roadmap_nodes = static_cast<int64_t>(nodes.size());
    CountFinalEdges(&out.costs.final_edges, &out.costs.unanswered_edges);
    out.costs.time_device_s = device_seconds;
    out.costs.time_core_s = std::max(0.0, Elapsed() - device_seconds - sink_seconds);
    out.trajectory = trajectory;
    out.trajectory_events = trajectory_events;
    out.runs = component_run + 1;
    return out;
  }

  // ---------------------------------------------------------------- inspection
  void CheckInvariants() const {
    auto fail = [](const std::string& what) {
      throw std::logic_error("Prober invariant broken: " + what);
    };
    if (dt.dimension() == 3 && !dt.is_valid()) fail("the Delaunay triangulation is not valid");
    for (auto c = dt.all_cells_begin(); c != dt.all_cells_end(); ++c) {
      const int id = c->info().node;
      if (id < 0 || id >= static_cast<int>(nodes.size())) fail("a cell without a node");
      const Node& n = nodes[id];
      if (!Live(id) || n.cell != Cell(c)) fail("node " + std::to_string(id) + " does not point back to its cell");
      if (n.infinite != dt.is_infinite(c)) fail("node " + std::to_string(id) + " infinite flag");
      if (n.outside && n.prev != id) fail("root " + std::to_string(id) + " is not its own prev");
      if (n.prev >= 0 && !n.outside) Chain(id);  // throws when a stored path reaches an inactive vertex
    }
    if (live_bits.size() != (nodes.size() + 63) / 64) fail("live_bits does not cover the nodes");
    size_t live = 0;  // every cell's node is live (above), and no other node is
    for (size_t id = 0; id < nodes.size(); ++id) live += Live(static_cast<int>(id));
    if (live != static_cast<size_t>(std::distance(dt.all_cells_begin(), dt.all_cells_end())))
      fail("live nodes and cells differ in number");
    if (filled_bits.size() != (nodes.size() + 15) / 16) fail("filled_bits does not cover the nodes");
    for (size_t id = 0; id < nodes.size(); ++id)
      for (int i = 0; Live(static_cast<int>(id)) && i < 4; ++i)
        if (Rec(static_cast<int>(id), i).cast && !MaybeFilled(static_cast<int>(id), i))
          fail("node " + std::to_string(id) + " side " + std::to_string(i) + " filled without its bit");
  }

  std::vector<Polyline> ActivePaths() const {
    std::vector<Polyline> paths;
    for (size_t id = 0; id < nodes.size(); ++id) {
      const Node& n = nodes[id];
      if (!Live(static_cast<int>(id)) || n.outside || n.prev < 0) continue;
      Polyline p;
      const std::vector<int> chain = Chain(static_cast<int>(id));
      for (int x : chain) p.push_back(nodes[x].pos);
      p.push_back(nodes[chain.back()].anchor);
      paths.push_back(std::move(p));
    }
    return paths;
  }

  // shown_only: skips, before computing it, every edge with no active end whose dual facet is not in Del^v.
  std::vector<VoronoiEdgeView> VoronoiEdges(bool shown_only = false) const {
    std::vector<VoronoiEdgeView> out;
    if (dt.dimension() < 3) return out;
    for (auto f = dt.finite_facets_begin(); f != dt.finite_facets_end(); ++f) {
      Dt::Facet side = *f;
      if (dt.is_infinite(side.first)) side = dt.mirror_facet(side);  // view from the finite cell
      const int id = side.first->info().node;
      const bool in_del_v = FacetInDelV(*f, nullptr, nullptr);
      if (shown_only && !in_del_v && nodes[id].prev < 0 &&
          nodes[side.first->neighbor(side.second)->info().node].prev < 0)
        continue;
      const SideGeometry g = Side(id, side.second);
      VoronoiEdgeView e;
      e.facet = g.facet;
      for (int j = 0, k = 0; j < 4; ++j)  // in Side's order of the facet's vertices
        if (j != side.second) e.samples[k++] = side.first->vertex(j)->info().sample;
      e.meets_omega = g.meets_omega;
      e.a = g.origin;
      e.b = g.origin + g.length * g.dir;
      e.a_active = nodes[id].prev >= 0;
      e.b_active = nodes[g.neighbor].prev >= 0;
      e.in_del_v = in_del_v;
      out.push_back(e);
    }
    return out;
  }

  // ---------------------------------------------------------------- several components (Section 6)
  // Lemma 6.4: from an active vertex of V(p), p the sample nearest to o, walk free edges of the boundary of
  // V(p) until a vertex of V+(o) (closer to o than to p); a probe from there toward o hits S \ U.
  int FindAccessToComponent(const Vec3& o) {
    const Vertex p = dt.nearest_vertex(ToPoint(o));
    std::vector<Cell> around;
    dt.incident_cells(p, std::back_inserter(around));
    std::unordered_map<Cell, bool> in_cell;
    for (Cell c : around) in_cell[c] = true;
    std::vector<int> frontier;
    std::unordered_map<int, bool> seen;
    for (Cell c : around) {
      const int id = c->info().node;
      if (nodes[id].prev >= 0 && !nodes[id].outside) {
        frontier.push_back(id);
        seen[id] = true;
      }
    }
    const Vec3 pp = ToVec(p->point());
    for (size_t k = 0; k < frontier.size(); ++k) {
      const int id = frontier[k];
      const Node& n = nodes[id];
      if ((n.pos - o).norm() < (n.pos - pp).norm()) return id;
      for (int i = 0; i < 4; ++i) {
        const Cell nb = n.cell->neighbor(i);
        if (!in_cell.count(nb) || n.cell->vertex(i) == p) continue;  // stay on edges of V(p)
        const int w = nb->info().node;
        if (seen.count(w) || nodes[w].outside) continue;
        const SideGeometry g = Side(id, i);
        if (!g.finite_facet || !g.meets_omega || Answer(Rec(id, i), g) != 0) continue;
        if (nodes[w].prev < 0) continue;  // P2: a free edge from an active vertex leads to an active one
        seen[w] = true;
        frontier.push_back(w);
      }
    }
    return -1;
  }

  // ProbeOptions::manifold: queues the surface Delaunay ball of every facet of `mesh` (probed: each one's
  // probed side) that keeps it from being a closed 2-manifold, if wider than epsilon / 100, as one round (at
  // most kManifoldRounds). Returns whether it queued any: the refinement then goes on. Each is the centre of
  // an empty ball on S, like any insertion of Section 3.2, so every guarantee of the output is kept (and in the
  // certified regime Del^v is homeomorphic to S, Section 3.2: no round runs; the reference tests check that).
  bool QueueDefects(const TriMesh& mesh, const std::vector<std::pair<int, int>>& probed) {
    if (costs.manifold_rounds >= kManifoldRounds) return false;
    bool queued = false;
    for (int f : DefectFaces(mesh)) {
      const auto [id, i] = probed[f];
      const SideRecord& r = Rec(id, i);
      const double radius = BallRadius(Side(id, i), r.point);
      if (!(radius > 0.01 * opt.epsilon)) continue;
      BallEntry e{radius, id, i, r.version, ball_seq++};
      e.defect = true;
      PushBall(e);
      queued = true;
    }
    if (queued) ++costs.manifold_rounds;
    return queued;
  }

  bool NextComponent() {
    if (finished) return false;
    final_evaluation.reset();
    std::vector<int> sample_index;
    std::vector<std::pair<int, int>> probed;
    TriMesh mesh = ExtractMesh(&sample_index, opt.manifold ? &probed : nullptr);
    std::vector<ComponentReport> now = EvaluateComponents(mesh, sample_index);
    for (size_t k = 0; k < components.size(); ++k)
      if (now[k].meshed && components[k].run < 0) components[k].run = component_run;
    int target = -1;
    for (size_t k = 0; k < components.size(); ++k) {
      if (!now[k].meshed && (attempts[k] == 0 || (last_built[k] && attempts[k] < kComponentAttempts))) {
        target = static_cast<int>(k);
        break;
      }
    }
    if (target < 0) {
      if (opt.manifold && QueueDefects(mesh, probed)) return true;
      final_evaluation = Evaluation{std::move(mesh), std::move(sample_index), std::move(now)};
      return false;
    }
    const int attempt = attempts[target]++;
    last_built[target] = false;
    const Vec3& o = opt.interior_points[target].point;
    try {
      const int v = FindAccessToComponent(o);
      std::array<Vec3, 3> f;
      bool built = false;
      // A head's line casts stand wherever their hops left them, maybe close beside S, where the
      // initialization's moves toward S would not leave the head room: it starts from Omega's boundary.
      if (v >= 0 && !head_lines && GoToNode(v, TrajectoryEvent::Motion::kPositioning)) {
        const std::optional<std::array<Vec3, 3>> g = PersistentFacet(o, opt.interior_points[target].name);
        if (g) {
          f = *g;
          built = (ToVec(dt.nearest_vertex(ToPoint(f[0]))->point()) - f[0]).norm() > opt.epsilon;
        }
      }
      if (!built) {
        // Fallback: probe toward o from points on the boundary of Omega (Section 6.1's start).
        // A later attempt on the same component starts from other points of the boundary.
        std::mt19937_64 gen(opt.seed + 7919 * (target + 1) + 104729 * static_cast<uint64_t>(attempt));
        for (int attempt = 0; attempt < 64 && !built; ++attempt) {
          const Vec3 q = opt.omega.BoundaryPoint(UniformDirection(gen));
          GoToOutsidePoint(q, TrajectoryEvent::Motion::kPositioning);
          const RayHit h = Cast((o - q).normalized());
          ++costs.probe_requests;
          if (!h.hit || h.distance > (o - q).norm()) continue;
          if ((ToVec(dt.nearest_vertex(ToPoint(h.point))->point()) - h.point).norm() <= opt.epsilon_s) continue;
          const std::optional<std::array<Vec3, 3>> g = PersistentFacet(o, opt.interior_points[target].name);
          if (!g) continue;  // a head's guard stopped it: another point
          f = *g;
          built = true;
        }
      }
      if (!built) return NextComponent();  // this one stays unmeshed; reported as such
      // A sample budget is kept here too: the component's three samples must fit under it.
      if (opt.budgets.max_samples > 0 &&
          static_cast<int64_t>(samples.size() + f.size()) > opt.budgets.max_samples)
        throw RunStopped{RunStatus::kBudgetExhausted,
                         "sample budget of " + std::to_string(opt.budgets.max_samples) + " reached (no room for the " +
                             std::to_string(f.size()) + " samples that start component '" +
                             opt.interior_points[target].name + "')"};
      last_built[target] = true;
      ++component_run;
      for (const Vec3& p : f) {
        std::vector<int> created = Insert(p, dt.locate(ToPoint(p)));
        RecordSample(p, 0.0);
        Update(std::move(created), last_vertex);
      }
      return true;
    } catch (const RunStopped& s) {
      Stop(s);
      return false;
    }
  }

  ProbeResult Run() {
    if (Initialize()) {
      while (true) {
        while (Step()) {
        }
        if (finished || !NextComponent()) break;
      }
    }
    if (!finished) {
      finished = true;
      status = RunStatus::kConverged;
    }
    ProbeResult result = Snapshot();
    const bool below_bound = opt.epsilon < 0.091 * opt.epsilon_s;
    // Two interior points in one region bounded by Del^v: one object holds both (A1 asks for one point per
    // component), or an object is nested in another (outside the paper's assumptions, Section 6).
    std::string shared;
    for (size_t a = 0; a < result.components.size(); ++a)
      for (size_t b = a + 1; b < result.components.size(); ++b)
        if (result.components[a].region > 0 && result.components[a].region == result.components[b].region)
          shared += (shared.empty() ? "" : "; ") + std::string("'") + result.components[a].name + "' and '" +
                    result.components[b].name + "'";
    if (!shared.empty() && result.status == RunStatus::kConverged) {
      status = result.status = RunStatus::kInvalidInput;
      message = result.message = "interior points " + shared +
                                 " lie in the same meshed object: give one interior point per object, and no "
                                 "object nested inside another (Section 6)";
    }
    for (const ComponentReport& c : result.components) {
      if (c.meshed || result.status != RunStatus::kConverged) continue;
      status = result.status = RunStatus::kInvalidInput;
      message = result.message = "interior point '" + c.name + "' lies in no object that the probe could reach";
      // Beyond Section 3.2's bound a reached object's mesh may enclose no interior point, sought again or not:
      // the point may be right and epsilon too coarse.
      if (!below_bound) {
        std::ostringstream hint;
        hint << " and mesh at epsilon " << opt.epsilon << " (uncertified: not below 0.091 epsilon_s = "
             << 0.091 * opt.epsilon_s << "); a smaller epsilon may mesh it, else the point is outside every object";
        message = result.message += hint.str();
      }
    }
    result.certified = result.status == RunStatus::kConverged && below_bound;  // not after invalid_input above
    return result;
  }
};

Prober::Prober(ProbeDevice& device, const ProbeOptions& options)
    : impl_(std::make_unique<Impl>(device, options)) {}
Prober::~Prober() = default;
bool Prober::Initialize() { return impl_->Initialize(); }
bool Prober::Step() { return impl_->Step(); }
bool Prober::NextComponent() { return impl_->NextComponent(); }
ProbeResult Prober::Run() { return impl_->Run(); }
ProbeResult Prober::Snapshot() const { return impl_->Snapshot(); }
RunStatus Prober::status() const { return impl_->status; }
bool Prober::finished() const { return impl_->finished; }
std::vector<Polyline> Prober::ActivePaths() const { return impl_->ActivePaths(); }
std::vector<VoronoiEdgeView> Prober::VoronoiEdges() const { return impl_->VoronoiEdges(); }
std::vector<VoronoiEdgeView> Prober::ShownVoronoiEdges() const { return impl_->VoronoiEdges(true); }
const std::vector<Vec3>& Prober::samples() const { return impl_->samples; }
void Prober::CheckInvariants() const { impl_->CheckInvariants(); }

ProbeResult Probe(ProbeDevice& device, const ProbeOptions& options) {
  Prober prober(device, options);
  return prober.Run();
}

}  // namespace shapeprobe
