# The mug of Debian's libmujoco-samples (/usr/share/mujoco/model/mug/mug.obj, 24544 triangles, scaled to
# metres as in its mug.xml): a cup with a handle, 12.3 x 7.2 x 8.9 cm, its axis along y. Welded at 1e-6 m the
# mesh is closed, one component, genus 1 (the handle). Walls are 5.6 mm thick, the bottom 4 mm, the handle
# 7 mm: epsilon_s is half the thinnest of them. The interior point is in the middle of the wall at -x.
seed: 1
world:
  type: mujoco
  mujoco:
    mode: kinematic
    objects:
      - {name: mug, type: mesh, file: /usr/share/mujoco/model/mug/mug.obj, scale: 0.01}
omega: {ball: {center: [0.0169, 0.036, 0.0], radius: 0.1}}
interior_points: [{name: mug, point: [-0.0419, 0.036, 0.0]}]
# Measured (1 mm head), line casts (the head enters no vertex; its guard certifies its hops; issue 9):
# epsilon 0.003 converges, closed, genus 1, 3844 samples, 0 contacts, 223 m of motion, 18.7 rays per sample,
# two-sided Hausdorff distance to the mug's mesh 1.90 mm (`shapeprobe compare RUN --mesh .../mug.obj --scale
# 0.01`), 134 s (before sides answered from their other end left the pool at once and a head's normal
# estimate read only the near surface: 3860 samples, 280 m, 20.8 rays per sample, 1.77 mm; 122 s, 248 m and
# 37.6 rays per sample with a ray certifying each hop).
# With vertex casts (nearest + shortest, as shipped before): 4148 samples, 475 s, 1.63 mm; under a budget of
# 600 samples 1303 m and 93 s beside 27.1 m and 13.9 s (539 of its 600 samples were inserted where the head
# could not enter a vertex, none with line casts). With vertex casts 0.004 left two triangular holes
# (invalid_input); now it converges closed, genus 1 (2116 samples, 80 s, 2.75 mm). 0.01 is too coarse for the
# 5.6 mm walls: 12 manifold rounds (1099 of its 1474 samples) close the mesh, but with genus 0 (the handle lost).
epsilon: 0.003
epsilon_s: 0.002
device: {head_radius: 0.001}
strategy: {order: nearest_within_factor, planner: shortest_known_free, cast_from: line, reuse_lines: true, ray_cost: 0.75, defer_beyond: 0.625}
