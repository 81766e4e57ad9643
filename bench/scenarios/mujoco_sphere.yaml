# CI suite (bench/ci_suite.yaml): the unit sphere as a MuJoCo primitive, probed by the gantry (kinematic).
world:
  type: mujoco
  shape: {expr: "x^2+y^2+z^2-1"}   # ground truth for the hit checks
  reach: 1.0
  mujoco:
    mode: kinematic
    objects:
      - {name: ball, type: sphere, size: [1.0]}
omega: {ball: {center: [0, 0, 0], radius: 1.5}}
interior_points: [{name: ball, point: [0, 0, 0]}]
epsilon: 0.3
epsilon_s: 1.0
device: {head_radius: 0.001}
