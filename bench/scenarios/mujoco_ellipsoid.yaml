# CI suite (bench/ci_suite.yaml): the reference ellipsoid as a MuJoCo primitive, probed by the gantry.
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
epsilon: 0.15
epsilon_s: 0.16
device: {head_radius: 0.001}
