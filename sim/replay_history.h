// The core's true state during a recorded run: Del^v_|S(E) and the active part of the Voronoi graph after
// every step of the algorithm, re-derived by re-running the core (core/prober_state.h) against the run's
// probe log (sim/replay_device.h), with no world at all (shared/DESIGN.md, "Run directory").
//
// Steps: Prober::Initialize, each Prober::Step (one sample insertion and its update, Section 3.1 "Update")
// and each Prober::NextComponent (Section 6). The state recorded after a step belongs to the position (events
// executed) at which the run had executed all of that step's moves, probes and sample insertions; between
// two such positions the shown state is the last completed step's (the core is never observed mid-step).
//
// Memory: per step only the change of the recorded edge set (added / removed / changed entries, in a shared
// pool), so a run of N samples costs O(total cavity sizes) ~ O(N), not O(N^2). The core is re-run lazily: a
// position is computed when first asked for (forward only; the recorded changes make going back free).
// Time: each recorded step scans the current Voronoi diagram (O(N)), so at most kMaxRecordedSteps steps are
// recorded (a larger run records every k-th step) and runs above kMaxSamples samples are not re-run (the
// caller falls back to the approximation).
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "core/prober.h"

namespace shapeprobe {
class Prober;
}

namespace shapeprobe::sim {

struct RunData;
class ReplayDevice;

/// A facet of Del^v_|S(E) at some position.
struct ShownFacet {
  /// Indices into RunData::samples, smallest first, counter-clockwise seen from outside the object (the
  /// side the ball was probed from, else the active end of the dual Voronoi edge).
  std::array<int, 3> samples{};
  /// [m] radius of the facet's surface Delaunay ball when `ball_known` (its centre is the logged hit on the
  /// dual Voronoi edge), else the facet's circumradius (a lower bound on that radius).
  double radius = 0.0;
  bool ball_known = false;
  bool bad = false;  ///< radius > epsilon (Section 7's colours: green bad, red good)
};

/// A segment of the active part of the Voronoi graph, inside Omega: a Voronoi edge with an active end.
/// When only one end is active and the edge's dual facet is in Del^v, the segment runs from the active end
/// to the ball centre on S (the free part); otherwise it is the whole edge clipped to Omega.
struct ShownEdge {
  Vec3 a = Vec3::Zero(), b = Vec3::Zero();  ///< [m]
  bool to_surface = false;                  ///< the dual facet is in Del^v (the edge meets S)
};

class ReplayHistory {
 public:
  /// Runs with more samples are not re-run (the re-run costs O(steps recorded x N)).
  static constexpr int64_t kMaxSamples = 20000;
  /// At most about this many steps are recorded: a larger run records every k-th Step (each recorded state is
  /// still the core's true state, the shown state just changes less often).
  static constexpr int64_t kMaxRecordedSteps = 1500;

  /// Prepares the re-run of `run` (kept by reference: it must outlive this object); computes nothing yet.
  /// When the run cannot be re-run (no scenario, too large, invalid options), available() is false and
  /// problem() says why.
  /// `max_recorded_steps` (>= 1): see kMaxRecordedSteps. @throws std::invalid_argument when it is < 1.
  explicit ReplayHistory(const RunData& run, int64_t max_recorded_steps = kMaxRecordedSteps);
  ~ReplayHistory();
  ReplayHistory(const ReplayHistory&) = delete;
  ReplayHistory& operator=(const ReplayHistory&) = delete;

  /// True while the re-run reproduces the run (and when it could start at all).
  bool available() const { return problem_.empty(); }
  /// Why the state is not (or no longer) the core's: "" while it is.
  const std::string& problem() const { return problem_; }

  /// The state shown at `position` (events executed): Del^v and the active Voronoi edges of the last
  /// completed step whose events all lie in the first `position` events, re-running the core as needed.
  /// @returns false when that position is beyond what the re-run reproduced (problem() says why); then the
  ///          outputs are untouched.
  /// @param step_position the position at which the shown step completed (-1: before the first step).
  bool StateAt(int64_t position, std::vector<ShownFacet>* facets, std::vector<ShownEdge>* edges,
               int64_t* step_position);

  /// Steps recorded so far, the positions at which they completed, and the bytes held by the recorded changes.
  int64_t steps() const { return static_cast<int64_t>(step_position_.size()); }
  const std::vector<int64_t>& step_positions() const { return step_position_; }
  size_t memory_bytes() const;
  /// Re-runs the core to the end of the run (or until it stops reproducing it).
  void ComputeAll();
  /// Called every 2 s of wall time while one call of StateAt or ComputeAll re-runs the core (a long run's
  /// re-run takes a minute), with the position the re-run has reached; none by default.
  void SetProgress(std::function<void(int64_t position)> progress) { progress_ = std::move(progress); }

 private:
  // One recorded edge (the dual of a finite Delaunay facet, inside Omega) in the pool.
  struct Entry {
    Vec3 a, b;               // the edge clipped to Omega
    Vec3 center;             // ball centre on S when ball_known
    double radius = 0.0;     // see ShownFacet::radius
    bool a_active = false, b_active = false, in_del_v = false, ball_known = false;
    bool probed_from_a = false;  // ball_known: the logged probe was cast from a
    bool reversed = false;       // the ascending sample order faces inward
  };
  // One change of step k: the entry of `key` goes from pool index `before` to `after` (-1: absent).
  struct Change {
    uint64_t key;
    int32_t before, after;
  };

  bool Advance();  // runs one more step of the core; false when done or diverged
  void Record();
  void Fail(const std::string& why);
  void FindBall(Entry* e, const std::array<Vec3, 3>& facet) const;
  void MoveCursor(int64_t step);  // applies / undoes changes so that cursor_ holds step `step`'s state

  const RunData& run_;
  std::string problem_;
  double epsilon_ = 0.0;
  double tolerance_ = 0.0;  // [m] matching probe origins to edge ends
  std::unique_ptr<ReplayDevice> device_;
  std::unique_ptr<Prober> prober_;
  std::function<void(int64_t)> progress_;
  std::chrono::steady_clock::time_point last_progress_{};
  void ReportProgress(std::chrono::steady_clock::time_point call_start);
  enum class Phase { kInitialize, kStep, kNextComponent, kDone } phase_ = Phase::kInitialize;

  int64_t samples_ = 0;          // samples inserted by the re-run so far
  int64_t stride_ = 1;           // record every stride_-th Step (large runs)
  int64_t unrecorded_ = 0;       // Steps since the last recorded one
  // Probe origins on a grid of cell tolerance_ -> probe event indices.
  std::unordered_map<uint64_t, std::vector<int>> probes_at_;
  // Scan of the run's events up to the last recorded position: counts of each kind.
  int64_t scanned_ = 0, scanned_moves_ = 0, scanned_probes_ = 0, scanned_samples_ = 0;

  std::vector<Entry> pool_;
  std::vector<Change> changes_;
  std::vector<int64_t> step_position_;  // (steps) position at which step k completed
  std::vector<int64_t> step_begin_;     // (steps + 1) first change of step k in changes_
  struct Slot {
    int32_t entry;        // pool index
    uint32_t seen;        // generation of the last Record() that saw the key
  };
  std::unordered_map<uint64_t, Slot> latest_;     // key -> entry: the state of the last recorded step
  uint32_t generation_ = 0;
  std::unordered_map<uint64_t, int32_t> cursor_;  // key -> pool index: the state of step cursor_step_
  int64_t cursor_step_ = -1;
  bool diverged_ = false;
};

}  // namespace shapeprobe::sim
