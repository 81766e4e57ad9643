# Tanglecube, genus 5, a classic of the surface-meshing literature (shared/DESIGN.md, reference shapes).
# The object lies within |x|, |y|, |z| <= 2.27.
seed: 1
world:
  type: analytic
  shape:
    expr: "x^4-5*x^2+y^4-5*y^2+z^4-5*z^2+11.8"
  reach: 0                    # unknown: no closed form
omega: {box: {min: [-3, -3, -3], max: [3, 3, 3]}}
interior_points: [{name: tanglecube, point: [1.58, 1.58, 1.58]}]
epsilon: 0.1
# Estimate, not a proof: the smallest radius of curvature, measured numerically, is about 0.21 (at the saddles
# between the tubes); the holes are much wider. The reach is at most 0.21; 0.2 is a plausible lower bound.
epsilon_s: 0.2
