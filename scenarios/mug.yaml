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
# Measured (1 mm head): epsilon 0.003 converges, closed, genus 1, 4148 samples, 0 contacts, 475 s, two-sided
# Hausdorff distance to the mug's mesh 1.63 mm (4136 samples, 603 s, 1.57 mm with the clearance range at 4 head
# radii); 0.004 leaves two triangular holes (invalid_input); 0.01 is
# too coarse for the 5.6 mm walls (holes and non-manifold edges).
epsilon: 0.003
epsilon_s: 0.002
device: {head_radius: 0.001}
strategy: {order: nearest_within_factor, planner: shortest_known_free}
