# Genus 2: the smooth union (softmin, k = 0.1) of the distances to two tori R = 1, r = 0.4 around the z axis,
# centred at (+-1.2, 0, 0) (shared/DESIGN.md, reference shapes). smooth_union is -k log(sum exp(-f_i / k)).
seed: 1
world:
  type: analytic
  shape:
    smooth_union:
      k: 0.1
      of:
        - expr: "sqrt((sqrt((x-c)^2+y^2)-R)^2+z^2)-r"
          params: {c: 1.2, R: 1.0, r: 0.4}
        - expr: "sqrt((sqrt((x+c)^2+y^2)-R)^2+z^2)-r"
          params: {c: 1.2, R: 1.0, r: 0.4}
  reach: 0                    # unknown: no closed form
omega: {box: {min: [-3.2, -2.0, -1.0], max: [3.2, 2.0, 1.0]}}
interior_points: [{name: genus2, point: [2.2, 0, 0]}]
epsilon: 0.1
# Estimate, not a proof: the smallest radius of curvature, measured numerically on a 0.05 grid, is about 0.09
# (in the concave blend near (0, +-0.85, 0)); the reach is at most that. 0.08 stays below it.
epsilon_s: 0.08
