# The unit sphere (shared/DESIGN.md, reference shapes). A degenerate input: all samples are cospherical.
seed: 1
world:
  type: analytic
  shape:
    expr: "x^2+y^2+z^2-1"
  reach: 1.0                  # exact: the radius
omega: {ball: {center: [0, 0, 0], radius: 1.5}}
interior_points: [{name: sphere, point: [0, 0, 0]}]
epsilon: 0.1
epsilon_s: 1.0
