# The reference two spheres (radius 0.5, centres (+-0.8, 0, 0)) as two MuJoCo sphere primitives: MuJoCo's
# rays are exact on them (~1e-13), so the run matches the analytic world on scenarios/two_spheres.yaml.
seed: 1
world:
  type: mujoco
  shape:                        # ground truth for the hit checks
    expr: "((x-0.8)^2+y^2+z^2-0.25)*((x+0.8)^2+y^2+z^2-0.25)"
  reach: 0.3
  mujoco:
    mode: kinematic
    objects:
      - {name: right, type: sphere, size: [0.5], pos: [0.8, 0, 0]}
      - {name: left, type: sphere, size: [0.5], pos: [-0.8, 0, 0]}
omega: {box: {min: [-1.8, -1.0, -1.0], max: [1.8, 1.0, 1.0]}}
interior_points:
  - {name: right, point: [0.8, 0, 0]}
  - {name: left, point: [-0.8, 0, 0]}
epsilon: 0.1
epsilon_s: 0.3
device: {head_radius: 0.001}
