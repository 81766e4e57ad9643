# Two spheres of radius 0.25 whose gap (0.2) is narrower than 4 epsilon (0.24).
seed: 1
world:
  type: analytic
  shape:
    union:
      - expr: "(x-0.35)^2+y^2+z^2-0.25^2"
      - expr: "(x+0.35)^2+y^2+z^2-0.25^2"
  reach: 0.1                  # half the gap
omega: {ball: {center: [0, 0, 0], radius: 1.2}}
interior_points:
  - {name: right, point: [0.35, 0, 0]}
  - {name: left, point: [-0.35, 0, 0]}
epsilon: 0.06
epsilon_s: 0.1
