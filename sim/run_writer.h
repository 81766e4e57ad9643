// The run directory of shared/DESIGN.md: everything one run writes, and the reader of its trajectory log.
//
//   mesh.ply, mesh.off   Del^v_|S(E), outward; ASCII, coordinates with 17 significant digits
//   samples.xyz          E in insertion order, one "x y z" line per sample
//   trajectory.jsonl     one JSON object per TrajectoryEvent, in execution order:
//                          {"kind":"move","motion":"positioning","path":[[x,y,z],...]}
//                          {"kind":"probe","origin":[x,y,z],"dir":[x,y,z],"hit":true,"distance":d,"point":[x,y,z]}
//                          {"kind":"sample","point":[x,y,z],"radius":r}
//                        Every probe with its answer is there, so a replay device can re-answer the run's rays.
//   metrics.json         the costs under the metric names of DESIGN.md, status, certification, the
//                        per-component reports, the resolved scenario, the seed and the versions
//                        (shapeprobe, CGAL, MuJoCo); "partial": true when the run did not converge, and
//                        "partial_outputs" ("prober" or "trajectory") when an exception cut it short.
// Doubles are printed with %.17g (trajectory.jsonl: the shortest text that reads back the same, std::to_chars), so
// reading the files back gives the same bits.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "core/mesh.h"
#include "core/prober.h"
#include "sim/event_log.h"
#include "sim/scenario.h"

namespace shapeprobe::sim {

/// File names inside a run directory.
inline constexpr const char* kMeshPlyFile = "mesh.ply";
inline constexpr const char* kMeshOffFile = "mesh.off";
inline constexpr const char* kSamplesFile = "samples.xyz";
inline constexpr const char* kMetricsFile = "metrics.json";
inline constexpr const char* kTrajectoryFile = "trajectory.jsonl";

/// What the caller knows beyond the ProbeResult.
struct RunExtras {
  std::string mujoco_version;  ///< MuJoCo's version string; empty when the run used no MuJoCo
  /// Non-empty when the run was cut short by an exception (what()): metrics.json then says
  /// "status": "internal_error" and "partial": true, whatever result.status holds.
  std::string error;
  bool interrupted = false;    ///< with `error`: stopped by the user (Ctrl-C); "status": "interrupted"
  /// With `error`: the result is the prober's state when it stopped (samples, mesh and costs so far), not only
  /// the trajectory written so far and the samples, rays and motion it holds.
  bool snapshot = false;
  /// trajectory.jsonl was written as the run went (TrajectoryWriter): WriteRunDirectory leaves it as it is.
  bool trajectory_written = false;
  double trajectory_s = 0.0;  ///< [s] spent writing it during the run (metrics.json "time.trajectory_s")
  double wall_time_s = 0.0;    ///< the whole run, setup included [s]
  /// ProbeDevice::Report() at the end of the run: metrics.json "device_report" (non-finite values as null).
  std::vector<std::pair<std::string, double>> device_report;
  /// A converged run's ray hits farther than 2 epsilon from every sample: on a part of S the mesh does not
  /// hold (an object without an interior point); metrics.json "stray_hits".
  int64_t stray_hits = 0;
};

/// True when the run is partial: not converged, or interrupted (extras.error).
bool IsPartialRun(const ProbeResult& result, const RunExtras& extras);

/// "converged", "budget_exhausted", "device_fault", "invalid_input"; when extras.error is set "internal_error",
/// or "interrupted" when extras.interrupted.
std::string RunStatusName(const ProbeResult& result, const RunExtras& extras);

/// Creates `dir` (and parents) and writes the five files, metrics.json last.
/// @returns the mesh's topology, as metrics.json records it (measured once; `run`'s summary prints it).
/// @throws std::runtime_error naming the file that cannot be written.
MeshTopology WriteRunDirectory(const std::string& dir, const Scenario& scenario, const ProbeResult& result,
                               const RunExtras& extras = {});

/// Creates `dir` (and parents) for a run and removes the five files an earlier run left there, and the
/// scene.xml, scene_reconstruction.stl and scene_object<N>.stl that `render` wrote from it, so that a run that dies without a word (SIGKILL)
/// leaves no stale metrics.json beside its own trajectory, and no scene shows an earlier reconstruction.
/// @returns whether it created `dir`. @throws std::runtime_error naming what cannot be created or removed.
bool PrepareRunDirectory(const std::string& dir);

/// trajectory.jsonl written as the run goes (ProbeOptions::trajectory_sink): the same bytes as WriteTrajectory,
/// without holding the events (most of a long run's memory). Add copies the event into a batch; a thread of the
/// writer formats and writes the batches in order (formatting was ~15 % of a long analytic run's time).
class TrajectoryWriter {
 public:
  /// @throws std::runtime_error naming the file.
  explicit TrajectoryWriter(std::string path);
  ~TrajectoryWriter();
  TrajectoryWriter(const TrajectoryWriter&) = delete;
  TrajectoryWriter& operator=(const TrajectoryWriter&) = delete;
  /// @throws std::runtime_error naming the file once a write failed (then and ever after: nothing more is
  /// written); the failure shows at a later Add than the event whose batch failed, and at Close.
  void Add(const TrajectoryEvent& event);
  /// Writes everything added and closes the file (also after a write error, which it throws again).
  /// @throws std::runtime_error naming the file.
  void Close();
  int64_t events() const { return events_; }  ///< events added
  const std::string& path() const { return path_; }
  /// Time the caller spent in Add and Close [s] (the writer thread's own work not counted).
  double seconds() const { return seconds_; }

 private:
  static constexpr size_t kBatchEvents = 8192;
  static constexpr size_t kBatchPoints = size_t{1} << 16;
  static constexpr size_t kMaxQueued = 4;  // batches waiting for the writer thread, at most
  void Submit();
  void Work();
  void Stop();
  [[noreturn]] void ThrowFailed();
  std::string path_;
  std::FILE* f_ = nullptr;
  int64_t events_ = 0;
  double seconds_ = 0.0;
  EventLog pending_{kBatchPoints};  // the caller's batch
  std::mutex mu_;                   // guards queue_, free_, closing_, failed_
  std::condition_variable cv_;
  std::deque<EventLog> queue_;      // batches for the writer thread, in order
  std::vector<EventLog> free_;      // written batches, cleared, for reuse
  bool closing_ = false;
  std::string failed_;              // the first write error; nothing is written after it
  std::atomic<bool> failed_flag_{false};
  std::thread worker_;
};

/// One trajectory.jsonl line (without the newline).
std::string TrajectoryEventJson(const TrajectoryEvent& event);

/// Writes `events` as trajectory.jsonl to `path`. @throws std::runtime_error naming the file.
void WriteTrajectory(const std::string& path, const std::vector<TrajectoryEvent>& events);

/// Reads a trajectory.jsonl back (the events compare equal, bit for bit, to the written ones).
/// @throws std::runtime_error "FILE:LINE: what is wrong" for a missing, truncated or corrupt file.
std::vector<TrajectoryEvent> ReadTrajectory(const std::string& path);
/// The same, held compactly (a replay's copy of a long run). @throws as ReadTrajectory.
EventLog ReadEventLog(const std::string& path);

}  // namespace shapeprobe::sim
