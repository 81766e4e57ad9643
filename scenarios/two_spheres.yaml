# Two disjoint spheres of radius 0.5 centred at (+-0.8, 0, 0): two components, one interior point each
# (Section 6 of the paper). f < 0 exactly where one factor is negative, i.e. inside one of the balls.
seed: 1
world:
  type: analytic
  shape:
    expr: "((x-0.8)^2+y^2+z^2-0.25)*((x+0.8)^2+y^2+z^2-0.25)"
  reach: 0.3                  # exact: half the gap of 0.6 between the spheres
omega: {box: {min: [-1.8, -1.0, -1.0], max: [1.8, 1.0, 1.0]}}
interior_points:
  - {name: right, point: [0.8, 0, 0]}
  - {name: left, point: [-0.8, 0, 0]}
epsilon: 0.1
epsilon_s: 0.3
