#include "apps/progress_reporter.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace shapeprobe::apps {

ProgressReporter::ProgressReporter(std::FILE* out, bool live, double epsilon, const Budgets& budgets, bool estimate)
    : out_(out),
      live_(live),
      epsilon_(epsilon),
      budgets_(budgets),
      estimate_(estimate),
      start_(std::chrono::steady_clock::now()) {}

// The share of the run done, estimated: N epsilon^2 / A is 0.66-0.72 at the end on every reference shape
// (bench/README.md), so N / N_final ~ N epsilon^2 / (0.68 A), A the area of Del^v so far; and refining at a
// largest radius r covers S with about A / r^2 samples, so N / N_final ~ (epsilon / r)^2, r the largest ball
// refined lately; the larger of the two, or the share of a budget used, if larger. Never 100 %
// before the end (set-aside sides and the final closure may still hold work when no bad ball is known: the
// old rule, 100 % whenever none was, showed ~100 % from the 284th of the mug's 3844 samples on), and never
// lower than shown before.
double ProgressReporter::Fraction(const ProbeProgress& p, double elapsed) {
  if (p.component_run != run_) {
    run_ = p.component_run;
    fraction_ = 0.0;
  }
  double f = 0.0;
  if (!estimate_) {
    // only the budgets' shares below
  } else if (p.largest_bad_radius > 0.0) {
    const double q = epsilon_ / std::max(p.largest_bad_radius, epsilon_);
    f = q * q;
  }
  // Once Del^v has an area A: N / N_final with N_final ~ kFinalDensity A / epsilon^2 (the orders that refine
  // locally first, line casts, keep refining a few large balls to the end: the radius alone said 20 % at 84 %).
  // The first run only: a later one's samples and area hold the earlier components' too.
  if (estimate_ && p.area > 0.0 && p.component_run == 0) f = std::max(f, static_cast<double>(p.samples) * epsilon_ * epsilon_ / (kFinalDensity * p.area));
  auto use = [&](double used, double limit) {
    if (limit > 0.0) f = std::max(f, used / limit);
  };
  use(static_cast<double>(p.samples), static_cast<double>(budgets_.max_samples));
  use(static_cast<double>(p.probes), static_cast<double>(budgets_.max_probes));
  use(p.displacement, budgets_.max_displacement);
  use(elapsed, budgets_.max_wall_time_s);
  fraction_ = std::clamp(std::max(fraction_, f), 0.0, kMaxFraction);
  return fraction_;
}

void ProgressReporter::Update(const ProbeProgress& p) {
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double fraction = Fraction(p, elapsed);
  if (elapsed - last_print_ < (live_ ? kBarPeriod : kLinePeriod)) return;
  last_print_ = elapsed;
  const int percent = static_cast<int>(std::floor(100.0 * fraction));
  const bool share = estimate_ || budgets_.max_samples > 0 || budgets_.max_probes > 0 ||
                     budgets_.max_displacement > 0.0 || budgets_.max_wall_time_s > 0.0;
  char head[64];
  if (live_) {
    constexpr int kWidth = 24;
    const int filled = static_cast<int>(std::round(kWidth * fraction));
    const std::string bar = std::string(filled, '#') + std::string(kWidth - filled, '.');
    if (share) std::snprintf(head, sizeof head, "[%s] %3d%%  ", bar.c_str(), percent);
    else head[0] = '\0';
    std::fprintf(out_, "\r%srun %d  samples %lld  probes %lld  bad %lld  r_max %.3g m  disp %.3g m  %.1f s\033[K",
                 head, p.component_run + 1, static_cast<long long>(p.samples), static_cast<long long>(p.probes),
                 static_cast<long long>(p.bad_balls), p.largest_bad_radius, p.displacement, elapsed);
    drawn_ = true;
  } else {
    if (share) std::snprintf(head, sizeof head, "~%3d%%  ", percent);
    else head[0] = '\0';
    std::fprintf(out_,
                 "shapeprobe: %6.1f s  %srun %d  samples %lld  probes %lld  bad balls %lld  largest %.3g m  "
                 "displacement %.3g m\n",
                 elapsed, head, p.component_run + 1, static_cast<long long>(p.samples),
                 static_cast<long long>(p.probes), static_cast<long long>(p.bad_balls), p.largest_bad_radius,
                 p.displacement);
  }
  std::fflush(out_);
}

void ProgressReporter::Finish() {
  if (live_ && drawn_) {
    std::fprintf(out_, "\r\033[K");
    std::fflush(out_);
  }
  drawn_ = false;
}

}  // namespace shapeprobe::apps
