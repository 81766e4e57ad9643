#include "apps/progress_reporter.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace shapeprobe::apps {

ProgressReporter::ProgressReporter(std::FILE* out, bool live, double epsilon, const Budgets& budgets)
    : out_(out), live_(live), epsilon_(epsilon), budgets_(budgets), start_(std::chrono::steady_clock::now()) {}

double ProgressReporter::Fraction(const ProbeProgress& p, double elapsed) {
  if (p.component_run != run_) {
    run_ = p.component_run;
    r0_ = 0.0;
    fraction_ = 0.0;
  }
  double f = 0.0;
  r0_ = std::max(r0_, p.largest_bad_radius);
  if (p.bad_balls == 0 && p.samples > 0) {
    f = 1.0;
  } else if (r0_ > epsilon_ && p.largest_bad_radius > 0.0) {
    f = std::log(r0_ / std::max(p.largest_bad_radius, epsilon_)) / std::log(r0_ / epsilon_);
  }
  auto use = [&](double used, double limit) {
    if (limit > 0.0) f = std::max(f, used / limit);
  };
  use(static_cast<double>(p.samples), static_cast<double>(budgets_.max_samples));
  use(static_cast<double>(p.probes), static_cast<double>(budgets_.max_probes));
  use(p.displacement, budgets_.max_displacement);
  use(elapsed, budgets_.max_wall_time_s);
  fraction_ = std::clamp(std::max(fraction_, f), 0.0, 1.0);
  return fraction_;
}

void ProgressReporter::Update(const ProbeProgress& p) {
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double fraction = Fraction(p, elapsed);
  if (elapsed - last_print_ < (live_ ? kBarPeriod : kLinePeriod)) return;
  last_print_ = elapsed;
  const int percent = static_cast<int>(std::floor(100.0 * fraction));
  if (live_) {
    constexpr int kWidth = 24;
    const int filled = static_cast<int>(std::round(kWidth * fraction));
    const std::string bar = std::string(filled, '#') + std::string(kWidth - filled, '.');
    std::fprintf(out_,
                 "\r[%s] %3d%%  run %d  samples %lld  probes %lld  bad %lld  r_max %.3g m  disp %.3g m  %.1f s\033[K",
                 bar.c_str(), percent, p.component_run + 1, static_cast<long long>(p.samples),
                 static_cast<long long>(p.probes), static_cast<long long>(p.bad_balls), p.largest_bad_radius,
                 p.displacement, elapsed);
    drawn_ = true;
  } else {
    std::fprintf(out_,
                 "shapeprobe: %6.1f s  ~%3d%%  run %d  samples %lld  probes %lld  bad balls %lld  largest %.3g m  "
                 "displacement %.3g m\n",
                 elapsed, percent, p.component_run + 1, static_cast<long long>(p.samples),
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
