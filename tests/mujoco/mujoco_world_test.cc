#include "sim/mujoco/mujoco_world.h"

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "sim/mesh_io.h"
#include "sim/mujoco/mujoco_model.h"
#include "tests/mujoco/mujoco_fixture.h"

namespace shapeprobe::sim {
namespace {

using testing::BallGantry;
using testing::MujocoTest;
using testing::TempPath;
using testing::TorusMesh;

constexpr char kMugObj[] = "/usr/share/mujoco/model/mug/mug.obj";
constexpr double kHitTolerance = 1e-9;  // [m] rangefinder vs analytic sphere hit (MuJoCo: ~1e-13)

SceneSpec SphereScene(double radius = 0.5, const Vec3& pos = Vec3::Zero()) {
  SceneSpec spec;
  spec.name = "sphere_scene";
  spec.gantry = BallGantry(1.0, 0.2, 0.02);
  SceneObject o;
  o.name = "ball";
  o.kind = SceneObject::Kind::kSphere;
  o.size = {radius};
  o.pos = pos;
  spec.objects.push_back(o);
  return spec;
}

SceneSpec TorusScene(const std::string& obj_path, double head_radius) {
  SceneSpec spec;
  spec.name = "torus_scene";
  spec.gantry = BallGantry(1.6, 0.2, head_radius);
  SceneObject o;
  o.name = "torus";
  o.kind = SceneObject::Kind::kMesh;
  o.mesh_file = obj_path;
  spec.objects.push_back(o);
  return spec;
}

TEST_F(MujocoTest, SceneLoadsWithRolesAndFilters) {
  const std::filesystem::path cwd_log = std::filesystem::current_path() / "MUJOCO_LOG.TXT";
  const bool log_before = std::filesystem::exists(cwd_log);
  MujocoWorld world(SphereScene());
  const mjModel* m = world.model().model();
  int objects = 0, robot = 0, heads = 0;
  for (int g = 0; g < m->ngeom; ++g) {
    switch (world.role(g)) {
      case GeomRole::kObject:
        ++objects;
        EXPECT_EQ(m->geom_conaffinity[g], 2);
        EXPECT_EQ(m->geom_contype[g], 0);
        break;
      case GeomRole::kRobot:
        ++robot;
        EXPECT_EQ(m->geom_contype[g], 0);
        EXPECT_EQ(m->geom_conaffinity[g], 0);
        break;
      case GeomRole::kHead:
        // The contact sphere (margin 0) and the clearance sphere (margin = gap: never an active constraint,
        // alpha 0: invisible to rays).
        ++heads;
        EXPECT_EQ(m->geom_contype[g], 2);
        EXPECT_EQ(m->geom_conaffinity[g], 0);
        EXPECT_DOUBLE_EQ(m->geom_size[3 * g], 0.02);
        if (m->geom_margin[g] > 0.0) {
          EXPECT_DOUBLE_EQ(m->geom_gap[g], m->geom_margin[g]);
          EXPECT_EQ(m->geom_rgba[4 * g + 3], 0.0f);
        }
        break;
      default:
        ADD_FAILURE() << "unexpected geom role for geom " << g;
    }
  }
  EXPECT_EQ(objects, 1);
  EXPECT_EQ(heads, 2);
  EXPECT_GE(robot, 5);  // two rails, bridge, carriage, column, yoke
  EXPECT_EQ(m->njnt, 5);
  EXPECT_EQ(m->nsensor, 1);
  EXPECT_EQ(m->sensor_type[0], mjSENS_RANGEFINDER);
  EXPECT_EQ(std::filesystem::exists(cwd_log), log_before) << "MuJoCo wrote MUJOCO_LOG.TXT into the cwd";
}

TEST_F(MujocoTest, PanAndTiltDoNotMoveTheLaserOrigin) {
  constexpr double kOriginTolerance = 1e-12;  // [m]
  MujocoWorld world(SphereScene());
  const Vec3 p(0.3, -0.9, 0.4);
  world.SetOrigin(p);
  const Vec3 dirs[] = {Vec3::UnitX(), -Vec3::UnitX(), Vec3::UnitY(), Vec3::UnitZ(), -Vec3::UnitZ(),
                       Vec3(1, 2, -3).normalized(), Vec3(-0.2, 0.1, 0.97).normalized()};
  for (const Vec3& d : dirs) {
    world.SetDirection(d);
    world.UpdateKinematics();
    EXPECT_LT((world.LaserOrigin() - p).norm(), kOriginTolerance) << d.transpose();
    EXPECT_LT((world.LaserDirection() - d).norm(), kOriginTolerance) << d.transpose();
  }
}

TEST_F(MujocoTest, WorkspaceComesFromOmegaStandoffAndMargin) {
  MujocoWorld world(SphereScene());
  const GantryLayout& g = world.layout();
  // Omega ball r = 1, standoff 0.2, default margin 5% of 1.2.
  EXPECT_NEAR(g.workspace_hi.x(), 1.0 + 0.2 + 0.06, 1e-12);
  EXPECT_NEAR(g.workspace_lo.z(), -1.26, 1e-12);
  EXPECT_TRUE(world.Unreachable(Vec3(1.2, 0.0, 0.0)).empty());
  const std::string why = world.Unreachable(Vec3(0.0, 1.3, 0.0));
  EXPECT_NE(why.find("joint y"), std::string::npos) << why;
}

TEST_F(MujocoTest, BadMjcfIsAnErrorNamingTheScene) {
  try {
    MujocoModel::Load("<mujoco><worldbody><geom type=\"sphere\" size=\"0.1\" bogus=\"1\"/></worldbody></mujoco>",
                      "bad_scene.xml");
    FAIL() << "expected MujocoError";
  } catch (const MujocoError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bad_scene.xml"), std::string::npos) << what;
    EXPECT_NE(what.find("bogus"), std::string::npos) << what;
  }
  EXPECT_THROW(MujocoModel::Load("<mujoco><worldbody>", "truncated.xml"), MujocoError);
}

TEST_F(MujocoTest, MjuErrorThrowsInsteadOfWaitingOnStdin) {
  InstallMujocoHandlers();
  EXPECT_THROW(mju_error("deliberate"), MujocoError);
}

TEST_F(MujocoTest, MissingMeshFileIsAnErrorNamingTheFile) {
  const std::string missing = "/nonexistent/shapeprobe/missing_torus.obj";
  try {
    MujocoWorld world(TorusScene(missing, 0.05));
    FAIL() << "expected MujocoError";
  } catch (const MujocoError& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
}

TEST_F(MujocoTest, QhullRejectionIsAnErrorNamingTheScene) {
  // A collidable mesh with coplanar vertices: MuJoCo's qhull step fails (visual meshes get no hull).
  const std::string xml =
      "<mujoco><asset><mesh name=\"flat\" vertex=\"0 0 0 1 0 0 0 1 0 1 1 0\"/></asset><worldbody>"
      "<geom type=\"mesh\" mesh=\"flat\" contype=\"0\" conaffinity=\"2\"/></worldbody></mujoco>";
  try {
    MujocoModel::Load(xml, "flat_scene.xml");
    FAIL() << "expected MujocoError";
  } catch (const MujocoError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("flat_scene.xml"), std::string::npos) << what;
    EXPECT_NE(what.find("qhull"), std::string::npos) << what;
  }
}

TEST_F(MujocoTest, DegenerateMeshFileIsAnErrorNamingTheFile) {
  // Collinear vertices: no surface, no convex piece qhull would accept. Rejected before MuJoCo sees it.
  TriMesh line;
  line.vertices = {Vec3(0, 0, 0), Vec3(0.1, 0, 0), Vec3(0.2, 0, 0), Vec3(0.3, 0, 0)};
  line.triangles = {{0, 1, 2}, {0, 2, 3}};
  const std::string path = TempPath("shapeprobe_collinear.obj");
  WriteObj(line, path);
  try {
    MujocoWorld world(TorusScene(path, 0.05));
    FAIL() << "expected an error";
  } catch (const std::exception& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path), std::string::npos) << what;
    EXPECT_NE(what.find("degenerate"), std::string::npos) << what;
  }
}

TEST_F(MujocoTest, FlatMeshLoadsAsAPlateThatCollides) {
  TriMesh square;
  square.vertices = {Vec3(-0.3, -0.3, 0), Vec3(0.3, -0.3, 0), Vec3(0.3, 0.3, 0), Vec3(-0.3, 0.3, 0)};
  square.triangles = {{0, 1, 2}, {0, 2, 3}};
  const std::string path = TempPath("shapeprobe_flat_square.obj");
  WriteObj(square, path);
  MujocoWorld world(TorusScene(path, 0.05));
  world.SetOrigin(Vec3(0.1, 0.1, 0.04));
  world.UpdateKinematics();
  EXPECT_GT(world.Collide().contacts, 0);
  world.SetOrigin(Vec3(0.1, 0.1, 0.07));
  world.UpdateKinematics();
  const ContactSummary above = world.Collide();
  EXPECT_EQ(above.contacts, 0);
  EXPECT_NEAR(above.min_distance, 0.02, 1e-7);  // float vertices
}

// A head below 1 mm is lighter than MuJoCo accepts (0.3 mm: "inertia must have positive eigenvalues");
// its bodies then carry a 1 mm sphere's inertia, and the head still measures and collides at its own size.
TEST_F(MujocoTest, TinyHeadsLoadMeasureAndCollide) {
  for (double head : {5e-5, 3e-4, 1e-3}) {
    SceneSpec spec = SphereScene(0.5);
    spec.gantry = BallGantry(1.0, 0.2, head);
    MujocoWorld world(spec);
    const Vec3 origin(0.9, 0.0, 0.0);
    world.SetOrigin(origin);
    world.SetDirection(Vec3(-1.0, 0.0, 0.0));
    world.UpdateKinematics();
    const LaserReading r = world.Read();
    EXPECT_EQ(r.first_hit, LaserReading::FirstHit::kObject) << head;
    EXPECT_NEAR(r.sensor, 0.4, kHitTolerance) << head;
    EXPECT_EQ(world.Collide().contacts, 0) << head;
    world.SetOrigin(Vec3(0.5 + 0.5 * head, 0.0, 0.0));  // the head sphere overlaps the ball by half its radius
    world.UpdateKinematics();
    const ContactSummary touching = world.Collide();
    EXPECT_GT(touching.contacts, 0) << head;
    EXPECT_GT(touching.mujoco_contacts, 0) << head;
    EXPECT_NEAR(touching.min_distance, -0.5 * head, 1e-9) << head;
  }
}

TEST_F(MujocoTest, RangefinderMatchesAnalyticSphereHit) {
  const double radius = 0.5;
  const Vec3 center(0.1, -0.2, 0.05);
  MujocoWorld world(SphereScene(radius, center));
  const Vec3 origin(1.1, 0.3, -0.4);
  world.SetOrigin(origin);
  const Vec3 targets[] = {center, center + Vec3(0.2, 0.1, 0.3), center + Vec3(-0.1, 0.4, -0.2)};
  for (const Vec3& target : targets) {
    const Vec3 d = (target - origin).normalized();
    world.SetDirection(d);
    world.UpdateKinematics();
    const LaserReading r = world.Read();
    // |o + t d - c|^2 = R^2, first root.
    const Vec3 oc = origin - center;
    const double b = oc.dot(d), c = oc.squaredNorm() - radius * radius;
    const double t = -b - std::sqrt(b * b - c);
    EXPECT_EQ(r.first_hit, LaserReading::FirstHit::kObject);
    EXPECT_EQ(r.object, 0);
    EXPECT_NEAR(r.sensor, t, kHitTolerance);
    EXPECT_NEAR(r.object_distance, t, kHitTolerance);
  }
}

TEST_F(MujocoTest, BeamAtTheGantryIsNotAnObjectHit) {
  MujocoWorld world(SphereScene(0.3));
  // Straight up: the yoke and the column are above the head.
  world.SetOrigin(Vec3(0.5, 0.5, 0.9));
  world.SetDirection(Vec3::UnitZ());
  world.UpdateKinematics();
  LaserReading up = world.Read();
  EXPECT_GT(up.sensor, 0.0) << "the rangefinder should see the yoke";
  EXPECT_EQ(up.first_hit, LaserReading::FirstHit::kRobot) << up.first_hit_geom;
  EXPECT_LT(up.object_distance, 0.0);
  EXPECT_EQ(up.object, -1);

  // At a rail: from a top corner of the workspace along the left rail to its far end (a shallow beam).
  const GantryLayout& g = world.layout();
  const Vec3 from(g.workspace_lo.x(), g.workspace_lo.y(), g.workspace_hi.z());
  const Vec3 rail(g.workspace_hi.x(), g.workspace_lo.y() - 2 * g.rail_half_width, g.rail_height);
  world.SetOrigin(from);
  world.SetDirection((rail - from).normalized());
  world.UpdateKinematics();
  LaserReading at_rail = world.Read();
  EXPECT_EQ(at_rail.first_hit, LaserReading::FirstHit::kRobot) << at_rail.first_hit_geom;
  EXPECT_EQ(at_rail.first_hit_geom, "rail_x_left");
  EXPECT_LT(at_rail.object_distance, 0.0);
}

TEST_F(MujocoTest, BeamThroughTheColumnStillMeasuresTheObjectBehindIt) {
  // A sphere above the head: the yoke occludes the physical beam, the object ray sees the sphere.
  const Vec3 center(0.0, 0.0, 0.6);
  MujocoWorld world(SphereScene(0.2, center));
  world.SetOrigin(Vec3(0.0, 0.0, 0.0));
  world.SetDirection(Vec3::UnitZ());
  world.UpdateKinematics();
  LaserReading r = world.Read();
  EXPECT_EQ(r.first_hit, LaserReading::FirstHit::kRobot);
  EXPECT_LT(r.sensor, 0.1);
  EXPECT_NEAR(r.object_distance, 0.4, kHitTolerance);
  EXPECT_EQ(r.object, 0);
}

TEST_F(MujocoTest, MeshGeomCollidesAsItsHullSoTheTorusNeedsPieces) {
  // Documents the MuJoCo behaviour that the decomposition works around: a raw mesh geom of a torus
  // reports contact for a head in the middle of its hole.
  const std::string path = TempPath("shapeprobe_hull_torus.obj");
  WriteObj(TorusMesh(1.0, 0.4, 48, 24), path);
  const std::string xml = "<mujoco><asset><mesh name=\"t\" file=\"" + path +
                          "\"/></asset><worldbody><geom type=\"mesh\" mesh=\"t\" conaffinity=\"2\" contype=\"0\"/>"
                          "<body><joint type=\"free\"/><geom type=\"sphere\" size=\"0.05\" contype=\"2\" "
                          "conaffinity=\"0\"/></body></worldbody></mujoco>";
  MujocoModel model = MujocoModel::Load(xml, "hull_torus.xml");
  mj_kinematics(model.model(), model.data());
  mj_collision(model.model(), model.data());
  EXPECT_GT(model.data()->ncon, 0);
}

TEST_F(MujocoTest, TorusHoleIsFreeAndTorusSurfaceIsContact) {
  const double R = 1.0, r = 0.4, head = 0.05;
  const std::string path = TempPath("shapeprobe_torus.obj");
  WriteObj(TorusMesh(R, r, 96, 48), path);
  MujocoWorld world(TorusScene(path, head));
  ASSERT_GT(world.collision_pieces(), 1);
  EXPECT_LE(world.collision_tolerance(), head + 1e-12);  // default tolerance: the head radius here

  world.SetOrigin(Vec3::Zero());  // centre of the hole: 0.6 from the tube
  world.UpdateKinematics();
  ContactSummary centre = world.Collide();
  EXPECT_EQ(centre.contacts, 0);

  // Touching the outer equator: the head centre at R + r + head / 2 (penetration head / 2).
  world.SetOrigin(Vec3(R + r + 0.5 * head, 0.0, 0.0));
  world.UpdateKinematics();
  ContactSummary touching = world.Collide();
  EXPECT_GT(touching.contacts, 0);
  EXPECT_LT(touching.min_distance, 0.0);

  // Inside the hole but touching the inner equator (distance R - r from the axis).
  world.SetOrigin(Vec3(0.0, R - r - 0.5 * head, 0.0));
  world.UpdateKinematics();
  EXPECT_GT(world.Collide().contacts, 0);

  // Near but free: a gap of 0.02 above the top of the tube (a mesh vertex) is measured exactly (float
  // vertices) and is not a contact, even where a piece (slab up to the tolerance) touches the head.
  const double gap = 0.02;
  world.SetOrigin(Vec3(R, 0.0, r + head + gap));
  world.UpdateKinematics();
  ContactSummary near = world.Collide();
  EXPECT_EQ(near.contacts, 0);
  ASSERT_GT(near.near, 0);
  EXPECT_NEAR(near.min_distance, gap, 1e-7);
}

// The mug of libmujoco-samples (scale 0.01) in a gantry of Omega `gantry`.
SceneSpec MugScene(const std::string& name, const GantrySpec& gantry) {
  SceneSpec spec;
  spec.name = name;
  spec.gantry = gantry;
  SceneObject o;
  o.name = "mug";
  o.kind = SceneObject::Kind::kMesh;
  o.mesh_file = kMugObj;
  o.scale = 0.01;
  spec.objects.push_back(o);
  return spec;
}

TEST_F(MujocoTest, MugLoadsAsAMeshObject) {
  MujocoWorld world(MugScene("mug_scene", BallGantry(0.12, 0.03, 0.004)));
  EXPECT_GT(world.object_mesh(0).triangles.size(), 20000u);
  EXPECT_GT(world.collision_pieces(), 10);
  // A ray from the side towards the mug's vertical axis hits it.
  Vec3 lo = world.object_mesh(0).vertices[0], hi = lo;
  for (const Vec3& v : world.object_mesh(0).vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  const Vec3 mid = 0.5 * (lo + hi);
  const Vec3 origin = mid + Vec3(0.0, -0.13, 0.0);
  world.SetOrigin(origin);
  world.SetDirection(Vec3::UnitY());
  world.UpdateKinematics();
  LaserReading r = world.Read();
  EXPECT_EQ(r.object, 0);
  EXPECT_GT(r.object_distance, 0.0);
  EXPECT_LT(r.object_distance, 0.13);
}

// With a 1 mm head the mug has thousands of collision pieces: Collide() collides the slot model, whose slots
// hold the pieces in reach of the head. Its contacts, gaps and objects equal the scene's at every pose: poses
// all over the mug's box (each fills the slots again) and small steps (which keep them).
TEST_F(MujocoTest, CollisionSlotsGiveTheSceneContactsAtEveryPose) {
  MujocoWorld world(MugScene("mug_slots", BallGantry(0.1, 0.005, 0.001, Vec3(0.0, 0.0, 0.04))));
  ASSERT_GE(world.collision_pieces(), 2048);
  ASSERT_EQ(world.collision_slots(), 1024);
  Vec3 lo = world.object_mesh(0).vertices[0], hi = lo;
  for (const Vec3& v : world.object_mesh(0).vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Vec3 margin = Vec3::Constant(0.02);
  int near = 0, touching = 0;
  const auto same = [&](const Vec3& p) {
    world.SetOrigin(p);
    Vec3 origin;
    const ContactSummary posed = world.PoseCollide(&origin);  // without the scene's kinematics
    world.UpdateKinematics();
    EXPECT_TRUE(origin == world.LaserOrigin()) << p.transpose();
    const ContactSummary a = world.Collide();
    const ContactSummary b = world.CollideWithEveryPiece();
    EXPECT_EQ(posed.near, b.near) << p.transpose();
    EXPECT_TRUE(posed.min_distance == b.min_distance) << p.transpose();
    EXPECT_EQ(posed.mujoco_contacts, b.mujoco_contacts) << p.transpose();
    EXPECT_EQ(a.contacts, b.contacts) << p.transpose();
    EXPECT_EQ(a.contact_object, b.contact_object) << p.transpose();
    EXPECT_EQ(a.mujoco_contacts, b.mujoco_contacts) << p.transpose();
    EXPECT_EQ(a.near, b.near) << p.transpose();
    EXPECT_TRUE(a.min_distance == b.min_distance) << p.transpose() << ": " << a.min_distance << " vs " << b.min_distance;
    EXPECT_EQ(a.object, b.object) << p.transpose();
    near += a.near > 0;
    touching += a.mujoco_contacts > 0;
  };
  for (int i = 0; i < 1500; ++i) {
    const Vec3 p = (lo - margin) + Vec3(u(rng), u(rng), u(rng)).cwiseProduct(hi - lo + 2.0 * margin);
    if (!world.Unreachable(p).empty()) continue;
    same(p);
    if (i % 10 == 0)  // a few steps of a tenth of the slack: the same slots
      for (int k = 1; k <= 5; ++k) same(p + Vec3(0.0004 * k, 0.0, 0.0));
  }
  EXPECT_GT(near, 300) << "poses near the mug";
  EXPECT_GT(touching, 20) << "poses in contact";
  EXPECT_GT(world.slot_fills(), 1000);
  EXPECT_LT(world.slot_fills(), 2300) << "small steps keep the slots";
  EXPECT_EQ(world.slot_overflows(), 0);
}

}  // namespace
}  // namespace shapeprobe::sim

namespace shapeprobe::sim {
namespace {

// models/gantry_unit_ball.xml is one generated instance (for mujoco-simulate and for readers); this keeps
// it identical to what the generator emits.
using testing::MujocoTest;

TEST_F(MujocoTest, ModelsFolderInstanceMatchesTheGenerator) {
  SceneSpec spec;
  spec.name = "models/gantry_unit_ball.xml";
  spec.gantry = testing::BallGantry(1.0, 0.2, 0.02);
  SceneObject o;
  o.name = "ellipsoid";
  o.kind = SceneObject::Kind::kEllipsoid;
  o.size = {1.0, 0.6, 0.4};
  spec.objects.push_back(o);
  const std::string generated = GantryMjcf(spec);
  const std::string path = std::string(SHAPEPROBE_SOURCE_DIR) + "/models/gantry_unit_ball.xml";
  std::ifstream in(path);
  ASSERT_TRUE(in) << path;
  const std::string stored((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (stored != generated) {
    const std::string fresh = testing::TempPath("gantry_unit_ball.xml");
    std::ofstream(fresh) << generated;
    ADD_FAILURE() << path << " is stale: copy " << fresh << " over it";
  }
  MujocoModel model = MujocoModel::Load(stored, path);
  EXPECT_NE(model.model(), nullptr);
}

}  // namespace
}  // namespace shapeprobe::sim
