# Ellipsoid with semi-axes 1, 0.6, 0.4 (shared/DESIGN.md, reference shapes).
seed: 1
world:
  type: analytic
  shape:
    expr: "x^2+(y/0.6)^2+(z/0.4)^2-1"
  reach: 0.16                 # exact: smallest radius of curvature c^2/a = 0.4^2/1, at (+-1, 0, 0)
omega: {ball: {center: [0, 0, 0], radius: 1.5}}
interior_points: [{name: ellipsoid, point: [0, 0, 0]}]
epsilon: 0.05
epsilon_s: 0.16
