// Replay of a run directory (shared/DESIGN.md, "Run directory") without a window: loading and checking the
// files, an event cursor, the state of the run after any prefix of its trajectory, and the layers a viewer
// draws. `shapeprobe view` and `shapeprobe render` (issue 7) draw what this computes; nothing here knows
// MuJoCo or OpenGL.
//
// Positions: a run has N trajectory events; position p in [0, N] means "the first p events have been
// executed" (p = 0: before the first move, p = N: the end of the run).
//
// Facets: the run directory stores only the final mesh Del^v_|S(E) and the samples E. The facets shown at
// position p are the final facets whose three vertices have all been inserted by then: an approximation of
// Del^v_|S at that event (the true complex also held facets that later insertions destroyed). Colours follow
// Section 7 of the paper: red for a facet circumscribed by a good ball, green for a bad one; here a facet is
// bad when its circumradius exceeds epsilon (the circumradius is a lower bound on its Delaunay ball's radius,
// so a facet marked bad is bad; at convergence no final facet is).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "core/prober.h"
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
  std::vector<TrajectoryEvent> events;  ///< trajectory.jsonl, in execution order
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

/// The layers a viewer draws; each can be toggled.
enum class Layer { kGantry = 0, kBeam, kSamples, kFacets, kPaths, kObject };
inline constexpr int kLayerCount = 6;

/// Which layers are on (all by default). Keys 1..6 of the viewer toggle them in enum order.
class Layers {
 public:
  bool on(Layer layer) const { return on_[static_cast<int>(layer)]; }
  void Set(Layer layer, bool on) { on_[static_cast<int>(layer)] = on; }
  void Toggle(Layer layer) { Set(layer, !on(layer)); }
  /// Toggles the layer of viewer key '1' + index; returns false (nothing changes) for other keys.
  bool ToggleKey(char key);
  /// "gantry", "beam", "samples", "facets", "paths", "object".
  static const char* Name(Layer layer);
  /// "1 gantry [on]  2 beam [off] ..." for the on-screen help.
  std::string Describe() const;

 private:
  std::array<bool, kLayerCount> on_{true, true, true, true, true, true};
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
  /// Facets of the final mesh shown at this position (indices into RunData::mesh.triangles, ascending).
  std::vector<int> facets;
  int64_t bad_facets = 0;     ///< how many of `facets` are bad (circumradius > epsilon)
};

/// Costs so far after a sample insertion (one point of the cost plot).
struct CostPoint {
  int64_t position = 0;       ///< events executed
  int64_t samples = 0;        ///< N so far
  int64_t probes = 0;         ///< physical rays so far
  double displacement = 0.0;  ///< executed motion so far [m]
};

/// The event cursor over a loaded run, plus the per-facet data. Invariants (CheckInvariants): position in
/// [0, size()], prefix counts non-decreasing and ending at the run's totals.
class Replay {
 public:
  /// @pre `run` came from LoadRunDirectory (or is consistent in the same way).
  explicit Replay(RunData run);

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

  /// Per facet of the final mesh: the position at which it appears (all three vertices inserted), its
  /// circumradius [m] and whether it is bad (circumradius > epsilon).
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
