# The reference torus (axis z, tube radius = 0.4 R) at gantry scale, R = 0.1 m, as a triangle mesh in the
# MuJoCo gantry: tessellated from the analytic shape by the CGAL surface mesher, collided through convex
# pieces (a head in the hole is free), probed by a 1 mm head.
seed: 1
world:
  type: mujoco
  shape:                        # ground truth for the hit checks (the tessellation lies within its chord error)
    expr: "(x^2+y^2+z^2+R^2-r^2)^2-4*R^2*(x^2+y^2)"
    params: {R: 0.1, r: 0.04}
  reach: 0.04
  mujoco:
    mode: kinematic
    objects:
      - name: torus
        type: tessellate
        shape:
          expr: "(x^2+y^2+z^2+R^2-r^2)^2-4*R^2*(x^2+y^2)"
          params: {R: 0.1, r: 0.04}
        resolution: 0.005       # [m] chord error resolution^2 / (2 r) = 0.3 mm
omega: {ball: {center: [0, 0, 0], radius: 0.2}}
interior_points: [{name: torus, point: [0.1, 0, 0]}]
epsilon: 0.015
epsilon_s: 0.04
device: {head_radius: 0.001}
# Line casts with a head (issue 9): the head enters no vertex and answers every edge along its line from
# points it reaches by hops its guard certifies; 7.53 displacement per sample and epsilon at 11.1 rays per
# sample (vertex casts, nearest-first visits and roots' far edges set aside: 30.6 at 13.5; the paper's
# strategy: 81.6 at 16.6).
strategy: {order: nearest_within_factor, planner: shortest_known_free, cast_from: line, reuse_lines: true, ray_cost: 0.75, defer_beyond: 0.625}
