// Progress of a run on stderr: a live one-line bar (redrawn with \r) on a terminal, plain lines every
// kLinePeriod seconds otherwise (logs, CI). The bar's fraction is the largest of N epsilon^2 / (0.68 A), A the
// area of Del^v so far, (epsilon / r)^2 with r the largest ball refined lately (both about N / N_final), and
// the most used budget; it never falls and stays below 100 % until the run ends.
#pragma once

#include <chrono>
#include <cstdio>

#include "core/prober.h"

namespace shapeprobe::apps {

class ProgressReporter {
 public:
  static constexpr double kLinePeriod = 2.0;  ///< [s] between plain lines
  static constexpr double kBarPeriod = 0.1;   ///< [s] between redraws of the live bar

  /// @param live true: redraw one line (a terminal); false: print a line now and then.
  /// @param estimate false: no share of the run is shown, unless a budget's (a strategy that sets far edges
  ///        aside refines region after region: neither Del^v's area nor the radii refined tell how much is left).
  ProgressReporter(std::FILE* out, bool live, double epsilon, const Budgets& budgets, bool estimate = true);
  /// Called through ProbeOptions::progress.
  void Update(const ProbeProgress& progress);
  /// Ends the live line (so that what follows starts on a fresh line).
  void Finish();

 private:
  double Fraction(const ProbeProgress& p, double elapsed);

  std::FILE* out_;
  bool live_;
  double epsilon_;
  Budgets budgets_;
  bool estimate_ = true;
  std::chrono::steady_clock::time_point start_;
  double last_print_ = -1e9;  // [s] since start_
  int run_ = -1;
  double fraction_ = 0.0;
  static constexpr double kMaxFraction = 0.99;  // shown until the run ends
  static constexpr double kFinalDensity = 0.68;  // N epsilon^2 / area at the end of a run (0.66-0.72)
  bool drawn_ = false;
};

}  // namespace shapeprobe::apps
