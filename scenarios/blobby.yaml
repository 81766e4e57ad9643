# A blobby object: the smooth union (k = 0.15) of four sphere distance functions of different radii.
# A shape made of data only: any number of bumps, blended in YAML, needs no new C++.
seed: 1
world:
  type: analytic
  shape:
    smooth_union:
      k: 0.15
      of:
        - {expr: "sqrt((x-a)^2+(y-b)^2+(z-c)^2)-r", params: {a: 0.0, b: 0.0, c: 0.0, r: 0.6}}
        - {expr: "sqrt((x-a)^2+(y-b)^2+(z-c)^2)-r", params: {a: 0.75, b: 0.0, c: 0.0, r: 0.4}}
        - {expr: "sqrt((x-a)^2+(y-b)^2+(z-c)^2)-r", params: {a: -0.3, b: 0.6, c: 0.2, r: 0.35}}
        - {expr: "sqrt((x-a)^2+(y-b)^2+(z-c)^2)-r", params: {a: -0.2, b: -0.4, c: 0.5, r: 0.3}}
  reach: 0                    # unknown: no closed form
omega: {ball: {center: [0.2, 0.1, 0.1], radius: 1.6}}
interior_points: [{name: blobby, point: [0, 0, 0]}]
epsilon: 0.05
# Estimate, not a proof: the smallest radius of curvature, measured numerically, is about 0.33; the blend
# leaves no narrow gaps. 0.25 is a plausible lower bound on the reach.
epsilon_s: 0.25
