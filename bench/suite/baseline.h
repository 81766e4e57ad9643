// The committed baseline of a suite's costs and the check against it (issue 8).
//
// File format (JSON, written by WriteBaseline, read strictly by ReadBaseline):
//
//   {"format": "shapeprobe-bench-baseline/1",
//    "command": "build/apps/shapeprobe bench bench/ci_suite.yaml --update-baseline bench/baseline.json",
//    "suite": "bench/ci_suite.yaml",
//    "tolerance": {"counts_relative": 1e-9, "lengths_relative": 1e-6, "lengths_absolute_m": 1e-9,
//                  "times_relative": 1e-6, "times_absolute_s": 1e-9, "why": "..."},
//    "entries": [{"name": "torus_0.2", "scenario": "...", "world": "analytic", "epsilon": 0.2,
//                 "strategy": "paper", "status": "converged",
//                 "costs": {"samples": 250, "facets": 496, "probes": 3100, "probe_requests": 5000,
//                           "displacement.total": 812.5, "displacement.detection": 20.1,
//                           "displacement.positioning": 792.4, "robot_time_s": 3.2},   // robot time if any
//                 "topology": {"genus": [1], "closed": true}}, ...]}
//
// Check rule, per cost: allowed = relative x max(|baseline|, |current|) + absolute (counts: no absolute term).
// current > baseline + allowed is a regression (the check fails), current < baseline - allowed an improvement
// (reported; rebaseline to keep it). A change of status, genus list or closedness, of the entry's epsilon,
// strategy or world, an entry missing on either side, or a cost the baseline has and the run lacks, is a
// regression. Costs are deterministic; the tolerances only absorb floating-point differences between
// compilers and libms (see kDefaultTolerance).
#pragma once

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench/suite/suite.h"

namespace shapeprobe::bench {

inline constexpr const char* kBaselineFormat = "shapeprobe-bench-baseline/1";

struct Tolerance {
  /// Integer costs (samples, facets, probes, probe_requests) [-]. Any change of a count is a change of the
  /// algorithm's decisions, so counts must match: 1e-9 relative is below 1 for every count under 1e9.
  double counts_relative = 1e-9;
  /// Lengths (displacement) [-] and [m]. A length is a sum of up to ~1e5 segment lengths, each exact to a
  /// few ulps (sqrt, and sin/cos/acos of the shell's great circles, which may differ by an ulp between
  /// libms): the accumulated relative error stays below ~1e-10, while any real change of the strategy moves
  /// displacement by far more than 1e-6.
  double lengths_relative = 1e-6;
  double lengths_absolute_m = 1e-9;  ///< [m], so that a zero baseline tolerates rounding noise
  /// The robot's simulated execution time [-] and [s]: an integral over the same paths, same argument.
  double times_relative = 1e-6;
  double times_absolute_s = 1e-9;  ///< [s]
};
inline constexpr Tolerance kDefaultTolerance{};

struct BaselineCost {
  std::string name;  ///< metric name of shared/DESIGN.md ("samples", "displacement.total", ...)
  double value = 0.0;
};

struct BaselineEntry {
  std::string name;
  std::string scenario;
  std::string world;
  double epsilon = 0.0;  ///< [m]
  std::string strategy;
  std::string status;
  std::vector<BaselineCost> costs;  ///< in kind order: counts, lengths, times
  std::vector<int> genus;           ///< sorted
  bool closed = false;
};

struct Baseline {
  std::string command;  ///< the command that regenerates the file
  std::string suite;    ///< the suite it was made from
  Tolerance tolerance;
  std::vector<BaselineEntry> entries;
};

/// A baseline file that cannot be used. what() reads "FILE: KEY.PATH: problem (allowed: ...)", or
/// "FILE:LINE:COL: ..." for JSON syntax errors.
class BaselineError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The checked costs of one entry, in the baseline's order; robot_time_s only when the entry has one.
std::vector<BaselineCost> CheckedCosts(const EntryResult& entry);

/// The `command` of a baseline written now: "from FOLDER: PROGRAM bench SUITE [--set 'KEY=VALUE']...
/// --update-baseline FILE", the program and paths as given, so true from FOLDER, the current one: "the
/// repository root" when it is this source tree's (bench/baseline.json's header), else its absolute path.
std::string BaselineCommand(const std::string& program, const std::string& suite, const std::vector<std::string>& sets,
                            const std::string& baseline_path);

/// Checks that `baseline` was written for the suite file `suite_path` (as given here): the file its `suite`
/// names from the current folder, or, when that is not the same file (the path is the one given where the
/// baseline was written: "bench/ci_suite.yaml" from the repository root), one of the same file name.
/// @throws BaselineError "BASELINE: suite: the baseline is for suite X, not Y (...)" when it was not: every
///         entry would differ, and rebaselining would overwrite another suite's baseline.
void CheckBaselineSuite(const Baseline& baseline, const std::string& baseline_path, const std::string& suite_path);

/// The baseline of `result`, with `command` (how to regenerate it) in its header.
Baseline MakeBaseline(const SuiteResult& result, const std::string& command, const Tolerance& tolerance = {});

/// Writes the baseline as pretty JSON (doubles with 17 significant digits, so they read back bit for bit).
/// @throws std::runtime_error naming the file when it cannot be written.
void WriteBaseline(const std::string& path, const Baseline& baseline);

/// @throws BaselineError naming the file and key (missing file, JSON syntax, unknown or missing keys, wrong
///         types, wrong format tag, duplicate entry names, negative tolerances).
Baseline ReadBaseline(const std::string& path);

struct Difference {
  enum class Kind { kRegression, kImprovement, kNote };
  Kind kind = Kind::kRegression;
  std::string entry;    ///< entry name
  std::string key;      ///< cost name, or "status", "topology.genus", "topology.closed", "entry", ...
  std::string before;   ///< baseline value as text ("-" when absent)
  std::string after;    ///< current value as text ("-" when absent)
  std::string detail;   ///< "+12.5%, tolerance 1e-06 relative", ...
};

struct CheckReport {
  std::string baseline_path;
  std::string command;  ///< from the baseline: how to regenerate it
  size_t entries_checked = 0;
  std::vector<Difference> differences;  ///< grouped by entry in suite order, then baseline-only entries
  /// entry name -> "scenario stem, world, eps E, strategy" for the diff's headings.
  std::map<std::string, std::string> descriptions;
  int regressions() const;
  int improvements() const;
  bool passed() const { return regressions() == 0; }
  /// The readable per-entry diff and a one-line verdict.
  std::string Text() const;
};

/// Compares every entry of `result` with `baseline` (see the rule at the top of this file).
CheckReport CheckAgainstBaseline(const SuiteResult& result, const Baseline& baseline,
                                 const std::string& baseline_path = "baseline");

/// "[g1,g2,...]": the genus list of an output mesh as the table and the check print it.
std::string GenusText(const std::vector<int>& genus);

}  // namespace shapeprobe::bench
