#include "sim/scenario.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "sim/implicit_shape.h"

namespace shapeprobe::sim {
namespace {

namespace fs = std::filesystem;

// A minimal valid scenario. Line numbers below refer to this text.
constexpr const char* kGood =
    "world:\n"                                           // 1
    "  shape:\n"                                         // 2
    "    expr: \"x^2+y^2+z^2-1\"\n"                      // 3
    "omega: {ball: {center: [0, 0, 0], radius: 2}}\n"   // 4
    "interior_points: [{name: ball, point: [0, 0, 0]}]\n"  // 5
    "epsilon: 0.5\n"                                     // 6
    "epsilon_s: 1\n";                                    // 7

fs::path TestDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  fs::path dir = fs::path(::testing::TempDir()) / ("shapeprobe_scenario_test_" + std::to_string(getpid())) /
                 (std::string(info->test_suite_name()) + "." + info->name());
  fs::create_directories(dir);
  return dir;
}

std::string WriteFile(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary);
  out << text;
  return path.string();
}

std::string WriteScenario(const std::string& text, const std::string& name = "s.yaml") {
  return WriteFile(TestDir() / name, text);
}

std::optional<ScenarioError> LoadError(const std::string& path, const std::vector<std::string>& overrides = {}) {
  try {
    LoadScenario(path, overrides);
  } catch (const ScenarioError& e) {
    return e;
  }
  return std::nullopt;
}

// Asserts that loading fails at `where` (":L:C" appended to the path, or a full "--set ..." text) with the key
// path `key` and a message containing `fragment`.
void ExpectError(const std::string& path, const std::vector<std::string>& overrides, const std::string& where,
                 const std::string& key, const std::string& fragment) {
  const auto e = LoadError(path, overrides);
  ASSERT_TRUE(e.has_value()) << "expected an error at " << where << " for " << key;
  const std::string full_where = where.rfind("--set", 0) == 0 ? where : path + where;
  EXPECT_EQ(e->where(), full_where) << e->what();
  EXPECT_EQ(e->key_path(), key) << e->what();
  const std::string prefix = key.empty() ? full_where + ": " : full_where + ": " + key + ": ";
  EXPECT_EQ(std::string(e->what()).rfind(prefix, 0), 0u) << e->what();
  EXPECT_NE(std::string(e->what()).find(fragment), std::string::npos) << e->what();
}

void ExpectError(const std::string& text, const std::string& where, const std::string& key,
                 const std::string& fragment) {
  ExpectError(WriteScenario(text), {}, where, key, fragment);
}

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const size_t pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  return text.replace(pos, from.size(), to);
}

// kGood with `line` as its line 7 (after `epsilon`): the errors below name line 7 and a column on it.
std::string WithLine7(const std::string& line) { return Replace(kGood, "epsilon: 0.5", "epsilon: 0.5\n" + line); }

TEST(Scenario, MinimalLoadsWithDocumentedDefaults) {
  const std::string path = WriteScenario(kGood, "minimal.yaml");
  const Scenario s = LoadScenario(path);
  EXPECT_EQ(s.path, path);
  EXPECT_EQ(s.name, "minimal");
  EXPECT_EQ(s.probe.seed, 1u);
  EXPECT_EQ(s.world.type, WorldSpec::Type::kAnalytic);
  EXPECT_TRUE(s.world.has_shape);
  EXPECT_EQ(s.world.shape.op, ShapeSpec::Op::kExpr);
  EXPECT_EQ(s.world.shape.expr, "x^2+y^2+z^2-1");
  EXPECT_EQ(s.world.shape.where, path + ":3:5");
  EXPECT_EQ(s.world.reach, 0.0);
  EXPECT_EQ(s.probe.omega.kind, Omega::Kind::kBall);
  EXPECT_EQ(s.probe.omega.radius, 2.0);
  EXPECT_EQ(s.probe.standoff, 0.05 * 2.0);
  ASSERT_EQ(s.probe.interior_points.size(), 1u);
  EXPECT_EQ(s.probe.interior_points[0].name, "ball");
  EXPECT_EQ(s.probe.epsilon, 0.5);
  EXPECT_EQ(s.probe.epsilon_s, 1.0);
  EXPECT_EQ(s.device.max_range, 0.0);
  EXPECT_EQ(s.device.head_radius, 0.0);
  EXPECT_EQ(s.probe.budgets.max_samples, 0);
  EXPECT_EQ(s.probe.budgets.max_probes, 0);
  EXPECT_EQ(s.probe.budgets.max_displacement, 0.0);
  EXPECT_EQ(s.probe.budgets.max_wall_time_s, 0.0);
  EXPECT_EQ(s.probe.order, RefineOrder::kLargestFirst);
  EXPECT_EQ(s.probe.planner, Planner::kPaper);
  EXPECT_EQ(s.probe.order_factor, 2.0);
  EXPECT_EQ(s.probe.cast_from, CastFrom::kVertex);
  EXPECT_FALSE(s.probe.reuse_lines);
  EXPECT_EQ(s.probe.defer_beyond, 0.0);
  EXPECT_EQ(s.probe.serve_candidates, 32);
  EXPECT_EQ(s.probe.update_order, UpdateOrder::kCreation);
  EXPECT_EQ(s.probe.ray_cost, 3.0);
  EXPECT_TRUE(s.probe.manifold);
  EXPECT_EQ(s.output_dir, (fs::current_path() / "runs" / "minimal").string());
  EXPECT_NE(s.resolved_yaml.find("epsilon: 0.5"), std::string::npos) << s.resolved_yaml;
  EXPECT_NE(s.resolved_json.find("\"epsilon\": 0.5"), std::string::npos) << s.resolved_json;
}

TEST(Scenario, FullSchemaIsRead) {
  const std::string text =
      "name: blob\n"
      "seed: 18446744073709551615\n"
      "world:\n"
      "  type: analytic\n"
      "  reach: 0.5\n"
      "  shape:\n"
      "    smooth_union:\n"
      "      k: 0.05\n"
      "      of:\n"
      "        - {expr: \"sqrt((x-a)^2+y^2+z^2)-r\", params: {a: 0.3, r: 0.5}}\n"
      "        - union: [{expr: \"x^2+y^2+z^2-0.25\"}, {intersection: [{expr: \"x^2+y^2+z^2-0.36\"}, {expr: \"y\"}]}]\n"
      "omega: {box: {min: [-2, -1, -1], max: [2, 1, 1]}}\n"
      "standoff: 0.2\n"
      "interior_points:\n"
      "  - {name: a, point: [0.3, 0, 0]}\n"
      "  - {name: b, point: [-0.3, 0, 0]}\n"
      "epsilon: 0.05\n"
      "epsilon_s: 0.25\n"
      "manifold: false\n"
      "device: {max_range: 7, head_radius: 0.01}\n"
      "budgets: {max_samples: 100, max_probes: 2000, max_displacement: 30.5, max_wall_time_s: 12}\n"
      "strategy: {order: nearest_within_factor, planner: shortest_known_free, order_factor: 3, cast_from: line, "
      "reuse_lines: true, ray_cost: 2, defer_beyond: 1.5, update_order: nearest, serve_candidates: 12}\n"
      "output: {dir: out/here}\n";
  const std::string path = WriteScenario(text);
  const Scenario s = LoadScenario(path);
  EXPECT_EQ(s.name, "blob");
  EXPECT_EQ(s.probe.seed, 18446744073709551615ull);
  EXPECT_EQ(s.world.reach, 0.5);
  const ShapeSpec& root = s.world.shape;
  EXPECT_EQ(root.op, ShapeSpec::Op::kSmoothUnion);
  EXPECT_EQ(root.k, 0.05);
  EXPECT_EQ(root.where, path + ":7:5");
  ASSERT_EQ(root.children.size(), 2u);
  EXPECT_EQ(root.children[0].expr, "sqrt((x-a)^2+y^2+z^2)-r");
  ASSERT_EQ(root.children[0].params.size(), 2u);
  EXPECT_EQ(root.children[0].params[0], (std::pair<std::string, double>("a", 0.3)));
  EXPECT_EQ(root.children[0].params[1], (std::pair<std::string, double>("r", 0.5)));
  EXPECT_EQ(root.children[1].op, ShapeSpec::Op::kUnion);
  ASSERT_EQ(root.children[1].children.size(), 2u);
  EXPECT_EQ(root.children[1].children[1].op, ShapeSpec::Op::kIntersection);
  EXPECT_EQ(root.children[1].children[1].children.size(), 2u);
  EXPECT_EQ(s.probe.omega.kind, Omega::Kind::kBox);
  EXPECT_EQ(s.probe.omega.center, Vec3(0, 0, 0));
  EXPECT_EQ(s.probe.omega.half_extent, Vec3(2, 1, 1));
  EXPECT_EQ(s.probe.standoff, 0.2);
  ASSERT_EQ(s.probe.interior_points.size(), 2u);
  EXPECT_EQ(s.probe.interior_points[1].point, Vec3(-0.3, 0, 0));
  EXPECT_EQ(s.device.max_range, 7.0);
  EXPECT_EQ(s.device.head_radius, 0.01);
  EXPECT_EQ(s.probe.budgets.max_samples, 100);
  EXPECT_EQ(s.probe.budgets.max_probes, 2000);
  EXPECT_EQ(s.probe.budgets.max_displacement, 30.5);
  EXPECT_EQ(s.probe.budgets.max_wall_time_s, 12.0);
  EXPECT_EQ(s.probe.order, RefineOrder::kNearestWithinFactor);
  EXPECT_EQ(s.probe.planner, Planner::kShortestKnownFree);
  EXPECT_EQ(s.probe.order_factor, 3.0);
  EXPECT_EQ(s.probe.cast_from, CastFrom::kLine);
  EXPECT_TRUE(s.probe.reuse_lines);
  EXPECT_EQ(s.probe.defer_beyond, 1.5);
  EXPECT_EQ(s.probe.serve_candidates, 12);
  EXPECT_EQ(s.probe.update_order, UpdateOrder::kNearestFirst);
  EXPECT_EQ(s.probe.ray_cost, 2.0);
  EXPECT_FALSE(s.probe.manifold);
  EXPECT_EQ(s.output_dir, (fs::absolute(TestDir()) / "out" / "here").lexically_normal().string());
}

// Assumptions A1 and A2 as far as sampling tells: an object that reaches omega's boundary, or an interior point
// outside the object, is rejected when the scenario loads, naming the key (a MuJoCo world's tessellation of
// such an object never ended; a run probed until its end to say invalid_input).
TEST(Scenario, AnObjectReachingOmegaOrAPointOutsideItIsRejected) {
  const std::string torus = std::string(SHAPEPROBE_SOURCE_DIR) + "/scenarios/torus.yaml";
  EXPECT_NO_THROW(LoadScenario(torus));
  ExpectError(torus, {"omega.ball.radius=1.2"}, ":9:8", "omega", "reaches omega's boundary");
  ExpectError(torus, {"interior_points=[{name: hole, point: [0, 0, 0]}]"},
              "--set interior_points=[{name: hole, point: [0, 0, 0]}]", "interior_points[0].point",
              "outside the object");
  // A formula that is NaN somewhere is blamed on itself (it ended as a device fault at the first move).
  ExpectError(torus, {"world.shape.expr=\"sqrt(-1)+R*r\""}, "--set world.shape.expr=\"sqrt(-1)+R*r\"", "world.shape",
              "not a number");
  // "key = value" reads as key=value.
  EXPECT_EQ(LoadScenario(torus, {"epsilon = 0.3"}).probe.epsilon, 0.3);
  // A MuJoCo world's primitives and mesh files: sampled on their surfaces, every mesh vertex.
  const std::string spheres = std::string(SHAPEPROBE_SOURCE_DIR) + "/scenarios/mujoco_two_spheres.yaml";
  EXPECT_NO_THROW(LoadScenario(spheres));
  ExpectError(spheres, {"world.mujoco.objects[0].pos=[1.5, 0, 0]"}, ":12:9", "world.mujoco.objects[0]",
              "reaches beyond omega");
  const std::string mug = std::string(SHAPEPROBE_SOURCE_DIR) + "/scenarios/mug.yaml";
  EXPECT_NO_THROW(LoadScenario(mug));
  EXPECT_THROW(LoadScenario(mug, {"omega.ball.radius=0.06"}), ScenarioError);
  const std::string mujoco = std::string(SHAPEPROBE_SOURCE_DIR) + "/scenarios/mujoco_torus.yaml";
  EXPECT_NO_THROW(LoadScenario(mujoco, {"omega.ball.radius=0.145"}));
  EXPECT_THROW(LoadScenario(mujoco, {"omega.ball.radius=0.12"}), ScenarioError);
}

TEST(Scenario, DefaultStandoffOfABoxIsFivePercentOfItsCircumradius) {
  const Scenario s = LoadScenario(
      WriteScenario(Replace(kGood, "{ball: {center: [0, 0, 0], radius: 2}}", "{box: {min: [-3, -4, -1], max: [3, 4, 1]}}")));
  EXPECT_DOUBLE_EQ(s.probe.standoff, 0.05 * std::sqrt(9.0 + 16.0 + 1.0));
}

TEST(Scenario, RelativePathsResolveAgainstTheScenarioFolder) {
  const fs::path dir = TestDir();
  WriteFile(dir / "sub" / "meshes" / "part.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  const std::string text = std::string(kGood) + "output: {dir: ../runs/x}\n";
  const std::string path = WriteFile(dir / "sub" / "s.yaml", text);
  EXPECT_EQ(LoadScenario(path).output_dir, (fs::absolute(dir) / "runs" / "x").lexically_normal().string());

  const std::string mj =
      "world:\n"
      "  type: mujoco\n"
      "  mujoco:\n"
      "    objects:\n"
      "      - {name: part, type: mesh, file: meshes/part.obj, scale: 1.5}\n"
      "      - {name: ball, type: sphere, size: [0.5], pos: [1, 0, 0]}\n"
      "omega: {ball: {center: [0, 0, 0], radius: 2}}\n"
      "interior_points: [{name: ball, point: [1, 0, 0]}]\n"
      "epsilon: 0.5\n"
      "epsilon_s: 0.2\n"
      "device: {head_radius: 0.01}\n";
  const Scenario s = LoadScenario(WriteFile(dir / "sub" / "mj.yaml", mj));
  EXPECT_EQ(s.world.type, WorldSpec::Type::kMujoco);
  EXPECT_FALSE(s.world.has_shape);
  ASSERT_EQ(s.world.mujoco.objects.size(), 2u);
  EXPECT_EQ(s.world.mujoco.objects[0].file, (fs::absolute(dir) / "sub" / "meshes" / "part.obj").lexically_normal().string());
  EXPECT_EQ(s.world.mujoco.objects[0].scale, 1.5);
  EXPECT_EQ(s.world.mujoco.objects[1].size, std::vector<double>{0.5});
  EXPECT_EQ(s.world.mujoco.objects[1].pos, Vec3(1, 0, 0));
  EXPECT_EQ(s.world.mujoco.mode, "kinematic");

  const std::string missing_path = WriteFile(dir / "sub" / "missing.yaml", Replace(mj, "meshes/part.obj", "meshes/nope.obj"));
  ExpectError(missing_path, {}, ":5:40", "world.mujoco.objects[0].file", "file not found: ");
}

TEST(Scenario, UnknownKeysAreRejectedWithTheAllowedKeys) {
  ExpectError(std::string(kGood) + "epsilo: 0.1\n", ":8:1", "epsilo",
              "unknown key (allowed: name, seed, world, omega, standoff, interior_points, epsilon, epsilon_s, "
              "manifold, device, budgets, strategy, output)");
  ExpectError(Replace(kGood, "center:", "centre:"), ":4:16", "omega.ball.centre", "unknown key (allowed: center, radius)");
  ExpectError(Replace(kGood, "    expr:", "    exp:"), ":3:5", "world.shape.exp", "unknown key");
  ExpectError(Replace(kGood, "{name: ball,", "{name: ball, pos: 1,"), ":5:32", "interior_points[0].pos",
              "unknown key (allowed: name, point)");
}

TEST(Scenario, WrongTypesAreRejected) {
  ExpectError(Replace(kGood, "epsilon: 0.5", "epsilon: abc"), ":6:10", "epsilon",
              "expected a number, got \"abc\" (allowed: a number > 0)");
  ExpectError(Replace(kGood, "epsilon: 0.5", "epsilon: \"0.5\""), ":6:10", "epsilon", "expected a number");
  ExpectError(Replace(kGood, "epsilon: 0.5", "epsilon: [0.5]"), ":6:10", "epsilon", "expected a number");
  ExpectError(Replace(kGood, "center: [0, 0, 0]", "center: [0, 0]"), ":4:24", "omega.ball.center",
              "expected 3 numbers, got 2");
  ExpectError(Replace(kGood, "center: [0, 0, 0]", "center: [0, x, 0]"), ":4:28", "omega.ball.center[1]",
              "expected a number");
  ExpectError(WithLine7("seed: 1.5"), ":7:7", "seed", "expected an integer");
  ExpectError(WithLine7("budgets: {max_samples: ten}"), ":7:24", "budgets.max_samples", "expected an integer");
  ExpectError(WithLine7("manifold: sometimes"), ":7:11", "manifold", "expected true or false");
  ExpectError(Replace(kGood, "interior_points: [{name: ball, point: [0, 0, 0]}]", "interior_points: {name: ball}"),
              ":5:18", "interior_points", "expected a sequence");
  ExpectError(Replace(kGood, "{ball: {center: [0, 0, 0], radius: 2}}", "[ball]"), ":4:8", "omega", "expected a map");
  ExpectError(WithLine7("strategy: {order: smallest_first}"), ":7:19",
              "strategy.order", "\"smallest_first\" is not a valid choice (allowed: largest_first, nearest_within_factor)");
  ExpectError(Replace(kGood, "epsilon: 0.5", "epsilon: .inf"), ":6:10", "epsilon", "expected a number");
  ExpectError("- 1\n- 2\n", ":1:1", "", "expected a map at the top level");
}

TEST(Scenario, MissingRequiredKeysAreRejected) {
  ExpectError(Replace(kGood, "epsilon_s: 1\n", ""), ":1:1", "epsilon_s", "missing required key");
  ExpectError(Replace(kGood, "epsilon: 0.5\n", ""), ":1:1", "epsilon", "missing required key (allowed: a number > 0 [m])");
  ExpectError(Replace(kGood, ", radius: 2", ""), ":4:15", "omega.ball.radius", "missing required key");
  ExpectError(Replace(kGood, "{ball: {center: [0, 0, 0], radius: 2}}", "{}"), ":4:8", "omega", "missing ball or box");
  ExpectError(Replace(kGood, "name: ball, ", ""), ":5:19", "interior_points[0].name", "missing required key");
  ExpectError(Replace(kGood, "  shape:\n    expr: \"x^2+y^2+z^2-1\"\n", "  reach: 1\n"), ":2:3", "world.shape",
              "missing required key");
}

TEST(Scenario, OutOfRangeValuesAreRejected) {
  ExpectError(Replace(kGood, "epsilon: 0.5", "epsilon: -0.1"), ":6:10", "epsilon",
              "-0.1 is out of range (allowed: a number > 0)");
  ExpectError(Replace(kGood, "epsilon_s: 1", "epsilon_s: 0"), ":7:12", "epsilon_s", "out of range");
  ExpectError(Replace(kGood, "radius: 2", "radius: -2"), ":4:43", "omega.ball.radius", "out of range");
  ExpectError(WithLine7("standoff: 0"), ":7:11", "standoff", "out of range");
  ExpectError(Replace(kGood, "point: [0, 0, 0]", "point: [3, 0, 0]"), ":5:39", "interior_points[0].point",
              "lies outside omega (ball center [0, 0, 0] radius 2)");
  ExpectError(Replace(kGood, "{ball: {center: [0, 0, 0], radius: 2}}", "{box: {min: [-1, -1, -1], max: [1, -1, 1]}}"),
              ":4:43", "omega.box.max[1]", "-1 is not greater than min[1] = -1");
  ExpectError(WithLine7("seed: -1"), ":7:7", "seed", "out of range");
  ExpectError(WithLine7("strategy: {order_factor: 0.5}"), ":7:26",
              "strategy.order_factor", "out of range (allowed: a number >= 1)");
  ExpectError(WithLine7("strategy: {cast_from: line}"), ":7:23",
              "strategy.cast_from", "line needs strategy.planner: shortest_known_free");
  ExpectError(WithLine7("strategy: {cast_from: there}"), ":7:23", "strategy.cast_from", "not a valid choice");
  ExpectError(WithLine7("strategy: {reuse_lines: often}"), ":7:25", "strategy.reuse_lines", "");
  ExpectError(WithLine7("strategy: {update_order: random}"), ":7:26", "strategy.update_order", "not a valid choice");
  ExpectError(WithLine7("strategy: {ray_cost: -1}"), ":7:22",
              "strategy.ray_cost", "out of range (allowed: a number >= 0");
  ExpectError(WithLine7("strategy: {defer_beyond: -1}"), ":7:26",
              "strategy.defer_beyond", "out of range (allowed: a number >= 0");
  ExpectError(WithLine7("strategy: {defer_beyond: 1}"), ":7:26",
              "strategy.defer_beyond", "> 0 needs strategy.planner: shortest_known_free");
  for (const char* bad : {"0", "65", "2.5", "-3"})
    ExpectError(WithLine7(std::string("strategy: {serve_candidates: ") + bad + "}"), ":7:30",
                "strategy.serve_candidates", "out of range (allowed: an integer from 1 to 64");
  ExpectError(WithLine7("strategy: {serve_candidates: many}"), ":7:30", "strategy.serve_candidates", "");
  ExpectError(WithLine7("device: {head_radius: -0.01}"), ":7:23", "device.head_radius", "out of range");
  ExpectError(Replace(kGood, "  shape:", "  reach: 0.5\n  shape:"), ":8:12", "epsilon_s",
              "1 exceeds world.reach = 0.5");
  ExpectError(Replace(kGood, "point: [0, 0, 0]}]", "point: [0, 0, 0]}, {name: ball, point: [0.1, 0, 0]}]"), ":5:58",
              "interior_points[1].name", "duplicate name 'ball' (first at ");
  ExpectError(Replace(kGood, "interior_points: [{name: ball, point: [0, 0, 0]}]", "interior_points: []"), ":5:18",
              "interior_points", "empty");
  ExpectError(WithLine7("name: a/b"), ":7:7", "name", "not a usable name");
  ExpectError(WithLine7("name: \"\""), ":7:7", "name", "must not be empty");
  // The initial construction inserts 4 samples: a smaller sample budget could not be kept.
  ExpectError(WithLine7("budgets: {max_samples: 3}"), ":7:24", "budgets.max_samples", "below the initial construction's 4");
  EXPECT_EQ(LoadScenario(WriteScenario(WithLine7("budgets: {max_samples: 4}"))).probe.budgets.max_samples, 4);
  // Rays must cross the standoff shell (omega radius 2 grown by its 5 % standoff: 4.2 m).
  ExpectError(WithLine7("device: {max_range: 1}"), ":7:21", "device.max_range", "shorter than the standoff shell's diameter");
}

TEST(Scenario, ANameFromTheFileStemFollowsTheNameRule) {
  // Without `name` the stem names the run's folder: characters outside the name's alphabet become '_'.
  EXPECT_EQ(LoadScenario(WriteScenario(kGood, "my torus (v2).yaml")).name, "my_torus__v2_");
  EXPECT_EQ(LoadScenario(WriteScenario(kGood, "tore_ø.yaml")).name, "tore___");
  EXPECT_EQ(LoadScenario(WriteScenario(kGood, "plain-name.v1.yaml")).name, "plain-name.v1");
  EXPECT_EQ(LoadScenario(WriteScenario(kGood, "...yaml")).name, "scenario");  // the stem ".." names no folder
}

TEST(Scenario, ShapeNodesAreChecked) {
  ExpectError(Replace(kGood, "    expr: \"x^2+y^2+z^2-1\"\n", "    expr: \"x\"\n    union: [{expr: y}]\n"), ":4:5",
              "world.shape.union", "conflicts with expr");
  ExpectError(Replace(kGood, "    expr: \"x^2+y^2+z^2-1\"\n", "    union: []\n"), ":3:12", "world.shape.union", "empty");
  ExpectError(Replace(kGood, "    expr: \"x^2+y^2+z^2-1\"\n", "    expr: \"x-a\"\n    params: {x: 1}\n"), ":4:14",
              "world.shape.params.x", "not a usable parameter name");
  ExpectError(Replace(kGood, "    expr: \"x^2+y^2+z^2-1\"\n", "    smooth_union: {k: 0, of: [{expr: x}]}\n"), ":3:23",
              "world.shape.smooth_union.k", "out of range");
  ExpectError(Replace(kGood, "  shape:", "  mujoco: {}\n  shape:"), ":2:3", "world.mujoco",
              "not allowed for an analytic world");
}

TEST(Scenario, MujocoObjectsAreChecked) {
  const std::string base =
      "world:\n"
      "  type: mujoco\n"
      "  mujoco:\n"
      "    mode: dynamic\n"
      "    objects:\n"
      "      - {name: ball, type: sphere, size: [0.5]}\n"
      "omega: {ball: {center: [0, 0, 0], radius: 2}}\n"
      "interior_points: [{name: ball, point: [0, 0, 0]}]\n"
      "epsilon: 0.5\n"
      "epsilon_s: 0.2\n"
      "device: {head_radius: 0.01}\n";
  EXPECT_EQ(LoadScenario(WriteScenario(base)).world.mujoco.mode, "dynamic");
  EXPECT_EQ(LoadScenario(WriteScenario(base)).world.mujoco.clearance_range, 0.0);
  EXPECT_EQ(LoadScenario(WriteScenario(Replace(base, "    mode: dynamic\n", "    mode: dynamic\n    clearance_range: 0.25\n")))
                .world.mujoco.clearance_range,
            0.25);
  ExpectError(Replace(base, "    mode: dynamic\n", "    mode: dynamic\n    clearance_range: -1\n"), ":5:22",
              "world.mujoco.clearance_range", ">= 0");
  ExpectError(Replace(base, "size: [0.5]", "size: [0.5, 1]"), ":6:42", "world.mujoco.objects[0].size",
              "expected 1 numbers for a sphere");
  ExpectError(Replace(base, "size: [0.5]", "size: [0.5], resolution: 0.1"), ":6:49", "world.mujoco.objects[0].resolution",
              "not allowed for type sphere (allowed: only for type tessellate)");
  ExpectError(Replace(base, "type: sphere", "type: cube"), ":6:28", "world.mujoco.objects[0].type", "not a valid choice");
  ExpectError(Replace(base, "size: [0.5]}", "size: [0.5]}\n      - {name: ball, type: tessellate, shape: {expr: x}}"),
              ":7:16", "world.mujoco.objects[1].name", "duplicate name");
  ExpectError(Replace(base, "  mujoco:\n    mode: dynamic\n    objects:\n      - {name: ball, type: sphere, size: [0.5]}\n",
                      ""),
              ":2:3", "world.mujoco", "missing required key");
  // A mesh file that does not read, or holds no triangle, is blamed on its `file` (MuJoCo's own message named
  // only the generated scene).
  const fs::path dir = TestDir();
  WriteFile(dir / "junk.obj", "hello\nv 1 2\n");
  WriteFile(dir / "points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  const std::string mesh = "{name: ball, type: mesh, file: junk.obj}";
  ExpectError(Replace(base, "{name: ball, type: sphere, size: [0.5]}", mesh), ":6:40", "world.mujoco.objects[0].file",
              "junk.obj:2: vertex needs 3 coordinates");
  ExpectError(Replace(base, "{name: ball, type: sphere, size: [0.5]}", Replace(mesh, "junk", "points")), ":6:40",
              "world.mujoco.objects[0].file", "points.obj: no triangles");
  // The pose step, guard and clearance range against each other and the head, at their own lines (the device
  // said it without a line).
  const std::string& head = base;  // its head: 0.01
  ExpectError(Replace(base, "device: {head_radius: 0.01}", "device: {head_radius: 0}"), ":11:23", "device.head_radius",
              "must be > 0 [m] in a MuJoCo world");
  // An interior point in no primitive (run ended invalid_input at its first ray); a capsule is along z.
  ExpectError(Replace(base, "point: [0, 0, 0]", "point: [0.7, 0, 0]"), ":8:39", "interior_points[0].point",
              "lies in no object of the world: ball (sphere)");
  EXPECT_NO_THROW(LoadScenario(WriteScenario(
      Replace(Replace(base, "type: sphere, size: [0.5]", "type: capsule, size: [0.2, 0.5]"), "point: [0, 0, 0]",
              "point: [0, 0.1, 0.6]"))));
  ExpectError(Replace(Replace(base, "type: sphere, size: [0.5]", "type: capsule, size: [0.2, 0.5]"),
                      "point: [0, 0, 0]", "point: [0.3, 0, 0]"),
              ":8:39", "interior_points[0].point", "ball (capsule)");
  // A head that touches an object from the standoff shell (a device fault at the run's first pose): the ball
  // is 1.5 m inside omega, the standoff 0.1 m.
  ExpectError(Replace(base, "device: {head_radius: 0.01}", "device: {head_radius: 1.7}"), ":11:23", "device.head_radius",
              "1.7 m reaches object 'ball' from the standoff shell: it comes within 1.5 m of omega's boundary");
  EXPECT_NO_THROW(LoadScenario(WriteScenario(Replace(base, "device: {head_radius: 0.01}", "device: {head_radius: 1.5}"))));
  const auto none = LoadError(WriteScenario(Replace(base, "device: {head_radius: 0.01}\n", "")));
  ASSERT_TRUE(none.has_value());
  EXPECT_EQ(none->key_path(), "device.head_radius");
  EXPECT_NO_THROW(LoadScenario(WriteScenario(Replace(head, "mode: dynamic", "mode: dynamic\n    step: 0.005"))));
  ExpectError(Replace(head, "mode: dynamic", "mode: dynamic\n    step: 0.006"), ":5:11", "world.mujoco.step",
              "0.006 exceeds half the head radius (0.005 m)");
  ExpectError(Replace(head, "mode: dynamic", "mode: dynamic\n    step: 0.002\n    guard: 0.001"), ":6:12",
              "world.mujoco.guard", "0.001 is below the pose step (0.002 m)");
  EXPECT_NO_THROW(LoadScenario(WriteScenario(Replace(head, "mode: dynamic", "mode: dynamic\n    guard: 0"))));
  ExpectError(Replace(head, "mode: dynamic", "mode: dynamic\n    clearance_range: 0.001"), ":5:22",
              "world.mujoco.clearance_range", "0.001 is below the guard (0.005 m)");
  ExpectError(Replace(head, "mode: dynamic", "mode: dynamic\n    guard: 0.2"), ":5:12", "world.mujoco.guard",
              "0.2 exceeds the clearance range, sixteen head radii (0.16 m)");
  ExpectError(Replace(head, "mode: dynamic", "mode: dynamic\n    step: 0.002\n    guard: 0.002"), ":6:12",
              "world.mujoco.guard", "does not exceed the dynamic tracking tolerance (0.0025 m");
  EXPECT_NO_THROW(LoadScenario(WriteScenario(Replace(head, "mode: dynamic", "mode: kinematic\n    step: 0.002\n    guard: 0.002"))));
}

TEST(Scenario, MujocoJointLimitsAreChecked) {
  const std::string base =
      "world:\n"
      "  type: mujoco\n"
      "  mujoco:\n"
      "    mode: dynamic\n"
      "    limits: {velocity: [0.5, 0.5, 0.4, 3, 3], acceleration: [2, 2, 1, 10, 12]}\n"
      "    objects:\n"
      "      - {name: ball, type: sphere, size: [0.5]}\n"
      "omega: {ball: {center: [0, 0, 0], radius: 2}}\n"
      "interior_points: [{name: ball, point: [0, 0, 0]}]\n"
      "epsilon: 0.5\n"
      "epsilon_s: 0.2\n"
      "device: {head_radius: 0.01}\n";
  const Scenario s = LoadScenario(WriteScenario(base));
  EXPECT_EQ(s.world.mujoco.velocity_limits, (std::vector<double>{0.5, 0.5, 0.4, 3, 3}));
  EXPECT_EQ(s.world.mujoco.acceleration_limits, (std::vector<double>{2, 2, 1, 10, 12}));
  EXPECT_NE(s.resolved_json.find("\"limits\""), std::string::npos);
  EXPECT_TRUE(LoadScenario(WriteScenario(Replace(base, "    limits: {velocity: [0.5, 0.5, 0.4, 3, 3], acceleration: "
                                                       "[2, 2, 1, 10, 12]}\n", "")))
                  .world.mujoco.velocity_limits.empty());
  ExpectError(Replace(base, "[0.5, 0.5, 0.4, 3, 3]", "[0.5, 0.5, 3, 3]"), ":5:24", "world.mujoco.limits.velocity",
              "expected 5 numbers, got 4");
  ExpectError(Replace(base, "[2, 2, 1, 10, 12]", "[2, 2, 0, 10, 12]"), ":5:68", "world.mujoco.limits.acceleration[2]",
              "out of range: 0");
  ExpectError(Replace(base, ", acceleration: [2, 2, 1, 10, 12]", ""), ":5:13", "world.mujoco.limits.acceleration",
              "missing required key");
  ExpectError(Replace(base, "{velocity:", "{jerk: 1, velocity:"), ":5:14", "world.mujoco.limits.jerk",
              "unknown key");
}

TEST(Scenario, EmptyFileIsRejected) {
  ExpectError("", ":1:1", "", "the scenario is empty");
  ExpectError("# nothing but a comment\n\n", ":1:1", "", "the scenario is empty");
}

TEST(Scenario, TruncatedFileIsRejectedAtTheEnd) {
  // Cut inside the flow map of line 4: the parser reports the line where the unclosed map begins.
  const std::string text = kGood;
  const std::string truncated = text.substr(0, text.find("radius: 2"));
  const std::string path = WriteScenario(truncated);
  const auto e = LoadError(path);
  ASSERT_TRUE(e.has_value());
  EXPECT_EQ(e->where(), path + ":4:1") << e->what();
  EXPECT_NE(std::string(e->what()).find("YAML syntax error: end of map flow not found (the text ends before it is closed"),
            std::string::npos)
      << e->what();

  // Cut inside a quoted string.
  const std::string cut_string = text.substr(0, text.find("+z^2"));
  const std::string path2 = WriteScenario(cut_string, "s2.yaml");
  const auto e2 = LoadError(path2);
  ASSERT_TRUE(e2.has_value());
  EXPECT_EQ(e2->where().rfind(path2 + ":3:", 0), 0u) << e2->what();
  EXPECT_NE(std::string(e2->what()).find("YAML syntax error"), std::string::npos) << e2->what();

  // Cut inside a quoted string that a newline follows: yaml-cpp takes the rest of the file for its value.
  for (const char* quote : {"\"", "'"}) {
    const std::string open = std::string("name: ") + quote + "blob\nepsilon: 0.5\n";
    const std::string path3 = WriteScenario(open, "s3.yaml");
    const auto e3 = LoadError(path3);
    ASSERT_TRUE(e3.has_value()) << quote;
    EXPECT_EQ(e3->where(), path3 + ":1:7") << e3->what();
    EXPECT_NE(std::string(e3->what()).find("quoted string that is never closed"), std::string::npos) << e3->what();
  }

  // Cut at a line boundary: valid YAML, so the missing keys are reported.
  ExpectError(text.substr(0, text.find("epsilon:")), ":1:1", "epsilon", "missing required key");
}

TEST(Scenario, BinaryFileIsRejected) {
  std::string elf("\x7f" "ELF\x02\x01\x01\x00\x00\x00", 10);
  ExpectError(elf, ":1:1", "", "not a text file: control character (byte 0x7F at offset 0)");
  std::string nul = std::string(kGood);
  nul[nul.find("epsilon: 0.5") + 3] = '\0';
  ExpectError(nul, ":6:4", "", "not a text file: NUL byte");
  ExpectError(std::string("epsilon: 0.5\nname: \xff\xfe\n"), ":2:7", "", "invalid UTF-8");
}

TEST(Scenario, AliasesWorkWithinTheBudgetAndBombsAreRejected) {
  const Scenario s = LoadScenario(WriteScenario(
      Replace(Replace(kGood, "center: [0, 0, 0]", "center: &c [0, 0, 0.5]"), "point: [0, 0, 0]", "point: *c")));
  EXPECT_EQ(s.probe.interior_points[0].point, Vec3(0, 0, 0.5));

  const std::string bomb =
      "a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n"
      "b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
      "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\n"
      "d: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
      "e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]\n"
      "f: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e]\n"
      "g: &g [*f, *f, *f, *f, *f, *f, *f, *f, *f]\n"
      "h: &h [*g, *g, *g, *g, *g, *g, *g, *g, *g]\n"
      "i: &i [*h, *h, *h, *h, *h, *h, *h, *h, *h]\n";
  // Sizes a..e: 10, 91, 820, 7381, 66430 nodes; the first *e of line 6 passes the budget of 100000.
  ExpectError(bomb, ":6:8", "", "this alias expands the document beyond 100000 nodes");
}

TEST(Scenario, MalformedDocumentsAreRejected) {
  ExpectError(std::string(kGood) + "epsilon: 0.2\n", ":8:1", "epsilon", "duplicate key (first at ");
  ExpectError(std::string(kGood) + "---\nepsilon: 0.2\n", ":8:1", "", "a second YAML document");
  ExpectError(Replace(kGood, "epsilon: 0.5", "epsilon: !!float 0.5"), ":6:10", "", "YAML tags are not supported");
  ExpectError(Replace(kGood, "epsilon: 0.5", "[epsilon]: 0.5"), ":6:1", "", "map keys must be plain scalars");
  ExpectError(Replace(kGood, "epsilon: 0.5", "epsilon: *nowhere"), ":6:10", "", "YAML syntax error");
}

TEST(Scenario, MissingFileIsReported) {
  const std::string path = (TestDir() / "does_not_exist.yaml").string();
  const auto e = LoadError(path);
  ASSERT_TRUE(e.has_value());
  EXPECT_EQ(e->where(), path);
  EXPECT_NE(std::string(e->what()).find("cannot open the file"), std::string::npos) << e->what();
}

TEST(Scenario, OverridesApplyBeforeValidation) {
  const std::string path = WriteScenario(kGood);
  const Scenario s = LoadScenario(path, {"epsilon=0.05", "omega.ball.radius=3", "budgets.max_samples=10",
                                         "interior_points[0].point=[0.1, 0, 0]", "interior_points.0.name=core",
                                         "strategy={order: nearest_within_factor}", "world.shape.expr=x^2+y^2+z^2-4",
                                         "name=renamed"});
  EXPECT_EQ(s.probe.epsilon, 0.05);
  EXPECT_EQ(s.probe.omega.radius, 3.0);
  EXPECT_EQ(s.probe.budgets.max_samples, 10);
  EXPECT_EQ(s.probe.interior_points[0].point, Vec3(0.1, 0, 0));
  EXPECT_EQ(s.probe.interior_points[0].name, "core");
  EXPECT_EQ(s.probe.order, RefineOrder::kNearestWithinFactor);
  EXPECT_EQ(s.world.shape.expr, "x^2+y^2+z^2-4");
  EXPECT_EQ(s.name, "renamed");
  EXPECT_NE(s.resolved_yaml.find("epsilon: 0.05"), std::string::npos) << s.resolved_yaml;
  // An override may fix an otherwise invalid file.
  const std::string bad = WriteScenario(Replace(kGood, "epsilon: 0.5", "epsilon: -1"), "bad.yaml");
  EXPECT_EQ(LoadScenario(bad, {"epsilon=0.25"}).probe.epsilon, 0.25);
}

TEST(Scenario, BadOverridePathsNameTheOverride) {
  const std::string path = WriteScenario(kGood);
  ExpectError(path, {"budgets.max_sample=1"}, "--set budgets.max_sample=1", "budgets.max_sample",
              "unknown key (allowed: max_samples, max_probes, max_displacement, max_wall_time_s)");
  ExpectError(path, {"epsilno=0.1"}, "--set epsilno=0.1", "epsilno", "unknown key");
  ExpectError(path, {"epsilon.x=1"}, "--set epsilon.x=1", "epsilon", "which has no key 'x'");
  ExpectError(path, {"interior_points[3].point=[0,0,0]"}, "--set interior_points[3].point=[0,0,0]",
              "interior_points[3]", "index out of range (allowed: 0..0)");
  ExpectError(path, {"interior_points.name=a"}, "--set interior_points.name=a", "interior_points",
              "is a sequence, so 'name' must be an index");
  ExpectError(path, {"omega..ball=1"}, "--set omega..ball=1", "omega..ball", "empty segment");
  ExpectError(path, {"epsilon"}, "--set epsilon", "", "expected key.path=value");
  ExpectError(path, {"=3"}, "--set =3", "", "expected key.path=value");
}

TEST(Scenario, BadOverrideValuesNameTheOverride) {
  const std::string path = WriteScenario(kGood);
  ExpectError(path, {"epsilon=abc"}, "--set epsilon=abc", "epsilon", "expected a number");
  EXPECT_EQ(std::string(LoadError(path, {"epsilon=abc"})->what()).rfind("--set epsilon=abc: epsilon: expected a number", 0),
            0u);
  ExpectError(path, {"epsilon=-1"}, "--set epsilon=-1", "epsilon", "out of range");
  ExpectError(path, {"epsilon="}, "--set epsilon=", "epsilon", "expected a number, got no value");
  ExpectError(path, {"omega.ball.center=[1,2]"}, "--set omega.ball.center=[1,2]", "omega.ball.center",
              "expected 3 numbers, got 2");
  ExpectError(path, {"strategy.planner=fastest"}, "--set strategy.planner=fastest", "strategy.planner", "not a valid choice");
  ExpectError(path, {"epsilon=[1"}, "--set epsilon=[1", "", "YAML syntax error");
}

TEST(Scenario, ResolvedYamlLoadsBackToTheSameScenario) {
  const std::string text =
      std::string(kGood) + "device: {max_range: 7}\nstrategy: {order_factor: 1.5}\noutput: {dir: there}\n";
  const Scenario a = LoadScenario(WriteScenario(text), {"epsilon=0.1"});
  const Scenario b = LoadScenario(WriteScenario(a.resolved_yaml, "resolved.yaml"));
  EXPECT_EQ(a.resolved_yaml, b.resolved_yaml);
  EXPECT_EQ(a.output_dir, b.output_dir);
  EXPECT_EQ(b.probe.epsilon, 0.1);
  EXPECT_EQ(b.name, a.name);
}

// Every shipped scenario loads, compiles, has its interior points inside the object and its surface strictly
// inside Omega (f > 0 on a dense set of Omega's boundary points; a necessary condition of assumption A2).
TEST(Scenario, ShippedScenariosLoad) {
  const fs::path dir = fs::path(SHAPEPROBE_SOURCE_DIR) / "scenarios";
  std::set<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".yaml") continue;
    SCOPED_TRACE(entry.path().string());
    Scenario s;
    ASSERT_NO_THROW(s = LoadScenario(entry.path().string())) << entry.path();
    names.insert(entry.path().stem().string());
    // The resolved scenario (metrics.json, the viewer's source for the object) loads back to itself.
    Scenario again;
    ASSERT_NO_THROW(again = LoadScenario(WriteScenario(s.resolved_yaml, "resolved_" + entry.path().filename().string())))
        << s.resolved_yaml;
    EXPECT_EQ(again.resolved_yaml, s.resolved_yaml);
    EXPECT_NO_THROW(s.probe.Validate());
    if (s.world.type != WorldSpec::Type::kAnalytic) continue;
    const auto shape = ImplicitShape::Compile(s.world.shape);
    for (const auto& p : s.probe.interior_points)
      EXPECT_LT(shape->Value(p.point), 0.0) << p.name << " is not inside the object";
    // Fibonacci sphere directions, projected onto Omega's boundary.
    constexpr int kDirections = 4000;
    const double golden = M_PI * (3.0 - std::sqrt(5.0));
    const Omega& omega = s.probe.omega;
    for (int i = 0; i < kDirections; ++i) {
      const double z = 1.0 - 2.0 * (i + 0.5) / kDirections;
      const double r = std::sqrt(1.0 - z * z);
      const Vec3 d(r * std::cos(golden * i), r * std::sin(golden * i), z);
      Vec3 q;
      if (omega.kind == Omega::Kind::kBall) {
        q = omega.center + omega.radius * d;
      } else {
        const double t = (omega.half_extent.array() / d.array().abs()).minCoeff();
        q = omega.center + t * d;
      }
      ASSERT_GT(shape->Value(q), 0.0) << "the object reaches Omega's boundary at " << q.transpose();
    }
  }
  for (const char* expected :
       {"default", "sphere", "ellipsoid", "torus", "two_spheres", "genus2", "tanglecube", "chair", "blobby"})
    EXPECT_EQ(names.count(expected), 1u) << expected;
}

}  // namespace
}  // namespace shapeprobe::sim
