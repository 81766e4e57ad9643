// Test fixture for the MuJoCo world: installs the throwing / collecting handlers and fails the test on any
// MuJoCo warning issued during it. Helpers build small scenes.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "sim/mujoco/mujoco_model.h"
#include "sim/mujoco/mujoco_world.h"

namespace shapeprobe::sim::testing {

class MujocoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    InstallMujocoHandlers();
    TakeMujocoWarnings();
  }
  void TearDown() override {
    for (const std::string& w : TakeMujocoWarnings()) ADD_FAILURE() << "MuJoCo warning: " << w;
  }
};

/// A torus around the z axis (major radius R, minor radius r) as a closed, outward-oriented grid mesh.
inline TriMesh TorusMesh(double R, double r, int nu, int nv, const Vec3& center = Vec3::Zero()) {
  TriMesh mesh;
  const double two_pi = 2.0 * std::numbers::pi;
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      const double u = two_pi * i / nu, v = two_pi * j / nv;
      mesh.vertices.push_back(center + Vec3((R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u),
                                            r * std::sin(v)));
    }
  }
  auto id = [&](int i, int j) { return ((i + nu) % nu) * nv + (j + nv) % nv; };
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      mesh.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      mesh.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  }
  return mesh;
}

/// A gantry spec around a ball Omega.
inline GantrySpec BallGantry(double radius, double standoff, double head_radius, const Vec3& center = Vec3::Zero()) {
  GantrySpec g;
  g.omega.kind = Omega::Kind::kBall;
  g.omega.center = center;
  g.omega.radius = radius;
  g.standoff = standoff;
  g.head_radius = head_radius;
  return g;
}

inline std::string TempPath(const std::string& name) {
  return (std::string(::testing::TempDir()) + "/" + name);
}

}  // namespace shapeprobe::sim::testing
