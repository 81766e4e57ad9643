# The reference ellipsoid (semi-axes 1, 0.6, 0.4) as a MuJoCo ellipsoid primitive: MuJoCo's rays are exact on
# it (~1e-13), so the run gives the analytic world's mesh on scenarios/ellipsoid.yaml at the same epsilon.
seed: 1
world:
  type: mujoco
  shape: {expr: "x^2+(y/0.6)^2+(z/0.4)^2-1"}   # ground truth for the hit checks
  reach: 0.16
  mujoco:
    mode: kinematic
    objects:
      - {name: ellipsoid, type: ellipsoid, size: [1.0, 0.6, 0.4]}
omega: {ball: {center: [0, 0, 0], radius: 1.5}}
interior_points: [{name: ellipsoid, point: [0, 0, 0]}]
epsilon: 0.1
epsilon_s: 0.16
device: {head_radius: 0.001}
