# Two components of different genus (Section 6): the reference torus and a sphere above its hole.
seed: 1
world:
  type: analytic
  shape:
    union:
      - expr: "(x^2+y^2+z^2+R^2-r^2)^2-4*R^2*(x^2+y^2)"
        params: {R: 1.0, r: 0.4}
      - expr: "x^2+y^2+(z-1.3)^2-0.45^2"
  reach: 0.4                  # the tube radius; the gap between the objects is 0.79
omega: {ball: {center: [0, 0, 0.3], radius: 2.2}}
interior_points:
  - {name: torus, point: [1, 0, 0]}
  - {name: sphere, point: [0, 0, 1.3]}
epsilon: 0.15
epsilon_s: 0.4
