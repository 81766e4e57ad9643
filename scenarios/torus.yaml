# Torus R = 1, r = 0.4 around the z axis (shared/DESIGN.md, reference shapes).
seed: 1
world:
  type: analytic
  shape:
    expr: "(x^2+y^2+z^2+R^2-r^2)^2-4*R^2*(x^2+y^2)"
    params: {R: 1.0, r: 0.4}
  reach: 0.4                  # exact: the tube radius r
omega: {ball: {center: [0, 0, 0], radius: 2.0}}
interior_points: [{name: torus, point: [1, 0, 0]}]
epsilon: 0.1
epsilon_s: 0.4
