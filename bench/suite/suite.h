// Benchmark suites (issue 8): a YAML list of scenario runs whose costs are tabulated, plotted and regressed
// against a committed baseline (bench/suite/baseline.h) on every CI submission.
//
// A suite file:
//
//   name: ci                                   # optional, default: the file's stem
//   entries:
//     - name: torus_0.2                        # required, unique: the key of the entry in the baseline
//       scenario: ../scenarios/torus.yaml      # required, relative to the suite file's folder
//       overrides: [epsilon=0.2]               # optional: `--set key.path=value` items, applied in order
//       strategy: {order: nearest_within_factor, planner: shortest_known_free}   # optional
//
// `strategy` takes the keys of the scenario's `strategy` map (order, planner, order_factor, cast_from, reuse_lines, ray_cost, defer_beyond) and becomes the
// overrides strategy.KEY=VALUE after the entry's own; the scenario loader validates them like the file.
// Costs are deterministic (the core and the analytic world use no clock and no randomness beyond the seed),
// so a suite run reproduces its costs bit for bit on one machine and build.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/prober.h"
#include "sim/scenario.h"

namespace shapeprobe::bench {

/// One run of a suite.
struct SuiteEntry {
  std::string name;       ///< unique within the suite; letters, digits, `_`, `-`, `.`
  std::string scenario;   ///< the scenario file, resolved against the suite file's folder
  std::vector<std::string> overrides;  ///< "key.path=value", the entry's `overrides` then its `strategy`
  std::string where;      ///< "FILE:LINE:COL" of the entry, for messages
};

struct Suite {
  std::string path;  ///< the suite file as given
  std::string name;  ///< `name:` or the file's stem
  std::vector<SuiteEntry> entries;  ///< file order, at least one
};

/// A suite file that cannot be used. what() reads "FILE:LINE:COL: KEY.PATH: problem (allowed: ...)".
class SuiteError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Reads and validates a suite file (strict: unknown keys, wrong types, duplicate names, missing scenario
/// files are errors). Scenarios themselves are loaded by RunSuite.
/// @throws SuiteError naming the file, line, column and key.
Suite LoadSuite(const std::string& path);

/// The device of a scenario plus, optionally, the device's own metrics after the run ("name" -> value).
struct SuiteDevice {
  std::unique_ptr<ProbeDevice> device;
  std::function<std::map<std::string, double>()> metrics;
};
using DeviceFactory = std::function<SuiteDevice(const sim::Scenario&)>;

/// The device metric that holds the robot's (simulated) execution time [s], when the device has one. The
/// analytic world and the kinematic MuJoCo gantry have none; a dynamic gantry (issue 6) reports it.
inline constexpr const char* kRobotTimeMetric = "mujoco.robot_time_s";

/// Builds the device the way the suite needs it: the analytic world with object_bound = Omega (A2),
/// feature_size = epsilon_s and max_range = device.max_range or 2.5 x the standoff shell's circumradius;
/// the MuJoCo gantry (with its Metrics()) when this library was built with MuJoCo.
/// @throws std::invalid_argument for a MuJoCo world without MuJoCo, and the worlds' own errors.
SuiteDevice MakeSuiteDevice(const sim::Scenario& scenario);

struct SuiteOptions {
  std::vector<std::string> overrides;  ///< `--set` items applied to every entry after its own
  /// Test hook, never set by the command: runs every entry with the paper's strategy (largest first, paper
  /// planner) and twice the scenario's standoff, which lengthens every move along the shell. A check of
  /// such a run against a baseline of the real one must fail on displacement.
  bool test_worsen = false;
  DeviceFactory make_device = MakeSuiteDevice;
  /// Called with one line of progress per entry (before and after); may be empty.
  std::function<void(const std::string&)> log;
  /// Asked before each entry and, during one, from the core's progress reports (at most every 0.2 s, between
  /// two steps); may be empty. Once it returns true the entry running is abandoned, the rest are not run and
  /// RunSuite returns the finished entries, marked partial (`shapeprobe bench` after Ctrl-C).
  std::function<bool()> stop;
};

/// Costs of one entry under the metric names of shared/DESIGN.md, plus what the check compares.
struct EntryResult {
  std::string name;
  std::string scenario;      ///< the scenario path as the suite resolved it
  std::string world;         ///< "analytic" | "mujoco"
  double epsilon = 0.0;      ///< [m]
  std::string strategy;      ///< "paper", "nearest", "shortest" or "nearest_shortest"
  std::string status;        ///< RunStatus name, or "error" when the run threw
  std::string message;       ///< why, when not converged
  Costs costs;
  std::optional<double> robot_time_s;  ///< [s], when the device reports kRobotTimeMetric
  std::vector<int> genus;    ///< per component of the output mesh, sorted ascending
  bool closed = false;       ///< the output mesh is a closed manifold
  double wall_s = 0.0;       ///< the whole entry, device construction included [s]
  std::map<std::string, double> device_metrics;
};

struct SuiteResult {
  std::string suite_path;
  std::string suite_name;
  std::vector<EntryResult> entries;  ///< suite order; when partial, the entries that finished
  size_t suite_entries = 0;          ///< entries in the suite (more than entries.size() when partial)
  bool partial = false;              ///< SuiteOptions::stop ended the suite before its last entry finished
};

/// "paper", "nearest", "shortest", "nearest_shortest", "shortest_line", "nearest_shortest_line": the name of
/// an order + planner + cast origin combination, then "_reuse", "_defer", "_visits" (UpdateOrder::kNearestFirst).
std::string StrategyName(RefineOrder order, Planner planner, CastFrom cast_from, bool reuse_lines = false,
                         bool defer = false, bool nearest_visits = false);

/// Every entry's scenario with the entry's overrides and then options.overrides, its options validated (and
/// options.test_worsen applied): all of a suite's input checked before any run. scenarios[i] is entry i's.
/// @throws SuiteError naming the entry and then the scenario's own error ("ci.yaml:5:5: entries[1]
///         (torus_0.2): ../scenarios/torus.yaml:14:10: epsilon: ...") when a scenario, an override or its
///         options are invalid.
std::vector<sim::Scenario> LoadSuiteScenarios(const Suite& suite, const SuiteOptions& options = {});

/// Runs the entries in order, `scenarios` from LoadSuiteScenarios(suite, options). A run that throws becomes
/// an entry with status "error"; it does not stop the suite (SuiteOptions::stop does).
/// @throws std::invalid_argument when `scenarios` does not have one scenario per entry.
SuiteResult RunSuite(const Suite& suite, const std::vector<sim::Scenario>& scenarios, const SuiteOptions& options = {});

/// LoadSuiteScenarios, then RunSuite: a bad scenario fails before any run (the same SuiteError).
SuiteResult RunSuite(const Suite& suite, const SuiteOptions& options = {});

}  // namespace shapeprobe::bench
