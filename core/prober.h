// Learning a smooth surface by probing: Chew's Delaunay refinement with the segment oracle replaced by a
// probe device that walks free Voronoi edges.
//   J.-D. Boissonnat, L. J. Guibas, S. Oudot, "Learning Smooth Shapes by Probing", CGTA 2007.
// Sections 3.1-3.2 (algorithm), 5 (costs), 6 (several components).
//
// One free function: Probe(device, options) -> ProbeResult. The core sees the world only through the
// ProbeDevice; it never intersects anything with the surface itself.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/mesh.h"
#include "core/probe_device.h"

namespace shapeprobe {

/// How the run ended. Expected outcomes are values, never exceptions.
enum class RunStatus { kConverged, kBudgetExhausted, kDeviceFault, kInvalidInput };
const char* ToString(RunStatus status);

/// Which bad ball is refined next (issue 9). kLargestFirst is the paper's (Section 3.2).
enum class RefineOrder { kLargestFirst, kNearestWithinFactor };
/// How the device travels between stored free paths. kPaper: up the prev chain, along the shell, down.
/// kShortestKnownFree: the shortest way over segments known free (for a head: traversed), around Omega on a
/// shell only as high as the hop needs; with a head also a straight guarded move to the target under a
/// certifying ray when that saves more than ray_cost epsilon (Costs::shortcuts).
enum class Planner { kPaper, kShortestKnownFree };
/// Where the ray that answers PROBE(e) starts (issue 9). kVertex: at e's active endpoint, or where e enters
/// Omega when that endpoint is a root (the paper's, with footnote 3). kLine: at the point x of e's supporting
/// line nearest to the device (behind e's start too, except for a root's edge), reached straight under a
/// ray that certifies the hop; a ray from x along e answers PROBE(e) when it meets S on e (the facet is in
/// Del_|S), or, with a ray back toward e's start, finds e free. When that is not the cheapest, the device
/// goes to e's start straight under a ray, or along the planned way. More rays, less motion. Needs
/// Planner::kShortestKnownFree. With a head (clearance > 0) the device moves lazily too: it enters no
/// vertex (no clearance test); each hop stays inside Omega and is certified by the device's proximity guard
/// instead of a ray, and a hop the guard stops falls back to points of the line behind the vertex, a way the
/// head traversed, where the line crosses Omega's boundary, or a walk down the vertex's stored path (where the
/// guard stops that, the surface point there is inserted, as with vertex casts). Its roadmap holds only
/// segments it has moved along. Del^v is the one a point probe would find (Costs::unanswered_edges).
enum class CastFrom { kVertex, kLine };
/// In which order Update (Section 3.1) visits the Voronoi vertices an insertion created (issue 9).
/// kCreation: CGAL's order (the paper leaves it open). kNearestFirst: a nearest-neighbour chain from the
/// device over where each visit starts (a root's first edge entering Omega, else the vertex reached from the
/// new sample's facet); the same visits, so the same guarantees, in another order.
enum class UpdateOrder { kCreation, kNearestFirst };
/// The update order measured best for a strategy (issue 9): nearest-first for a locality-aware order that sets
/// nothing aside; with defer_beyond > 0 the far visits are set aside anyway and the order gained nothing
/// (bench/README.md), so CGAL's. The bench's and the tests' strategy tables both use it.
UpdateOrder MeasuredUpdateOrder(RefineOrder order, double defer_beyond);
/// The line strategy's measured settings (issue 9, bench/README.md: line casts with reuse): set aside beyond
/// 0.625 epsilon, a ray worth 0.75 epsilon. The bench's and the tests' strategy tables both use them (the CI
/// suite and scenarios/torus_low_motion.yaml spell them out).
inline constexpr double kMeasuredLineDeferBeyond = 0.625;  ///< [epsilon]
inline constexpr double kMeasuredLineRayCost = 0.75;       ///< [epsilon]

/// The samples of the initial construction (Section 3.2): a facet's three and the hit that makes Del 3-dimensional.
inline constexpr int64_t kInitialSamples = 4;

/// Limits of one run; 0 means unlimited.
struct Budgets {
  int64_t max_samples = 0;  ///< 0 or >= kInitialSamples
  int64_t max_probes = 0;
  double max_displacement = 0.0;  ///< [m]
  double max_wall_time_s = 0.0;   ///< [s]
};

/// A named point of assumption A1, interior to one component of the object.
struct InteriorPoint {
  std::string name;
  Vec3 point = Vec3::Zero();
};

/// The largest ProbeOptions::serve_candidates.
inline constexpr int kMaxServeCandidates = 64;

/// ProbeOptions::manifold: at most this many rounds of refining the facets around the mesh's defects.
inline constexpr int kManifoldRounds = 32;

struct ProbeOptions {
  double epsilon = 0.1;     ///< refinement radius bound [m], > 0
  double epsilon_s = 0.4;   ///< known lower bound on the reach (A3) [m], > 0
  Omega omega;              ///< A2
  double standoff = 0.1;    ///< margin of the travel shell outside Omega [m], > 0
  std::vector<InteriorPoint> interior_points;  ///< A1, one per component, at least one
  uint64_t seed = 1;        ///< picks the first probe position on the boundary of Omega
  Budgets budgets;
  RefineOrder order = RefineOrder::kLargestFirst;
  Planner planner = Planner::kPaper;
  double order_factor = 2.0;  ///< kNearestWithinFactor: take the nearest bad ball of radius >= max/factor
  CastFrom cast_from = CastFrom::kVertex;
  UpdateOrder update_order = UpdateOrder::kCreation;
  /// CastFrom::kLine: what one extra ray is worth in motion [epsilon], >= 0: a hop onto a line costs a ray
  /// that certifies it. Torus at epsilon 0.1 with line casts: 1 -> 33.5 probes/N, 32.1 displacement/(N eps);
  /// 3 -> 29.3, 33.3; 6 -> 25.5, 38.1. With defer_beyond 1 (and reuse): 1.5 -> 19.9, 9.05; 3 -> 18.2, 10.2.
  double ray_cost = 3.0;
  /// Issue 9: answer PROBE(e) from the rays cast before along e's line (a Voronoi edge keeps its dual facet's
  /// line; an insertion shortens it and makes its vertices new, so the paper's records, kept per vertex, are
  /// lost), without moving or casting. Sound: a free stretch of the line covering e, or a hit of S on e.
  /// With a head too: a remembered free stretch also tells how far past e's end the line is free.
  bool reuse_lines = false;
  /// Issue 9: a side whose ray would be cast farther than this many epsilon from the device is set aside and
  /// served when the device comes that near, or once no bad ball is known, nearest first (a new sample's
  /// Voronoi cell reaches far; the next samples nearby cut most of that away before it is served). 0: off
  /// (the paper's order). Needs Planner::kShortestKnownFree. With a head and vertex casts (no lazy motion:
  /// the device stands at the vertex whose edges it answers) only the edges of roots are set aside, those
  /// that enter Omega far from the device, which it would reach along the shell.
  double defer_beyond = 0.0;
  /// Issue 9, CastFrom::kLine with defer_beyond > 0: once no bad ball is known, the next side served is the
  /// one whose hop onto its line is shortest from where the device stands, among this many set-aside sides
  /// stored nearest to it (within min(8 d, d + 16 epsilon), d the nearest one's distance); 1 to 64; 1: the
  /// nearest stored. More compare more hops and cost core time (torus at 0.1, `shapeprobe run` under
  /// callgrind, 8 / 16 / 32: 341 M / 386 M / 404 M core instructions, the paper's strategy 163 M) for less
  /// motion (chair at 0.025: 10.4 / 9.77 / 9.40 displacement per sample and epsilon; torus at 0.1: 7.45 / 7.23
  /// / 6.94).
  int serve_candidates = 32;
  /// Head clearance [m], >= 0; the prober uses max(clearance, the device's head radius). With vertex casts
  /// (for CastFrom::kLine see there) a Voronoi vertex is entered only when the ray along the edge that
  /// reaches it stays free for twice this beyond it and its empty ball is wider than twice this; the surface point seen too close beyond it is inserted as a
  /// sample while farther than epsilon / 2 from all samples. With a head the device travels only along
  /// segments it has traversed, and a first traversal stopped by the device's proximity guard
  /// (MoveReport::blocked) turns back and inserts the surface point found there. The edges of a free vertex
  /// the head cannot enter are answered by rays along their own lines from points of the line behind it
  /// that the head reaches (Costs::line_answers), so Del^v is the one a point probe would find there.
  /// 0 with a point probe.
  double clearance = 0.0;
  /// Beyond Section 3.2's bound (epsilon >= 0.091 epsilon_s) Del^v may be pinched or torn (two objects
  /// joined at a vertex across a gap narrower than epsilon, thin parts): when no bad ball is left and the
  /// mesh is not a closed 2-manifold, refine the surface Delaunay ball of every facet on a boundary or
  /// non-manifold edge or at a non-manifold vertex, whatever its radius, and go on, until the mesh is one
  /// (as CGAL's surface mesher does with Manifold_tag). Up to kManifoldRounds such rounds; a round with no
  /// ball wider than epsilon / 100 ends it. Runs that end closed are unchanged. Costs::manifold_samples.
  bool manifold = true;
  bool record_trajectory = true;
  /// With record_trajectory: when set, each event goes here as it happens (never from another thread) and is
  /// not kept in ProbeResult::trajectory (a long run's trajectory is most of its memory: `shapeprobe run`
  /// writes it to disk as it goes). Its time counts in neither Costs::time_core_s nor time_device_s.
  std::function<void(const struct TrajectoryEvent&)> trajectory_sink;
  bool check_invariants = false;  ///< expensive O(n) checks after every insertion and nearest-first search (tests)
  /// Called now and then with the state of the run (never from another thread).
  std::function<void(const struct ProbeProgress&)> progress;
  /// > 0: ProbeProgress::area is measured at most this often [s] (a pass over the triangulation; 0: never, as
  /// for the benchmarks, whose core times it would change).
  double progress_area_period_s = 0.0;

  /// @throws std::invalid_argument naming the field and its allowed range.
  void Validate() const;
};

struct ProbeProgress {
  int64_t samples = 0;
  int64_t probes = 0;
  int64_t bad_balls = 0;
  double largest_bad_radius = 0.0;  ///< the largest bad ball refined since the last report [m]
  double displacement = 0.0;        ///< [m]
  int component_run = 0;            ///< Section 6: which run of the algorithm (0-based)
  /// The area of Del^v_|S(E) [m^2], measured at most every ProbeOptions::progress_area_period_s (the last
  /// measure in between; 0 before the first, when the period is 0, and with defer_beyond, whose set-aside sides
  /// hide facets): the reporter's estimate of the samples to come.
  double area = 0.0;
};

/// The three costs of Section 5 under the stable names of shared/DESIGN.md.
struct Costs {
  int64_t samples = 0;
  int64_t facets = 0;
  int64_t probes = 0;          ///< physical rays cast
  int64_t probe_requests = 0;  ///< PROBE calls of Figure 2 before caching
  double displacement_total = 0.0;        ///< [m]
  double displacement_detection = 0.0;    ///< [m], inside DETECT_ACCESS
  double displacement_positioning = 0.0;  ///< [m], everything else (positioning and initialization)
  int64_t voronoi_vertices_created = 0;
  int64_t roadmap_nodes = 0;   ///< Voronoi vertices kept in memory (current and former)
  int64_t clearance_samples = 0;  ///< samples inserted because the head could not enter a vertex (issue 5)
  int64_t guarded_stops = 0;      ///< moves the head's proximity guard stopped beside S (issue 5)
  int64_t shortcuts = 0;  ///< straight guarded moves a head took instead of the planned way (issue 9)
  int64_t reused_answers = 0;     ///< PROBE(e) answered by an earlier ray along e's line (reuse_lines, issue 9)
  int64_t deferred_sides = 0;     ///< sides set aside to be served later (defer_beyond, issue 9)
  int64_t closure_sides = 0;      ///< sides the final closure found unanswered (defer_beyond, issue 9)
  /// Sides set aside that a ray from the other end of their edge answered, taken from the pool then instead of
  /// by a search (defer_beyond, issue 9).
  int64_t answered_while_set_aside = 0;
  /// Searches of the set-aside sides when no bad ball is known, with line casts (each serves one), and how
  /// many of them the far cache answered without walking the pool (the same answer; defer_beyond, issue 9).
  int64_t far_searches = 0;
  int64_t far_cache_answers = 0;
  /// Samples inserted because the mesh was not a closed 2-manifold when no bad ball was left
  /// (ProbeOptions::manifold), and the rounds that queued them.
  int64_t manifold_samples = 0;
  int64_t manifold_rounds = 0;
  int64_t line_answers = 0;       ///< edges of vertices no head can enter, answered along their lines (issue 5)
  /// Current Voronoi edges that meet Omega with an active endpoint: the rays any edge-by-edge certification
  /// must have cast at least (issue 9). Each needs an answer, and a ray, cast along one line, answers at most
  /// one: an edge lies on its dual facet's normal line through the facet's circumcentre, and distinct facets
  /// (no four samples cocircular) have distinct lines. A property of the diagram, not a cost of the strategy;
  /// 0 while the triangulation is not 3-dimensional.
  int64_t final_edges = 0;
  /// Voronoi edges meeting Omega with an active endpoint (or one whose edges a head answered along their
  /// lines) that no ray answered: 0 when Del^v is the one a point probe would have found.
  int64_t unanswered_edges = 0;
  double time_core_s = 0.0;
  double time_device_s = 0.0;
};

/// One executed action, in order. A move's path is the polyline actually sent to the device.
struct TrajectoryEvent {
  enum class Kind { kMove, kProbe, kSample };
  enum class Motion { kInitialization, kPositioning, kDetection };
  Kind kind = Kind::kMove;
  Motion motion = Motion::kPositioning;  ///< kMove only
  Polyline path;                         ///< kMove: executed polyline
  Vec3 origin = Vec3::Zero();            ///< kProbe: ray origin; kSample: the inserted point
  Vec3 dir = Vec3::Zero();               ///< kProbe: unit direction
  RayHit result;                         ///< kProbe
  double radius = 0.0;                   ///< kSample: radius of the refined ball [m]
};

/// Section 6: what became of one component (one interior point).
struct ComponentReport {
  std::string name;
  bool meshed = false;
  bool c1 = false;  ///< dist(o_i, E) < epsilon_s
  bool c2 = false;  ///< o_i inside the region bounded by Del^v
  int region = 0;   ///< which region bounded by Del^v holds o_i (0: outside all of them)
  int run = -1;     ///< run of the algorithm in which it was meshed
  int64_t samples = 0;
  int64_t facets = 0;
  int genus = -1;
};

struct ProbeResult {
  RunStatus status = RunStatus::kConverged;
  std::string message;       ///< why, when not converged
  bool certified = false;    ///< converged, and epsilon < 0.091 epsilon_s (Section 3.2); otherwise no theorem applies
  std::vector<Vec3> samples; ///< E, in insertion order
  TriMesh mesh;              ///< Del^v_|S(E), outward; vertices are the referenced samples
  std::vector<int> mesh_sample_index;  ///< mesh vertex -> index in samples
  Costs costs;
  std::vector<TrajectoryEvent> trajectory;  ///< empty when ProbeOptions::trajectory_sink took the events
  int64_t trajectory_events = 0;            ///< events recorded (kept here or sent to the sink)
  std::vector<ComponentReport> components;
  int runs = 0;              ///< runs of the algorithm (Section 6): one per component, more when one is sought again
};

/// Runs the probing algorithm. Never throws for expected outcomes; device faults and budgets end the run
/// with the matching status and whatever was computed so far.
/// @throws std::invalid_argument when options are invalid (before any probing).
ProbeResult Probe(ProbeDevice& device, const ProbeOptions& options);

}  // namespace shapeprobe
