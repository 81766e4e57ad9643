// The run's progress estimate (apps/progress_reporter.h): about N / N_final, never 100 % before the end.
#include "apps/progress_reporter.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

namespace shapeprobe::apps {
namespace {

// The percentage of the first plain line a fresh reporter prints for `p` (epsilon 0.1, no budgets).
int FirstPercent(const ProbeProgress& p, bool estimate = true, const Budgets& budgets = {}) {
  std::FILE* f = std::tmpfile();
  ProgressReporter reporter(f, false, 0.1, budgets, estimate);
  reporter.Update(p);
  std::rewind(f);
  char line[512] = {0};
  const bool read = std::fgets(line, sizeof line, f) != nullptr;
  std::fclose(f);
  if (!read) return -1;
  const std::string s(line);
  const size_t at = s.find('~');
  return at == std::string::npos ? -1 : std::stoi(s.substr(at + 1));
}

TEST(ProgressReporter, EstimatesTheShareOfTheSamplesAndNeverSaysDoneBeforeTheEnd) {
  ProbeProgress p;
  p.samples = 300;
  p.bad_balls = 0;  // none known (set-aside sides may hold them): was read as 100 %
  p.largest_bad_radius = 0.4;
  EXPECT_EQ(FirstPercent(p), 6);  // (0.1 / 0.4)^2
  // With the area of Del^v: N epsilon^2 / (0.68 A); the torus (A 15.8 m^2) at 0.1 ends near 1070 samples.
  p.area = 15.8;
  EXPECT_EQ(FirstPercent(p), 27);  // 300 * 0.01 / (0.68 * 15.8)
  // A later run of the algorithm (Section 6): the samples and area hold the earlier components', so the
  // radius alone (it read 97-99 % through the whole second run of the two spheres).
  p.component_run = 1;
  EXPECT_EQ(FirstPercent(p), 6);
  p.component_run = 0;
  p.samples = 5000;
  EXPECT_EQ(FirstPercent(p), 99);  // past the estimate: 99 % until the run ends
  p.area = 0.0;
  p.largest_bad_radius = 0.05;  // below epsilon: the last balls
  EXPECT_EQ(FirstPercent(p), 99);
  // A strategy that sets far edges aside: no estimate but a budget's share.
  p.largest_bad_radius = 0.4;
  EXPECT_EQ(FirstPercent(p, false), -1);
  Budgets b;
  b.max_samples = 10000;
  EXPECT_EQ(FirstPercent(p, false, b), 50);
}

}  // namespace
}  // namespace shapeprobe::apps
