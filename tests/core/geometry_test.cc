// Omega's line clipping (core/geometry.h), which places every root's ray on Omega's boundary.
#include "core/geometry.h"

#include <gtest/gtest.h>

#include <cmath>

namespace shapeprobe {
namespace {

// The line o + t d meets the ball in [t_in, t_out]; both points lie on its boundary to ~1e-15 of the
// ball's size, even for an origin 1.4e4 m away (a nearly degenerate facet's circumcentre): b^2 - a c
// cancelled there and put the entry point 1.5e-8 m off the boundary.
TEST(OmegaClipLine, RootsLieOnTheBoundaryForAFarOrigin) {
  Omega omega;
  omega.kind = Omega::Kind::kBall;
  omega.center = Vec3(0.1, -0.2, 0.3);
  omega.radius = 2.0;
  for (double far : {3.0, 1e2, 1.4e4, 1e6}) {
    const Vec3 d = Vec3(0.3, -0.7, 0.648).normalized();
    const Vec3 o = omega.center - far * d + Vec3(0.4, 0.1, 0.2).cross(d);  // passes 0.46 m from the centre
    double t_in = 0.0, t_out = 0.0;
    ASSERT_TRUE(omega.ClipLine(o, d, &t_in, &t_out)) << far;
    for (double t : {t_in, t_out}) {
      const double off = std::abs((o + t * d - omega.center).norm() - omega.radius);
      EXPECT_LT(off, 1e-12 + 1e-15 * far) << "origin " << far << " m away";
    }
    EXPECT_LT(t_in, t_out);
  }
  // A line that misses the ball, and one that grazes it from far away.
  double t_in = 0.0, t_out = 0.0;
  EXPECT_FALSE(omega.ClipLine(omega.center + Vec3(0, 0, 3), Vec3(1, 0, 0), &t_in, &t_out));
  EXPECT_FALSE(omega.ClipLine(omega.center + Vec3(-1.4e4, 0, 2.0 + 1e-9), Vec3(1, 0, 0), &t_in, &t_out));
}

}  // namespace
}  // namespace shapeprobe
