// `shapeprobe run SCENARIO [--out DIR] [--set key.path=value]...`: probes the scenario's world, writes the run
// directory (sim/run_writer.h) and prints a summary. Progress goes to stderr, the rest to stdout.
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <system_error>
#include <unordered_map>
#include <utility>
#include <vector>

#include "apps/cli_common.h"
#include "apps/command_registry.h"
#include "apps/device_factory.h"
#include "apps/exit_codes.h"
#include "apps/progress_reporter.h"
#include "apps/recording_device.h"
#include "core/mesh.h"
#include "core/prober.h"
#include "core/prober_state.h"
#include "sim/huge_pages.h"
#include "sim/run_writer.h"

namespace shapeprobe::apps {
namespace {

namespace fs = std::filesystem;

/// Certification threshold of Section 3.2: the theorems need epsilon < kCertifiedRatio * epsilon_s.
constexpr double kCertifiedRatio = 0.091;

/// Thrown from the progress callback to unwind the core after Ctrl-C.
struct Interrupted : std::runtime_error {
  Interrupted()
      : std::runtime_error(StopSignalText()) {}
};

struct RunArgs {
  ScenarioArgs scenario;
};

// The device's own measurements that a reader checks first: contacts, head clearance, hit disagreement.
void PrintDeviceReport(const std::vector<std::pair<std::string, double>>& report) {
  auto find = [&report](const std::string& name, double* value) {
    for (const auto& [k, v] : report)
      if (k == name) return *value = v, true;
    return false;
  };
  std::string line;
  double v = 0.0;
  for (const char* world : {"mujoco", "analytic"}) {
    const std::string w = world;
    if (find(w + ".contacts", &v)) line += "contacts " + std::to_string(static_cast<long long>(v));
    // MuJoCo measures the head's gap to the objects; the analytic world the laser origin's distance to S.
    if (find(w + ".min_clearance", &v))
      line += std::string(w == "mujoco" ? ", min head gap " : ", min distance of the laser origin to S ") +
              (std::isfinite(v) ? Short(v) + " m" : std::string("not measured"));
    if (find(w + ".guarded_stops", &v) && v > 0) line += ", guarded stops " + std::to_string(static_cast<long long>(v));
    if (find(w + ".max_hit_disagreement", &v)) line += ", max hit disagreement " + Short(v) + " m";
    if (find(w + ".self_occlusions", &v) && v > 0) line += ", self-occluded casts " + std::to_string(static_cast<long long>(v));
    if (!line.empty()) break;
  }
  if (!line.empty()) std::printf("  device         %s\n", line.c_str());
}

// A converged run's samples are an epsilon-sample of every part of S it meshed: a ray's hit farther than
// kStrayHitDistance epsilon from every sample lies on a part the mesh does not hold (an object without an
// interior point: two spheres with one point, 18 hits on the other and "1/1 meshed" without a word).
constexpr double kStrayHitDistance = 2.0;

// The hits with no sample within `radius` [m] (a hash grid of cell `radius` over the samples).
int64_t StrayHits(const std::vector<Vec3>& hits, const std::vector<Vec3>& samples, double radius) {
  if (!(radius > 0.0) || hits.empty()) return 0;
  const auto cell = [radius](const Vec3& p) {
    return std::array<int64_t, 3>{static_cast<int64_t>(std::floor(p.x() / radius)),
                                  static_cast<int64_t>(std::floor(p.y() / radius)),
                                  static_cast<int64_t>(std::floor(p.z() / radius))};
  };
  struct Hash {
    size_t operator()(const std::array<int64_t, 3>& k) const {
      return static_cast<size_t>(k[0] * 73856093 ^ k[1] * 19349663 ^ k[2] * 83492791);
    }
  };
  std::unordered_map<std::array<int64_t, 3>, std::vector<Vec3>, Hash> grid;
  for (const Vec3& p : samples) grid[cell(p)].push_back(p);
  int64_t stray = 0;
  for (const Vec3& h : hits) {
    const std::array<int64_t, 3> c = cell(h);
    bool near = false;
    for (int64_t dx = -1; dx <= 1 && !near; ++dx)
      for (int64_t dy = -1; dy <= 1 && !near; ++dy)
        for (int64_t dz = -1; dz <= 1 && !near; ++dz) {
          const auto it = grid.find({c[0] + dx, c[1] + dy, c[2] + dz});
          if (it == grid.end()) continue;
          for (const Vec3& p : it->second)
            if ((p - h).norm() <= radius) {
              near = true;
              break;
            }
        }
    stray += !near;
  }
  return stray;
}

void PrintSummary(const sim::Scenario& s, const ProbeResult& r, const sim::RunExtras& extras,
                  const MeshTopology& t) {
  const Costs& c = r.costs;
  const std::string status = sim::RunStatusName(r, extras);
  std::printf("\n== %s: %s%s ==\n", s.name.c_str(), status.c_str(), sim::IsPartialRun(r, extras) ? " (partial)" : "");
  const std::string message = extras.error.empty() ? r.message : extras.error;
  if (!message.empty()) std::printf("  message        %s\n", message.c_str());
  if (extras.error.empty() && r.status != RunStatus::kConverged)
    std::printf("  certified      no (the run ended %s; epsilon %s %s 0.091 epsilon_s = %s)\n",
                ToString(r.status), Short(s.probe.epsilon).c_str(),
                s.probe.epsilon < kCertifiedRatio * s.probe.epsilon_s ? "<" : ">=",
                Short(kCertifiedRatio * s.probe.epsilon_s).c_str());
  else if (extras.error.empty())
    std::printf("  certified      %s (epsilon %s %s 0.091 epsilon_s = %s)\n", r.certified ? "yes" : "no",
                Short(s.probe.epsilon).c_str(), s.probe.epsilon < kCertifiedRatio * s.probe.epsilon_s ? "<" : ">=",
                Short(kCertifiedRatio * s.probe.epsilon_s).c_str());
  else if (extras.snapshot)
    std::printf("  certified      no (the run did not finish; the samples and mesh are those so far)\n");
  else
    std::printf("  certified      no (the run did not finish; the samples, rays and motion are the trajectory's "
                "so far, no mesh)\n");
  // Without the prober's state (an internal error) only what the trajectory holds is known: no facets, no
  // requests, no split of the time.
  const bool from_trajectory = !extras.error.empty() && !extras.snapshot;
  std::printf("  samples        %lld\n", static_cast<long long>(c.samples));
  if (!from_trajectory) std::printf("  facets         %lld\n", static_cast<long long>(c.facets));
  if (from_trajectory)
    std::printf("  probes         %lld (%s per sample)\n", static_cast<long long>(c.probes),
                c.samples > 0 ? Short(double(c.probes) / double(c.samples)).c_str() : "-");
  else
    std::printf("  probes         %lld (%s per sample; %lld requests)\n", static_cast<long long>(c.probes),
                c.samples > 0 ? Short(double(c.probes) / double(c.samples)).c_str() : "-",
                static_cast<long long>(c.probe_requests));
  if (c.reused_answers > 0)
    std::printf("  reused         %lld probes answered by earlier rays along the same line (strategy.reuse_lines)\n",
                static_cast<long long>(c.reused_answers));
  if (c.deferred_sides > 0)
    std::printf("  deferred       %lld sides set aside and served later (strategy.defer_beyond), %lld of them answered "
                "from the other end meanwhile%s\n",
                static_cast<long long>(c.deferred_sides), static_cast<long long>(c.answered_while_set_aside),
                c.closure_sides > 0 ? (", " + std::to_string(c.closure_sides) + " found by the closure").c_str() : "");
  if (c.far_searches > 0)
    std::printf("  far searches   %lld with no bad ball known, %lld of them answered from the far cache\n",
                static_cast<long long>(c.far_searches), static_cast<long long>(c.far_cache_answers));
  if (c.manifold_rounds > 0)
    std::printf("  manifold       %lld samples in %lld round%s at the facets that kept the mesh from being a closed "
                "2-manifold (key `manifold`)\n",
                static_cast<long long>(c.manifold_samples), static_cast<long long>(c.manifold_rounds),
                c.manifold_rounds == 1 ? "" : "s");
  if (c.final_edges > 0)
    std::printf("  final edges    %lld (%s per sample; Voronoi edges meeting Omega with an active endpoint, a "
                "lower bound on the probes)\n",
                static_cast<long long>(c.final_edges),
                c.samples > 0 ? Short(double(c.final_edges) / double(c.samples)).c_str() : "-");
  if (c.unanswered_edges > 0)
    std::printf("  unanswered     %lld Voronoi edges beside reached vertices that no ray answered (a facet may be "
                "missing there)\n",
                static_cast<long long>(c.unanswered_edges));
  std::printf("  displacement   %s m (detection %s m, positioning %s m; %s per sample and epsilon)\n",
              Short(c.displacement_total).c_str(), Short(c.displacement_detection).c_str(),
              Short(c.displacement_positioning).c_str(),
              c.samples > 0 ? Short(c.displacement_total / (double(c.samples) * s.probe.epsilon)).c_str() : "-");
  if (!r.components.empty()) {
    int meshed = 0;
    std::string list;
    for (const ComponentReport& cr : r.components) {
      meshed += cr.meshed ? 1 : 0;
      list += (list.empty() ? "" : ", ") + cr.name + (cr.meshed ? " genus " + std::to_string(cr.genus) : " not meshed");
    }
    std::printf("  components     %d/%zu meshed (%s)\n", meshed, r.components.size(), list.c_str());
  }
  if (extras.stray_hits > 0)
    std::printf("  warning        %lld ray hits lie farther than %s m (2 epsilon) from every sample: on a part of S "
                "the mesh does not hold (an object without an interior point?%s)\n",
                static_cast<long long>(extras.stray_hits), Short(2.0 * s.probe.epsilon).c_str(),
                r.certified ? "" : " or, at an uncertified epsilon, samples sparser than that");
  if ((extras.error.empty() || extras.snapshot) && !r.mesh.triangles.empty()) {
    // The output's topology, as measured for metrics.json: a converged run beyond Section 3.2's bound may still
    // join objects at a vertex (two spheres 0.2 apart at epsilon 0.25).
    if (t.closed_manifold())
      std::printf("  mesh           closed 2-manifold%s, %d component%s\n",
                  t.consistently_oriented() ? ", oriented" : ", NOT consistently oriented", t.components,
                  t.components == 1 ? "" : "s");
    else
      std::printf("  mesh           NOT a closed 2-manifold: %d boundary edges, %d non-manifold edges, %d non-manifold "
                  "vertices, %d degenerate faces%s\n",
                  t.boundary_edges, t.nonmanifold_edges, t.nonmanifold_vertices, t.degenerate_faces,
                  !extras.error.empty() || r.status != RunStatus::kConverged ? " (the run did not finish)"
                  : r.certified                                              ? ""
                                                     : " (uncertified epsilon: a smaller one may close it)");
  }
  PrintDeviceReport(extras.device_report);
  if (c.clearance_samples > 0 || c.guarded_stops > 0 || c.line_answers > 0)
    std::printf("  clearance      %lld samples inserted where the head could not pass; %lld moves turned back "
                "by the guard; %lld edges answered along their lines\n",
                static_cast<long long>(c.clearance_samples), static_cast<long long>(c.guarded_stops),
                static_cast<long long>(c.line_answers));
  if (c.shortcuts > 0)
    std::printf("  shortcuts      %lld straight guarded moves instead of the planned way (planner: shortest_known_free)\n",
                static_cast<long long>(c.shortcuts));
  if (from_trajectory)
    std::printf("  time           %s s (heap on %s pages)\n", Short(extras.wall_time_s).c_str(),
                sim::HeapUsesHugePages() ? "huge" : "4 KB");
  else
    std::printf("  time           %s s (core %s s, device %s s, handing the trajectory to its writer %s s; heap on %s "
                "pages)\n",
                Short(extras.wall_time_s).c_str(), Short(c.time_core_s).c_str(), Short(c.time_device_s).c_str(),
                Short(extras.trajectory_s).c_str(), sim::HeapUsesHugePages() ? "huge" : "4 KB");
  std::printf("  output         %s\n", s.output_dir.c_str());
}

int Run(const RunArgs& args) {
  const auto start = std::chrono::steady_clock::now();
  std::optional<sim::Scenario> loaded = LoadForCli(args.scenario);
  if (!loaded) return kExitInvalidInput;
  sim::Scenario& s = *loaded;
  std::printf("shapeprobe: scenario %s (%s), seed %llu, epsilon %s, epsilon_s %s\n", s.name.c_str(), s.path.c_str(),
              static_cast<unsigned long long>(s.probe.seed), Short(s.probe.epsilon).c_str(),
              Short(s.probe.epsilon_s).c_str());
  std::fflush(stdout);

  std::unique_ptr<ProbeDevice> device;
  try {
    s.probe.Validate();
    device = MakeDevice(s);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shapeprobe: invalid scenario: %s\n", e.what());
    return kExitInvalidInput;
  }

  RecordingDevice recorder(*device);
  ProgressReporter progress(stderr, isatty(STDERR_FILENO) != 0, s.probe.epsilon, s.probe.budgets,
                            s.probe.defer_beyond == 0.0);
  ProbeOptions options = s.probe;
  options.progress = [&progress](const ProbeProgress& p) {
    if (StopSignal() != 0) throw Interrupted();
    progress.Update(p);
  };
  options.progress_area_period_s = 2.0;  // the estimate of the samples to come (ProgressReporter)
  // The trajectory goes to disk as the run makes it (a long run's trajectory was most of its memory, held three
  // times over at the end); the samples are kept beside it for the partial outputs of an internal error.
  std::unique_ptr<sim::TrajectoryWriter> writer;
  // What the trajectory written so far holds (the partial outputs of an internal error, which must agree with
  // it for `view` to load them): its samples, rays and motion.
  std::vector<Vec3> logged_samples;
  std::vector<Vec3> hits;  // every ray's hit point (StrayHits)
  Costs logged;
  // Test hook: SHAPEPROBE_FAIL_AFTER_EVENTS=N throws an internal error from inside the core at the N-th
  // trajectory event, the only way to reach the partial outputs of an internal error from outside (Cli tests).
  const char* fail_after = std::getenv("SHAPEPROBE_FAIL_AFTER_EVENTS");
  const int64_t fail_at = fail_after != nullptr ? std::atoll(fail_after) : 0;
  options.trajectory_sink = [&writer, &logged_samples, &hits, &logged, fail_at](const TrajectoryEvent& e) {
    if (fail_at > 0 && writer->events() + 1 == fail_at)
      throw std::runtime_error("fault injected at trajectory event " + std::to_string(fail_at) +
                               " (SHAPEPROBE_FAIL_AFTER_EVENTS)");
    writer->Add(e);
    if (e.kind == TrajectoryEvent::Kind::kSample) logged_samples.push_back(e.origin);
    if (e.kind == TrajectoryEvent::Kind::kProbe) {
      ++logged.probes;
      if (e.result.hit) hits.push_back(e.result.point);
    }
    if (e.kind != TrajectoryEvent::Kind::kMove) return;
    const double length = PathLength(e.path);
    logged.displacement_total += length;
    if (e.motion == TrajectoryEvent::Motion::kDetection) logged.displacement_detection += length;
    else logged.displacement_positioning += length;
  };

  // The prober checks its options first, before the run directory is touched: a rejected run leaves an
  // earlier run's files where they are.
  std::unique_ptr<Prober> prober;
  try {
    prober = std::make_unique<Prober>(recorder, options);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "shapeprobe: invalid input: %s\n", e.what());
    return kExitInvalidInput;
  }
  bool created_dir = false;
  try {
    created_dir = sim::PrepareRunDirectory(s.output_dir);
    writer = std::make_unique<sim::TrajectoryWriter>((fs::path(s.output_dir) / sim::kTrajectoryFile).string());
  } catch (const std::system_error& e) {  // the writer's thread could not start: not the input's fault
    std::fprintf(stderr, "shapeprobe: internal error: %s\n", e.what());
    return kExitInternalError;
  } catch (const std::runtime_error& e) {  // before any probing: the output folder given is unusable
    std::fprintf(stderr, "shapeprobe: invalid input: cannot write the run directory: %s\n", e.what());
    return kExitInvalidInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shapeprobe: internal error: %s\n", e.what());
    return kExitInternalError;
  }

  sim::RunExtras extras;
  extras.mujoco_version = MujocoVersionFor(s);
  ProbeResult result;
  InstallStopHandlers();  // SIGTERM too (e.g. `timeout`): the partial outputs are written as for Ctrl-C
  // The prober outlives an interruption: its state between two steps (where the progress callback throws) is
  // whole, so the partial outputs hold the samples and Del^v so far, not only the trajectory.
  try {
    result = prober->Run();
  } catch (const std::invalid_argument& e) {
    progress.Finish();
    if (recorder.actions() == 0) {  // rejected before any probing: nothing to write, nothing left behind
      const std::string path = writer->path();
      writer.reset();
      std::error_code ec;
      fs::remove(path, ec);
      if (created_dir) fs::remove(s.output_dir, ec);
      std::fprintf(stderr, "shapeprobe: invalid input: %s\n", e.what());
      return kExitInvalidInput;
    }
    extras.error = e.what();
  } catch (const Interrupted& e) {
    extras.error = e.what();
    extras.interrupted = true;
  } catch (const std::exception& e) {
    extras.error = e.what();
  }
  // The handlers stay while the outputs are written: the same signal again within 500 ms is ignored (timeout(1)
  // sends it twice), a later one ends the process at once.
  progress.Finish();
  if (!extras.error.empty()) {
    std::fprintf(stderr, "shapeprobe: %s: %s; writing partial outputs\n",
                 extras.interrupted ? "stopped" : "internal error", extras.error.c_str());
    extras.snapshot = false;
    if (extras.interrupted) {
      try {
        result = prober->Snapshot();
        result.certified = false;  // no theorem speaks of a run stopped halfway
        extras.snapshot = true;
      } catch (const std::exception& e) {
        std::fprintf(stderr, "shapeprobe: the state so far could not be read (%s); writing the trajectory only\n",
                     e.what());
      }
    }
    // After an internal error the prober's state may be half-changed: only the trajectory written so far is
    // certain, and the samples, rays and motion it holds.
    if (!extras.snapshot) {
      result = ProbeResult{};
      result.samples = logged_samples;
      result.costs = logged;
      result.costs.samples = static_cast<int64_t>(logged_samples.size());
    }
  }
  result.trajectory_events = writer->events();
  prober.reset();
  // A write error of the trajectory (a full disk) still leaves the other files and the exit code of a failure.
  try {
    writer->Close();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shapeprobe: %s\n", e.what());
    if (extras.error.empty()) {
      extras.error = e.what();
      extras.snapshot = true;  // the result itself is whole
    }
  }
  extras.trajectory_written = true;
  extras.trajectory_s = writer->seconds();
  extras.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  extras.device_report = recorder.Report();
  if (extras.error.empty() && result.status == RunStatus::kConverged)
    extras.stray_hits = StrayHits(hits, result.samples, kStrayHitDistance * s.probe.epsilon);

  MeshTopology topology;
  try {
    topology = sim::WriteRunDirectory(s.output_dir, s, result, extras);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shapeprobe: cannot write the run directory: %s\n", e.what());
    return kExitInternalError;
  }
  PrintSummary(s, result, extras, topology);
  if (extras.interrupted) return kExitInterrupted;
  if (!extras.error.empty()) return kExitInternalError;
  return ExitCodeFor(result.status);
}

const bool kRegistered = RegisterCommand(
    {"run", "Probe the world of a scenario and write the run directory", 10, [](CLI::App& sub) {
       auto args = std::make_shared<RunArgs>();
       AddScenarioOptions(sub, &args->scenario);
       sub.add_option("--out", args->scenario.out,
                      "Run directory (default: output.dir of the scenario, else runs/<name> in the current folder)")
           ->type_name("DIR")
           ->check([](const std::string& dir) {  // --out "" wrote to runs/<name> without a word
             return dir.empty() ? std::string("an empty folder name (leave --out out for the default)") : std::string();
           });
       return [args] { return Run(*args); };
     }});

}  // namespace
}  // namespace shapeprobe::apps
