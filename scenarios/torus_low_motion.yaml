# The torus of torus.yaml probed with the low-motion strategy of issue 9: refine the nearest bad ball, plan
# over every known free segment, answer an edge from the nearest point of its line, reuse earlier rays, and
# set aside edges whose ray would start more than 0.625 epsilon away until the device comes near. Displacement
# per sample and epsilon ~7 (the paper's strategy, torus.yaml: ~120 at this epsilon), ~20 rays per sample.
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
strategy:
  order: nearest_within_factor
  planner: shortest_known_free
  cast_from: line
  reuse_lines: true
  ray_cost: 0.75
  defer_beyond: 0.625
