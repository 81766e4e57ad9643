// Progress of a run on stderr: a live one-line bar (redrawn with \r) on a terminal, plain lines every
// kLinePeriod seconds otherwise (logs, CI). The bar's fraction is the larger of the refinement progress,
// log(r0 / r) / log(r0 / epsilon) with r the largest bad ball radius and r0 the largest seen in the current
// run of the algorithm, and the most used budget.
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
  ProgressReporter(std::FILE* out, bool live, double epsilon, const Budgets& budgets);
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
  std::chrono::steady_clock::time_point start_;
  double last_print_ = -1e9;  // [s] since start_
  int run_ = -1;
  double r0_ = 0.0;
  double fraction_ = 0.0;
  bool drawn_ = false;
};

}  // namespace shapeprobe::apps
