// Replay of a run directory (shared/DESIGN.md, "Run directory") without a window: loading and checking the
// files, an event cursor, the state of the run after any prefix of its trajectory, and the layers a viewer
// draws. `shapeprobe view` and `shapeprobe render` (issue 7) draw what this computes; nothing here knows
// MuJoCo or OpenGL.
//
// Positions: a run has N trajectory events; position p in [0, N] means "the first p events have been
// executed" (p = 0: before the first move, p = N: the end of the run).
//
// Facets and the Voronoi graph: the run directory stores only the final mesh and the samples; the core's
// state at an intermediate position is re-derived by re-running the core against the run's probe log
// (sim/replay_history.h): the true Del^v_|S(E) and the active part of the Voronoi graph after the last
// completed step of the algorithm. When the run cannot be re-run (its scenario no longer loads, too many
// samples, the re-run diverges) the facets fall back to an approximation, with a note (core_note()): the
// final facets whose three vertices have all been inserted by then (the true complex also held facets that
// later insertions destroyed), and no Voronoi graph. Colours follow Section 7 of the paper: red for a facet
// circumscribed by a good ball, green for a bad one; a facet is bad when the radius of its surface Delaunay
// ball (known when the re-run finds the logged hit at its centre) exceeds epsilon, else when its
// circumradius does (a lower bound on that radius, so a facet marked bad is bad).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "core/prober.h"
#include "sim/event_log.h"
#include "sim/replay_history.h"
#include "sim/scenario.h"

namespace shapeprobe::sim {

/// A run directory that cannot be replayed: missing, not a run directory, incomplete or corrupt. what()
/// names the directory or file (and line) and what is wrong.
class RunDirectoryError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Everything a replay reads from a run directory, checked for consistency.
struct RunData {
  std::string dir;                  ///< the directory as given
  std::string name;                 ///< metrics.json "name"
  std::string status;               ///< "converged", "budget_exhausted", ...
  std::string message;              ///< why, when not converged
  bool partial = false;             ///< metrics.json "partial": the run did not converge
  double epsilon = 0.0;             ///< [m], > 0
  int64_t probes_total = 0;         ///< metrics.json "probes" (checked against the trajectory)
  double displacement_total = 0.0;  ///< metrics.json "displacement.total" [m]
  EventLog events;                  ///< trajectory.jsonl, in execution order
  std::vector<Vec3> samples;        ///< samples.xyz: E in insertion order (= the sample events, in order)
  TriMesh mesh;                     ///< mesh.off: the final Del^v_|S(E); every vertex is a sample
  /// The resolved scenario of metrics.json, loaded again (for the object and Omega); empty when it no longer
  /// loads (e.g. a mesh file moved): then `scenario_problem` says why.
  std::optional<Scenario> scenario;
  std::string scenario_problem;
  /// Remarks a viewer should show: partial run, status, scenario problems.
  std::vector<std::string> notes;
};

/// Reads and checks `dir`: metrics.json, trajectory.jsonl, samples.xyz and mesh.off must exist and agree
/// (sample events = samples.xyz line by line, probe events = "probes", mesh vertices among the samples).
/// A partial run loads (with a note); only unusable directories throw.
/// @throws RunDirectoryError naming the directory or the file (and line) and what is wrong. Never crashes on
///         corrupt input.
RunData LoadRunDirectory(const std::string& dir);

/// The layers a viewer draws; each can be toggled. kVoronoi: the active part of the Voronoi graph.
enum class Layer { kGantry = 0, kBeam, kSamples, kFacets, kPaths, kObject, kVoronoi };
inline constexpr int kLayerCount = 7;

/// Which layers are on (all by default). Keys 1..7 of the viewer toggle them in enum order: 1 gantry,
/// 2 beam, 3 samples, 4 facets, 5 paths, 6 object, 7 voronoi.
class Layers {
 public:
  bool on(Layer layer) const { return on_[static_cast<int>(layer)]; }
  void Set(Layer layer, bool on) { on_[static_cast<int>(layer)] = on; }
  void Toggle(Layer layer) { Set(layer, !on(layer)); }
  /// Toggles the layer of viewer key '1' + index; returns false (nothing changes) for other keys.
  bool ToggleKey(char key);
  /// "gantry", "beam", "samples", "facets", "paths", "object", "voronoi".
  static const char* Name(Layer layer);
  /// "1 gantry [on]  2 beam [off] ..." for the on-screen help.
  std::string Describe() const;

 private:
  std::array<bool, kLayerCount> on_{true, true, true, true, true, true, true};
};

/// The last probe's beam: origin to hit point, or to origin + max range along dir for a miss.
struct Beam {
  Vec3 origin = Vec3::Zero();
  Vec3 end = Vec3::Zero();
  bool hit = false;
  int64_t event = -1;  ///< index of the probe event
};

/// The run after the first `position` events.
struct ReplayState {
  int64_t position = 0;       ///< events executed, in [0, event_count]
  int64_t event_count = 0;
  int64_t samples = 0;        ///< samples inserted so far (the first `samples` of RunData::samples)
  int64_t probes = 0;         ///< probe events so far
  int64_t moves = 0;          ///< move events so far
  double displacement = 0.0;  ///< executed path length so far [m]
  bool has_device = false;    ///< false before the first move or probe
  Vec3 device = Vec3::Zero(); ///< laser origin: end of the last move (or origin of a probe made since) [m]
  std::optional<Beam> beam;   ///< the last probe so far
  /// The path being executed: the last executed event's polyline when that event is a move, else empty.
  Polyline current_path;
  /// Del^v_|S(E) shown at this position (in a fixed order): the core's (core_exact) or the approximation.
  std::vector<ShownFacet> facets;
  int64_t bad_facets = 0;     ///< how many of `facets` are bad
  /// The active part of the Voronoi graph (only when core_exact; the run's files cannot approximate it).
  std::vector<ShownEdge> voronoi;
  /// True: facets and voronoi are the core's state re-derived from the probe log.
  bool core_exact = false;
  /// core_exact: the position at which the shown step of the core completed (-1: before the first step,
  /// during initialization: nothing shown yet).
  int64_t core_position = -1;
};

/// Costs so far after a sample insertion (one point of the cost plot).
struct CostPoint {
  int64_t position = 0;       ///< events executed
  int64_t samples = 0;        ///< N so far
  int64_t probes = 0;         ///< physical rays so far
  double displacement = 0.0;  ///< executed motion so far [m]
};

struct ReplayOptions {
  /// Re-run the core for the true Del^v and Voronoi graph (sim/replay_history.h); false: the approximation.
  bool rerun_core = true;
  /// Steps recorded at most (a larger run records every k-th step; ReplayHistory::kMaxRecordedSteps), >= 1.
  int64_t max_recorded_steps = ReplayHistory::kMaxRecordedSteps;
};

/// The event cursor over a loaded run, plus the per-facet data. Invariants (CheckInvariants): position in
/// [0, size()], prefix counts non-decreasing and ending at the run's totals. StateAt re-runs the core lazily
/// (it is const but not thread-safe); not copyable or movable (the re-run refers to run()).
class Replay {
 public:
  /// @pre `run` came from LoadRunDirectory (or is consistent in the same way).
  explicit Replay(RunData run, const ReplayOptions& options = {});
  Replay(const Replay&) = delete;
  Replay& operator=(const Replay&) = delete;

  const RunData& run() const { return run_; }
  /// Number of trajectory events N.
  int64_t size() const { return static_cast<int64_t>(run_.events.size()); }
  int64_t position() const { return position_; }
  bool at_end() const { return position_ == size(); }

  /// Executes the next event; false (and no change) at the end.
  bool Step();
  /// Undoes the last executed event; false (and no change) at the start.
  bool StepBack();
  /// Scrubs to `position`, clamped to [0, size()].
  void Seek(int64_t position);
  void JumpToStart() { Seek(0); }
  void JumpToEnd() { Seek(size()); }
  /// The next position (after the current one) whose last executed event is a sample insertion, or size().
  int64_t NextSamplePosition() const;

  /// The state at the current position / at any position in [0, size()].
  ReplayState State() const { return StateAt(position_); }
  ReplayState StateAt(int64_t position) const;

  /// The costs after every sample event, in order (the curves of `shapeprobe render`'s cost plot).
  std::vector<CostPoint> CostCurve() const;

  /// Why facets are approximated and no Voronoi graph is shown, at some positions or all ("" when the
  /// re-run reproduced every position asked for so far). The re-run is lazy: a divergence late in the run
  /// shows here once a position beyond it was asked for.
  std::string core_note() const;
  /// The re-run of the core (nullptr with ReplayOptions::rerun_core false).
  ReplayHistory* history() const { return history_.get(); }

  /// Per facet of the final mesh (the approximation): the position at which it appears (all three vertices
  /// inserted), its circumradius [m] and whether it is bad (circumradius > epsilon).
  int64_t facet_appears(int f) const { return facet_appears_.at(f); }
  double facet_circumradius(int f) const { return facet_radius_.at(f); }
  bool facet_bad(int f) const { return facet_radius_.at(f) > run_.epsilon; }

  Layers& layers() { return layers_; }
  const Layers& layers() const { return layers_; }

  /// Parses an event list such as "0,100,last" into positions, in the given order. Items are integers in
  /// [0, size()] or "last" / "end" (= size()).
  /// @throws std::invalid_argument naming the bad item and the allowed range.
  std::vector<int64_t> ParsePositions(const std::string& list) const;

  /// Aborts with context when an invariant is broken (tests call it after steps).
  void CheckInvariants() const;

 private:
  RunData run_;
  int64_t position_ = 0;
  Layers layers_;
  // Prefix data, (N + 1) entries: value after the first p events.
  std::vector<int64_t> samples_before_;
  std::vector<int64_t> probes_before_;
  std::vector<int64_t> moves_before_;
  std::vector<double> displacement_before_;
  std::vector<int64_t> last_probe_before_;   // index of the last probe event among the first p, -1: none
  std::vector<int64_t> last_locate_before_;  // index of the last move or probe event among the first p, -1
  std::vector<int64_t> facet_appears_;       // (facets) position at which each final facet appears
  std::vector<double> facet_radius_;         // (facets) circumradius [m]
  std::vector<int> facets_by_appearance_;    // facet indices sorted by appearance position
  std::vector<std::array<int, 3>> facet_samples_;  // (facets) sample indices, ascending
  std::unique_ptr<ReplayHistory> history_;   // the re-run of the core; lazily advanced by StateAt
};

/// Circumradius of the triangle abc [m] (infinity for a degenerate triangle).
double Circumradius(const Vec3& a, const Vec3& b, const Vec3& c);

/// Playback timing of a viewer: play/pause and a speed in events per second.
class Playback {
 public:
  static constexpr double kMinSpeed = 0.25;    ///< [events/s]
  static constexpr double kMaxSpeed = 8192.0;  ///< [events/s]

  bool playing() const { return playing_; }
  double speed() const { return speed_; }
  void TogglePlay() { playing_ = !playing_; carry_ = 0.0; }
  void Pause() { playing_ = false; carry_ = 0.0; }
  /// Doubles / halves the speed, within [kMinSpeed, kMaxSpeed].
  void Faster();
  void Slower();
  /// Events to execute after `dt` seconds of wall time (0 when paused); the fraction carries over.
  /// @pre dt >= 0.
  int64_t Advance(double dt);

 private:
  bool playing_ = false;
  double speed_ = 32.0;
  double carry_ = 0.0;
};

}  // namespace shapeprobe::sim
