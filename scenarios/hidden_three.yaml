# Three spheres; with seed 1 the first probe starts at 2.4 * (0.4458, 0.5148, -0.7322) and looks at the
# first interior point (the origin) straight through the 'blocker' sphere: the persistent facet lands on
# the blocker, and Section 6 has to find the hidden sphere afterwards.
seed: 1
world:
  type: analytic
  shape:
    union:
      - expr: "x^2+y^2+z^2-0.35^2"
      - expr: "(x-0.5795)^2+(y-0.6692)^2+(z+0.9519)^2-0.35^2"
      - expr: "(x+1.2)^2+(y-0.2)^2+(z-0.4)^2-0.35^2"
  reach: 0.3                  # half the smallest gap (0.6)
omega: {ball: {center: [0, 0, 0], radius: 2.4}}
interior_points:
  - {name: hidden, point: [0, 0, 0]}
  - {name: blocker, point: [0.5795, 0.6692, -0.9519]}
  - {name: third, point: [-1.2, 0.2, 0.4]}
epsilon: 0.12
epsilon_s: 0.3
