#include "sim/replay_history.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "core/prober_state.h"
#include "sim/replay.h"
#include "sim/replay_device.h"

namespace shapeprobe::sim {
namespace {

constexpr double kOriginTolerance = 1e-9;     // [-] x scene size: a probe origin "is" an edge end
constexpr double kParallel = 1e-9;            // [-] 1 - cos(angle) below which a probe runs along an edge
constexpr double kEquidistance = 1e-6;        // [-] relative spread of a ball centre's distances to the facet
constexpr int kSampleBits = 21;               // facet keys pack three sample indices

uint64_t FacetKey(std::array<int, 3> s) {
  return (static_cast<uint64_t>(s[0]) << (2 * kSampleBits)) | (static_cast<uint64_t>(s[1]) << kSampleBits) |
         static_cast<uint64_t>(s[2]);
}

uint64_t CellKey(int64_t x, int64_t y, int64_t z) {
  uint64_t h = static_cast<uint64_t>(x) * 0x9E3779B97F4A7C15ull;
  h ^= static_cast<uint64_t>(y) * 0xC2B2AE3D27D4EB4Full + (h << 6) + (h >> 2);
  h ^= static_cast<uint64_t>(z) * 0x165667B19E3779F9ull + (h << 6) + (h >> 2);
  return h;
}

}  // namespace

ReplayHistory::ReplayHistory(const RunData& run, int64_t max_recorded_steps) : run_(run), epsilon_(run.epsilon) {
  if (max_recorded_steps < 1) {
    throw std::invalid_argument("ReplayHistory: max_recorded_steps must be >= 1 (got " +
                                std::to_string(max_recorded_steps) + ")");
  }
  if (!run.scenario) {
    problem_ = "the run's scenario is not available (" + run.scenario_problem + ")";
    return;
  }
  if (static_cast<int64_t>(run.samples.size()) > kMaxSamples) {
    problem_ = std::to_string(run.samples.size()) + " samples: runs above " + std::to_string(kMaxSamples) +
               " samples are not re-run (O(N^2))";
    return;
  }
  const Scenario& sc = *run.scenario;
  ProbeOptions options = sc.probe;
  options.progress = nullptr;
  options.record_trajectory = false;
  options.check_invariants = false;
  options.budgets.max_wall_time_s = 0.0;  // wall time does not replay; the log's end stops the re-run instead
  const double max_range = sc.device.max_range > 0.0
                               ? sc.device.max_range
                               : 2.0 * options.omega.Inflated(options.standoff).CircumRadius();
  stride_ = std::max<int64_t>(1, (static_cast<int64_t>(run.samples.size()) + max_recorded_steps - 1) / max_recorded_steps);
  tolerance_ = kOriginTolerance * (options.omega.CircumRadius() + options.standoff);
  for (size_t i = 0; i < run.events.size(); ++i) {
    const EventView e = run.events[i];
    if (e.kind != TrajectoryEvent::Kind::kProbe || !e.result.hit) continue;
    const Vec3 q = e.origin / tolerance_;
    probes_at_[CellKey(static_cast<int64_t>(std::floor(q.x())), static_cast<int64_t>(std::floor(q.y())),
                       static_cast<int64_t>(std::floor(q.z())))]
        .push_back(static_cast<int>(i));
  }
  try {
    device_ = std::make_unique<ReplayDevice>(ProbeLog(run.events), max_range, sc.device.head_radius);
    device_->SetMoveEnds(MoveEnds(run.events));
    prober_ = std::make_unique<Prober>(*device_, options);
  } catch (const std::exception& e) {
    problem_ = std::string("the core does not accept the run's options: ") + e.what();
    prober_.reset();
    device_.reset();
  }
  step_begin_.push_back(0);
}

ReplayHistory::~ReplayHistory() = default;

void ReplayHistory::Fail(const std::string& why) {
  diverged_ = true;
  if (problem_.empty()) problem_ = why;
}

bool ReplayHistory::Advance() {
  if (!prober_ || diverged_ || phase_ == Phase::kDone) return false;
  const int64_t moves = device_->moved(), probes = device_->answered();
  bool more = false;
  try {
    switch (phase_) {
      case Phase::kInitialize:
        more = prober_->Initialize();
        phase_ = more ? Phase::kStep : Phase::kDone;
        break;
      case Phase::kStep:
        more = prober_->Step();
        if (!more) phase_ = prober_->finished() ? Phase::kDone : Phase::kNextComponent;
        break;
      case Phase::kNextComponent:
        more = prober_->NextComponent();
        phase_ = more ? Phase::kStep : Phase::kDone;
        break;
      case Phase::kDone: return false;
    }
  } catch (const std::exception& e) {
    Fail(std::string("the core stopped while re-running the run: ") + e.what());
    return false;
  }
  if (device_->diverged()) {
    // Asked past the log's end: the run stopped (interrupted, wall time) inside this step. Every position of
    // the run is covered by the steps before it.
    if (device_->answered() == device_->log_size() && device_->divergence().find("past the end") != std::string::npos) {
      phase_ = Phase::kDone;
      return false;
    }
    Fail("the re-run of the core diverged from the run's probe log (" + device_->divergence() + ")");
    return false;
  }
  // A call that returned false without moving or probing changed nothing (no bad ball left, no component);
  // Steps left unrecorded by the stride are recorded now, so that the last state is always there.
  if (!more && device_->moved() == moves && device_->answered() == probes) {
    if (unrecorded_ > 0) {
      unrecorded_ = 0;
      Record();
    }
    return !diverged_ && phase_ != Phase::kDone;
  }
  // Large runs: record every stride_-th Step, and every other call.
  if (phase_ == Phase::kStep && more && ++unrecorded_ < stride_ && steps() > 0) return true;
  unrecorded_ = 0;
  Record();
  return !diverged_ && phase_ != Phase::kDone;
}

void ReplayHistory::FindBall(Entry* e, const std::array<Vec3, 3>& facet) const {
  e->ball_known = false;
  e->radius = Circumradius(facet[0], facet[1], facet[2]);
  if (!e->in_del_v) return;
  const double length = (e->b - e->a).norm();
  if (!(length > 0.0)) return;
  double best = INFINITY;
  for (int end = 0; end < 2; ++end) {
    const Vec3& from = end == 0 ? e->a : e->b;
    const Vec3 dir = (end == 0 ? e->b - e->a : e->a - e->b) / length;
    const Vec3 lo = (from - Vec3::Constant(0.5 * tolerance_)) / tolerance_;
    const Vec3 hi = (from + Vec3::Constant(0.5 * tolerance_)) / tolerance_;
    for (int64_t x = static_cast<int64_t>(std::floor(lo.x())); x <= static_cast<int64_t>(std::floor(hi.x())); ++x) {
      for (int64_t y = static_cast<int64_t>(std::floor(lo.y())); y <= static_cast<int64_t>(std::floor(hi.y())); ++y) {
        for (int64_t z = static_cast<int64_t>(std::floor(lo.z())); z <= static_cast<int64_t>(std::floor(hi.z()));
             ++z) {
          auto it = probes_at_.find(CellKey(x, y, z));
          if (it == probes_at_.end()) continue;
          for (int i : it->second) {
            const EventView p = run_.events[i];
            if ((p.origin - from).norm() > tolerance_ || p.dir.dot(dir) < 1.0 - kParallel) continue;
            if (p.result.distance > length + tolerance_) continue;
            const Vec3& c = p.result.point;
            const double r0 = (c - facet[0]).norm(), r1 = (c - facet[1]).norm(), r2 = (c - facet[2]).norm();
            if (std::max({r0, r1, r2}) - std::min({r0, r1, r2}) > kEquidistance * r0) continue;
            if (r0 < best) {
              best = r0;
              e->center = c;
              e->radius = r0;
              e->ball_known = true;
              e->probed_from_a = end == 0;
            }
          }
        }
      }
    }
  }
}

void ReplayHistory::Record() {
  // Only the edges shown (an active end, or the dual facet in Del^v): computing the whole diagram at every
  // recorded step was most of a re-run's time.
  const std::vector<VoronoiEdgeView> views = prober_->ShownVoronoiEdges();
  if (views.empty()) {
    Fail("the re-run of the core has no Voronoi diagram after its step " + std::to_string(steps()));
    return;
  }
  ++generation_;
  // Samples inserted so far: the re-run's must be the run's, in the run's order (also checked below against
  // the run's events).
  const std::vector<Vec3>& inserted = prober_->samples();
  for (; samples_ < static_cast<int64_t>(inserted.size()); ++samples_) {
    // A sample past the run's last one, with the probe log used up: the run stopped inside this step (a partial
    // run), whose events the steps before cover.
    if (run_.partial && samples_ >= static_cast<int64_t>(run_.samples.size()) &&
        device_->answered() == device_->log_size()) {
      samples_ = static_cast<int64_t>(run_.samples.size());
      phase_ = Phase::kDone;
      return;
    }
    if (samples_ >= static_cast<int64_t>(run_.samples.size()) || !(inserted[samples_] == run_.samples[samples_])) {
      Fail("the re-run of the core inserted sample " + std::to_string(samples_) + " elsewhere than the run did");
      return;
    }
  }
  const size_t first_change = changes_.size();
  for (const VoronoiEdgeView& v : views) {
    if (!v.meets_omega || !(v.a_active || v.b_active || v.in_del_v)) continue;
    std::array<int, 3> s = v.samples;  // the re-run's sample indices, which are the run's (checked above)
    std::sort(s.begin(), s.end());
    const uint64_t key = FacetKey(s);
    Entry e;
    e.a = v.a;
    e.b = v.b;
    e.a_active = v.a_active;
    e.b_active = v.b_active;
    e.in_del_v = v.in_del_v;
    auto it = latest_.find(key);
    if (it != latest_.end()) {
      it->second.seen = generation_;
      const Entry& old = pool_[it->second.entry];
      if (old.a == e.a && old.b == e.b && old.a_active == e.a_active && old.b_active == e.b_active &&
          old.in_del_v == e.in_del_v) {
        continue;
      }
    }
    FindBall(&e, v.facet);
    // Outward: toward the end the ball was probed from, else the active end (the object lies beyond S).
    {
      const Vec3 outward = (e.ball_known ? e.probed_from_a : e.a_active) ? Vec3(e.a - e.b) : Vec3(e.b - e.a);
      const Vec3& p0 = run_.samples[s[0]];
      const Vec3 normal = (run_.samples[s[1]] - p0).cross(run_.samples[s[2]] - p0);
      e.reversed = normal.dot(outward) < 0.0;
    }
    const int32_t entry = static_cast<int32_t>(pool_.size());
    pool_.push_back(e);
    if (it != latest_.end()) {
      changes_.push_back({key, it->second.entry, entry});
      it->second.entry = entry;
    } else {
      changes_.push_back({key, -1, entry});
      latest_.emplace(key, Slot{entry, generation_});
    }
  }
  for (auto it = latest_.begin(); it != latest_.end();) {
    if (it->second.seen != generation_) {
      changes_.push_back({it->first, it->second.entry, -1});
      it = latest_.erase(it);
    } else {
      ++it;
    }
  }
  // Where the run stands: every move and probe of the re-run is one event of the run, and so is every sample
  // (the re-run's, checked above to be the run's in its order).
  const int64_t samples = samples_;
  const int64_t position = device_->moved() + device_->answered() + samples;
  const int64_t n = static_cast<int64_t>(run_.events.size());
  while (scanned_ < position && scanned_ < n) {
    switch (run_.events.kind(scanned_)) {
      case TrajectoryEvent::Kind::kMove: ++scanned_moves_; break;
      case TrajectoryEvent::Kind::kProbe: ++scanned_probes_; break;
      case TrajectoryEvent::Kind::kSample: ++scanned_samples_; break;
    }
    ++scanned_;
  }
  if (scanned_ != position || scanned_moves_ != device_->moved() || scanned_probes_ != device_->answered() ||
      scanned_samples_ != samples) {
    Fail("the re-run of the core does not reproduce the run's events after its step " + std::to_string(steps()) +
         " (" + std::to_string(device_->moved()) + " moves, " + std::to_string(device_->answered()) + " probes, " +
         std::to_string(samples) + " samples; the run has " + std::to_string(scanned_moves_) + ", " +
         std::to_string(scanned_probes_) + ", " + std::to_string(scanned_samples_) + " in its first " +
         std::to_string(scanned_) + " events)");
    changes_.resize(first_change);
    return;
  }
  step_position_.push_back(position);
  step_begin_.push_back(static_cast<int64_t>(changes_.size()));
}

void ReplayHistory::MoveCursor(int64_t step) {
  while (cursor_step_ < step) {
    ++cursor_step_;
    for (int64_t c = step_begin_[cursor_step_]; c < step_begin_[cursor_step_ + 1]; ++c) {
      const Change& ch = changes_[c];
      if (ch.after >= 0) cursor_[ch.key] = ch.after;
      else cursor_.erase(ch.key);
    }
  }
  while (cursor_step_ > step) {
    for (int64_t c = step_begin_[cursor_step_ + 1] - 1; c >= step_begin_[cursor_step_]; --c) {
      const Change& ch = changes_[c];
      if (ch.before >= 0) cursor_[ch.key] = ch.before;
      else cursor_.erase(ch.key);
    }
    --cursor_step_;
  }
}

bool ReplayHistory::StateAt(int64_t position, std::vector<ShownFacet>* facets, std::vector<ShownEdge>* edges,
                            int64_t* step_position) {
  const auto start = std::chrono::steady_clock::now();
  while (!diverged_ && prober_ && phase_ != Phase::kDone &&
         (step_position_.empty() || step_position_.back() <= position)) {
    Advance();
    ReportProgress(start);
  }
  if (!prober_) return false;
  const int64_t step =
      static_cast<int64_t>(std::upper_bound(step_position_.begin(), step_position_.end(), position) -
                           step_position_.begin()) -
      1;
  if (diverged_ && step + 1 == steps() && (step < 0 || position > step_position_[step])) return false;
  MoveCursor(step);
  std::vector<std::pair<uint64_t, int32_t>> entries(cursor_.begin(), cursor_.end());
  std::sort(entries.begin(), entries.end());
  facets->clear();
  edges->clear();
  for (const auto& [key, index] : entries) {
    const Entry& e = pool_[index];
    if (e.in_del_v) {
      ShownFacet f;
      f.samples = {static_cast<int>(key >> (2 * kSampleBits)),
                   static_cast<int>((key >> kSampleBits) & ((1u << kSampleBits) - 1)),
                   static_cast<int>(key & ((1u << kSampleBits) - 1))};
      if (e.reversed) std::swap(f.samples[1], f.samples[2]);
      f.radius = e.radius;
      f.ball_known = e.ball_known;
      f.bad = e.radius > epsilon_;
      facets->push_back(f);
    }
    if (!e.a_active && !e.b_active) continue;
    ShownEdge s;
    s.a = e.a;
    s.b = e.b;
    s.to_surface = e.in_del_v;
    if (e.in_del_v && e.ball_known && e.a_active != e.b_active) {
      if (e.a_active) s.b = e.center;
      else s.a = e.center;
    }
    edges->push_back(s);
  }
  *step_position = step >= 0 ? step_position_[step] : -1;
  return true;
}

void ReplayHistory::ReportProgress(std::chrono::steady_clock::time_point call_start) {
  if (!progress_ || step_position_.empty()) return;
  const auto now = std::chrono::steady_clock::now();
  if (now - std::max(call_start, last_progress_) < std::chrono::seconds(2)) return;
  last_progress_ = now;
  progress_(step_position_.back());
}

void ReplayHistory::ComputeAll() {
  const auto start = std::chrono::steady_clock::now();
  while (Advance()) ReportProgress(start);
}

size_t ReplayHistory::memory_bytes() const {
  constexpr size_t kNode = 48;  // rough per-element cost of an unordered_map node
  size_t probes = 0;
  for (const auto& [key, list] : probes_at_) probes += kNode + list.capacity() * sizeof(int);
  return pool_.capacity() * sizeof(Entry) + changes_.capacity() * sizeof(Change) +
         (step_position_.capacity() + step_begin_.capacity()) * sizeof(int64_t) +
         (latest_.size() + cursor_.size()) * kNode + probes;
}

}  // namespace shapeprobe::sim
