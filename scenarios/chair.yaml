# The 'chair' surface, genus 3, a classic of the surface-meshing literature (shared/DESIGN.md, reference
# shapes). About ten units across: the object lies within |x|, |y| <= 4.9 and |z| <= 4.94.
seed: 1
world:
  type: analytic
  shape:
    expr: "x^4-1.2*x^2*y^2+3.6*x^2*z^2-7.5*x^2+y^4+3.6*y^2*z^2-7.5*y^2+0.2*z^4-7.5*z^2+64.0625-16*z*y^2+16*x^2*z"
  reach: 0                    # unknown: no closed form
omega: {box: {min: [-5.6, -5.6, -5.6], max: [5.6, 5.6, 5.6]}}
interior_points: [{name: chair, point: [3.515625, 0, -2.484375]}]
epsilon: 0.25
# Estimate, not a proof: the smallest radius of curvature is about 0.069, at the sharp rim (0, 0, -4.934)
# (f_yy / |grad f| there is 318 / 22.1); the reach is at most that. 0.06 stays below it.
epsilon_s: 0.06
