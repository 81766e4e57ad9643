# The suite CI checks on every submission (tests/CMakeLists.txt: bench_check_ci_suite) against
# bench/baseline.json. Every reference shape at a coarse epsilon where it converges, the paper's strategy as
# the reference and nearest + shortest (and with line casts, issue 9) beside it, and the MuJoCo gantry
# (kinematic) on two primitives, the second also with the local strategies for a head (vertex and line
# casts); each entry runs in seconds, the whole suite in ~20 s on one core.
# Two MuJoCo primitives live in bench/scenarios/; the tessellated torus of scenarios/mujoco_torus.yaml (a
# non-convex mesh collided through 420 convex pieces) runs as shipped (line casts) and with vertex casts,
# ~2-3 s each since its tessellation is the same on every run and its poses lie up to 16 head radii apart.
# Rebaseline (from the repository root) after an intended change of costs:
#   build/apps/shapeprobe bench bench/ci_suite.yaml --update-baseline bench/baseline.json
name: ci
entries:
  - {name: sphere_0.2, scenario: ../scenarios/sphere.yaml, overrides: [epsilon=0.2]}
  - name: sphere_0.2_nearest_shortest
    scenario: ../scenarios/sphere.yaml
    overrides: [epsilon=0.2]
    strategy: {order: nearest_within_factor, planner: shortest_known_free}
  - {name: ellipsoid_0.15, scenario: ../scenarios/ellipsoid.yaml, overrides: [epsilon=0.15]}
  - {name: torus_0.2, scenario: ../scenarios/torus.yaml, overrides: [epsilon=0.2]}
  - {name: torus_0.15, scenario: ../scenarios/torus.yaml, overrides: [epsilon=0.15]}
  - name: torus_0.15_nearest_shortest
    scenario: ../scenarios/torus.yaml
    overrides: [epsilon=0.15]
    strategy: {order: nearest_within_factor, planner: shortest_known_free}
  - name: ellipsoid_0.15_nearest_shortest
    scenario: ../scenarios/ellipsoid.yaml
    overrides: [epsilon=0.15]
    strategy: {order: nearest_within_factor, planner: shortest_known_free}
  - {name: torus_0.1, scenario: ../scenarios/torus.yaml, overrides: [epsilon=0.1]}
  - name: torus_0.1_nearest_shortest
    scenario: ../scenarios/torus.yaml
    overrides: [epsilon=0.1]
    strategy: {order: nearest_within_factor, planner: shortest_known_free}
  - name: torus_0.15_nearest
    scenario: ../scenarios/torus.yaml
    overrides: [epsilon=0.15]
    strategy: {order: nearest_within_factor}
  - name: torus_0.15_shortest
    scenario: ../scenarios/torus.yaml
    overrides: [epsilon=0.15]
    strategy: {planner: shortest_known_free}
  - {name: two_spheres_0.2, scenario: ../scenarios/two_spheres.yaml, overrides: [epsilon=0.2]}
  - {name: genus2_0.2, scenario: ../scenarios/genus2.yaml, overrides: [epsilon=0.2]}
  - name: genus2_0.2_nearest_shortest
    scenario: ../scenarios/genus2.yaml
    overrides: [epsilon=0.2]
    strategy: {order: nearest_within_factor, planner: shortest_known_free}
  - name: torus_0.15_nearest_shortest_line
    scenario: ../scenarios/torus.yaml
    overrides: [epsilon=0.15]
    strategy: {order: nearest_within_factor, planner: shortest_known_free, cast_from: line}
  - name: ellipsoid_0.15_nearest_shortest_line
    scenario: ../scenarios/ellipsoid.yaml
    overrides: [epsilon=0.15]
    strategy: {order: nearest_within_factor, planner: shortest_known_free, cast_from: line}
  - name: genus2_0.2_nearest_shortest_line
    scenario: ../scenarios/genus2.yaml
    overrides: [epsilon=0.2]
    strategy: {order: nearest_within_factor, planner: shortest_known_free, cast_from: line}
  - name: torus_0.15_paper_reuse
    scenario: ../scenarios/torus.yaml
    overrides: [epsilon=0.15]
    strategy: {reuse_lines: true}
  - name: torus_0.15_nearest_shortest_line_reuse
    scenario: ../scenarios/torus.yaml
    overrides: [epsilon=0.15]
    strategy: {order: nearest_within_factor, planner: shortest_known_free, cast_from: line, reuse_lines: true}
  - name: genus2_0.2_paper_reuse
    scenario: ../scenarios/genus2.yaml
    overrides: [epsilon=0.2]
    strategy: {reuse_lines: true}
  - name: torus_0.15_nearest_shortest_reuse_defer
    scenario: ../scenarios/torus.yaml
    overrides: [epsilon=0.15]
    strategy: {order: nearest_within_factor, planner: shortest_known_free, reuse_lines: true, defer_beyond: 1}
  - name: torus_0.15_nearest_shortest_line_reuse_defer
    scenario: ../scenarios/torus.yaml
    overrides: [epsilon=0.15]
    strategy: {order: nearest_within_factor, planner: shortest_known_free, cast_from: line, reuse_lines: true, ray_cost: 0.75, defer_beyond: 0.625}
  - name: genus2_0.2_nearest_shortest_line_reuse_defer
    scenario: ../scenarios/genus2.yaml
    overrides: [epsilon=0.2]
    strategy: {order: nearest_within_factor, planner: shortest_known_free, cast_from: line, reuse_lines: true, ray_cost: 0.75, defer_beyond: 0.625}
  - name: sphere_0.1_nearest_shortest_line_reuse_defer
    scenario: ../scenarios/sphere.yaml
    overrides: [epsilon=0.1]
    strategy: {order: nearest_within_factor, planner: shortest_known_free, cast_from: line, reuse_lines: true, ray_cost: 0.75, defer_beyond: 0.625}
  - {name: tanglecube_0.2, scenario: ../scenarios/tanglecube.yaml, overrides: [epsilon=0.2]}
  - name: tanglecube_0.2_nearest_shortest
    scenario: ../scenarios/tanglecube.yaml
    overrides: [epsilon=0.2]
    strategy: {order: nearest_within_factor, planner: shortest_known_free}
  - {name: chair_0.35, scenario: ../scenarios/chair.yaml, overrides: [epsilon=0.35]}
  - name: chair_0.35_nearest_shortest
    scenario: ../scenarios/chair.yaml
    overrides: [epsilon=0.35]
    strategy: {order: nearest_within_factor, planner: shortest_known_free}
  - {name: hidden_three, scenario: ../scenarios/hidden_three.yaml}
  - {name: narrow_gap, scenario: ../scenarios/narrow_gap.yaml}
  - {name: sphere_and_torus, scenario: ../scenarios/sphere_and_torus.yaml}
  - {name: blobby_0.1, scenario: ../scenarios/blobby.yaml, overrides: [epsilon=0.1]}
  - {name: mujoco_sphere, scenario: scenarios/mujoco_sphere.yaml}
  - {name: mujoco_ellipsoid, scenario: scenarios/mujoco_ellipsoid.yaml}
  - {name: mujoco_torus, scenario: ../scenarios/mujoco_torus.yaml}
  # Issue 9: nearest-first visits of an insertion's new vertices, and the local strategy with a head.
  - name: torus_0.15_nearest_shortest_reuse_visits
    scenario: ../scenarios/torus.yaml
    overrides: [epsilon=0.15]
    strategy: {order: nearest_within_factor, planner: shortest_known_free, reuse_lines: true, update_order: nearest}
  - name: mujoco_ellipsoid_nearest_shortest_reuse_defer_visits
    scenario: scenarios/mujoco_ellipsoid.yaml
    strategy: {order: nearest_within_factor, planner: shortest_known_free, reuse_lines: true, defer_beyond: 1, update_order: nearest}
  # Line casts with a head: lazy motion, guarded hops onto the edges' lines (scenarios/mujoco_torus.yaml runs
  # them as shipped; its vertex casts, as shipped before, beside it).
  - name: mujoco_ellipsoid_nearest_shortest_line_reuse_defer
    scenario: scenarios/mujoco_ellipsoid.yaml
    strategy: {order: nearest_within_factor, planner: shortest_known_free, cast_from: line, reuse_lines: true, ray_cost: 0.75, defer_beyond: 0.625}
  - name: mujoco_torus_nearest_shortest_reuse_defer_visits
    scenario: ../scenarios/mujoco_torus.yaml
    strategy: {cast_from: vertex, ray_cost: 3, defer_beyond: 1, update_order: nearest}
