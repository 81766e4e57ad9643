// Runs the built `shapeprobe` binary and checks its exit codes, messages and run directories.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace {

namespace fs = std::filesystem;

const std::string kBinary = std::string(SHAPEPROBE_BINARY_DIR) + "/apps/shapeprobe";
const fs::path kScenarios = fs::path(SHAPEPROBE_SOURCE_DIR) / "scenarios";

struct Outcome {
  int code = -1;
  std::string output;  // stdout and stderr
};

fs::path TestDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  fs::path dir = fs::path(::testing::TempDir()) / ("shapeprobe_cli_test_" + std::to_string(getpid())) /
                 (std::string(info->test_suite_name()) + "." + info->name());
  fs::create_directories(dir);
  return dir;
}

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Runs `shapeprobe ARGS` in the test's folder (so default outputs land there), with `env` (NAME=value ...)
// added to its environment.
Outcome Shapeprobe(const std::string& args, const std::string& env = "") {
  const std::string command =
      "cd " + Quote(TestDir().string()) + " && " + env + " " + Quote(kBinary) + " " + args + " 2>&1";
  Outcome o;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return o;
  std::array<char, 4096> buffer;
  size_t n;
  while ((n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) o.output.append(buffer.data(), n);
  const int status = pclose(pipe);
  o.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return o;
}

std::string Scenario(const char* name) { return Quote((kScenarios / name).string()); }

std::string WriteFile(const fs::path& path, const std::string& text) {
  std::ofstream(path) << text;
  return path.string();
}

std::string ReadAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

nlohmann::json Metrics(const fs::path& dir) { return nlohmann::json::parse(ReadAll(dir / "metrics.json")); }

bool Contains(const std::string& text, const std::string& fragment) { return text.find(fragment) != std::string::npos; }

TEST(Cli, BinaryExists) { ASSERT_TRUE(fs::is_regular_file(kBinary)) << kBinary; }

TEST(Cli, HelpExitsZeroAndListsExitCodes) {
  // Each lists its own codes: the run's budgets, faults and signals; the tools' three.
  for (const auto& [args, code] : std::vector<std::pair<const char*, const char*>>{
           {"--help", "3    run: budget exhausted"},
           {"--help", "130  run, bench: interrupted by Ctrl-C or SIGTERM"},
           {"--help", "5    bench: --check failed"},
           {"run --help", "3    budget exhausted"},
           {"run --help", "130  interrupted by Ctrl-C or SIGTERM"},
           {"validate --help", "0  the scenario is valid"},
           {"render --help", "0  the images are written"},
           {"render --help", "2  invalid input: not a run directory"},
           {"compare --help", "0  the distances are printed"},
           {"view --help", "no display"},
           {"bench --help", "5    --check failed"},
           {"bench --help", "130  interrupted by Ctrl-C or SIGTERM"}}) {
    const Outcome o = Shapeprobe(args);
    EXPECT_EQ(o.code, 0) << args << "\n" << o.output;
    EXPECT_TRUE(Contains(o.output, "Exit codes:")) << args << "\n" << o.output;
    EXPECT_TRUE(Contains(o.output, code)) << args << "\n" << o.output;
  }
  EXPECT_FALSE(Contains(Shapeprobe("render --help").output, "budget exhausted")) << "not render's";
  EXPECT_FALSE(Contains(Shapeprobe("compare --help").output, "validate")) << "each tool its own codes";
  EXPECT_TRUE(Contains(Shapeprobe("--help").output, "validate")) << "validate is listed";
  EXPECT_TRUE(Contains(Shapeprobe("run --help").output, "--set")) << "run documents --set";
  EXPECT_TRUE(Contains(Shapeprobe("run --help").output, "--out")) << "run documents --out";
}

TEST(Cli, BadUsageExitsTwo) {
  EXPECT_EQ(Shapeprobe("").code, 2);
  const Outcome unknown = Shapeprobe("frobnicate");
  EXPECT_EQ(unknown.code, 2);
  EXPECT_TRUE(Contains(unknown.output, "unknown subcommand 'frobnicate' (allowed: run, validate")) << unknown.output;
  const Outcome folder = Shapeprobe("validate /tmp");
  EXPECT_EQ(folder.code, 2);
  EXPECT_TRUE(Contains(folder.output, "/tmp: is a folder, not a YAML file")) << folder.output;
  EXPECT_EQ(Shapeprobe("frobnicate").code, 2);
  EXPECT_EQ(Shapeprobe("run").code, 2);
  EXPECT_EQ(Shapeprobe("run " + Scenario("sphere.yaml") + " --no-such-flag").code, 2);
  const Outcome missing = Shapeprobe("validate /no/such/file.yaml");
  EXPECT_EQ(missing.code, 2);
  EXPECT_TRUE(Contains(missing.output, "/no/such/file.yaml: cannot open the file")) << missing.output;
  // A flag takes no value: --print=3 was read as true.
  const Outcome flag = Shapeprobe("validate " + Scenario("sphere.yaml") + " --print=3");
  EXPECT_EQ(flag.code, 2) << flag.output;
  EXPECT_TRUE(Contains(flag.output, "--print=3: --print is a flag and takes no value")) << flag.output;
  EXPECT_EQ(Shapeprobe("render /tmp --out /tmp --no-scene=1").code, 2);
  const Outcome empty_out = Shapeprobe("run " + Scenario("sphere.yaml") + " --out ''");
  EXPECT_EQ(empty_out.code, 2);
  EXPECT_TRUE(Contains(empty_out.output, "--out: an empty folder name")) << empty_out.output;
  const Outcome layers = Shapeprobe("render /tmp --out /tmp --layers facets,mesh");
  EXPECT_EQ(layers.code, 2);
  EXPECT_TRUE(Contains(layers.output, "--layers facets,mesh: expected all or a comma-separated list of gantry, beam"))
      << layers.output;
}

TEST(Cli, ValidateAcceptsEveryShippedScenario) {
  for (const auto& entry : fs::directory_iterator(kScenarios)) {
    if (entry.path().extension() != ".yaml") continue;
    const Outcome o = Shapeprobe("validate " + Quote(entry.path().string()));
    EXPECT_EQ(o.code, 0) << entry.path() << "\n" << o.output;
    EXPECT_TRUE(Contains(o.output, ": valid (")) << o.output;
  }
}

TEST(Cli, BadScenarioExitsTwoWithPosition) {
  const std::string path = WriteFile(TestDir() / "bad.yaml",
                                     "world: {shape: {expr: \"x^2+y^2+z^2-1\"}}\n"
                                     "omega: {ball: {center: [0, 0, 0], radius: 2}}\n"
                                     "interior_points: [{name: ball, point: [0, 0, 0]}]\n"
                                     "epsilon: -1\n"
                                     "epsilon_s: 1\n");
  for (const char* command : {"validate ", "run "}) {
    const Outcome o = Shapeprobe(command + Quote(path));
    EXPECT_EQ(o.code, 2) << o.output;
    EXPECT_TRUE(Contains(o.output, path + ":4:10: epsilon: -1 is out of range (allowed: a number > 0)")) << o.output;
  }
  EXPECT_FALSE(fs::exists(TestDir() / "runs")) << "an invalid scenario writes nothing";

  const std::string formula = WriteFile(TestDir() / "formula.yaml",
                                        "world: {shape: {expr: \"x^2+y^2+w^2-1\"}}\n"
                                        "omega: {ball: {center: [0, 0, 0], radius: 2}}\n"
                                        "interior_points: [{name: ball, point: [0, 0, 0]}]\n"
                                        "epsilon: 0.5\n"
                                        "epsilon_s: 1\n");
  const Outcome o = Shapeprobe("validate " + Quote(formula));
  EXPECT_EQ(o.code, 2) << o.output;
  EXPECT_TRUE(Contains(o.output, formula + ":1:16: expression \"x^2+y^2+w^2-1\"")) << o.output;
}

TEST(Cli, BadOverridePathExitsTwo) {
  const Outcome o = Shapeprobe("validate " + Scenario("sphere.yaml") + " --set budgets.max_sample=3");
  EXPECT_EQ(o.code, 2) << o.output;
  EXPECT_TRUE(Contains(o.output, "--set budgets.max_sample=3: budgets.max_sample: unknown key")) << o.output;
  const Outcome index = Shapeprobe("run " + Scenario("sphere.yaml") + " --set 'interior_points[4].point=[0,0,0]'");
  EXPECT_EQ(index.code, 2) << index.output;
  EXPECT_TRUE(Contains(index.output, "--set interior_points[4].point=[0,0,0]: interior_points[4]: index out of range"))
      << index.output;
}

TEST(Cli, BadOverrideValueExitsTwo) {
  const Outcome o = Shapeprobe("run " + Scenario("sphere.yaml") + " --set epsilon=abc");
  EXPECT_EQ(o.code, 2) << o.output;
  EXPECT_TRUE(Contains(o.output, "--set epsilon=abc: epsilon: expected a number")) << o.output;
  const Outcome range = Shapeprobe("validate " + Scenario("torus.yaml") + " --set omega.ball.radius=-2");
  EXPECT_EQ(range.code, 2) << range.output;
  EXPECT_TRUE(Contains(range.output, "--set omega.ball.radius=-2: omega.ball.radius: -2 is out of range")) << range.output;
}

TEST(Cli, GoodOverridesAreApplied) {
  const Outcome o = Shapeprobe("validate --print " + Scenario("torus.yaml") +
                               " --set epsilon=0.2 --set budgets.max_probes=50 --set strategy.planner=shortest_known_free");
  EXPECT_EQ(o.code, 0) << o.output;
  EXPECT_TRUE(Contains(o.output, "epsilon: 0.2\n")) << o.output;
  EXPECT_TRUE(Contains(o.output, "max_probes: 50\n")) << o.output;
  EXPECT_TRUE(Contains(o.output, "planner: \"shortest_known_free\"")) << o.output;
}

// `validate --print`'s stdout is the resolved scenario alone: it loads again (the verdict goes to stderr).
TEST(Cli, ValidatePrintWritesAScenarioThatLoadsAgain) {
  const Outcome print = Shapeprobe("validate --print " + Scenario("torus.yaml") +
                                   " --set epsilon=0.2 > resolved.yaml 2> verdict.txt; echo");
  EXPECT_TRUE(Contains(ReadAll(TestDir() / "verdict.txt"), "valid (torus")) << print.output;
  EXPECT_FALSE(Contains(ReadAll(TestDir() / "resolved.yaml"), "valid (torus"));
  const Outcome again = Shapeprobe("validate resolved.yaml");
  EXPECT_EQ(again.code, 0) << again.output;
  EXPECT_TRUE(Contains(again.output, "epsilon 0.2")) << again.output;
}

TEST(Cli, SmallRunConvergesAndWritesTheRunDirectory) {
  const fs::path out = TestDir() / "out";
  const Outcome o = Shapeprobe("run " + Scenario("sphere.yaml") + " --set epsilon=0.5 --set seed=7 --out " +
                               Quote(out.string()));
  ASSERT_EQ(o.code, 0) << o.output;
  EXPECT_TRUE(Contains(o.output, "seed 7")) << o.output;
  EXPECT_TRUE(Contains(o.output, "== sphere: converged ==")) << o.output;
  EXPECT_TRUE(Contains(o.output, "output         " + out.string())) << o.output;
  for (const char* f : {"mesh.ply", "mesh.off", "samples.xyz", "metrics.json", "trajectory.jsonl"})
    EXPECT_TRUE(fs::is_regular_file(out / f)) << f;
  const auto m = Metrics(out);
  EXPECT_EQ(m["status"], "converged");
  EXPECT_EQ(m["partial"], false);
  EXPECT_EQ(m["seed"], 7);
  EXPECT_EQ(m["scenario"]["epsilon"], 0.5);
  EXPECT_EQ(m["scenario"]["output"]["dir"], out.string());
  EXPECT_GT(m["samples"].get<int>(), 4);
  EXPECT_GT(m["facets"].get<int>(), 4);
  EXPECT_EQ(m["topology"]["closed_manifold"], true);
  EXPECT_TRUE(Contains(o.output, "mesh           closed 2-manifold, oriented, 1 component\n")) << o.output;
  EXPECT_TRUE(Contains(ReadAll(out / "mesh.ply"), "element face " + std::to_string(m["facets"].get<int>())));
  const std::string trajectory = ReadAll(out / "trajectory.jsonl");
  EXPECT_TRUE(Contains(trajectory, "{\"kind\":\"probe\""));
  // Written as the run went: every event, one line each.
  EXPECT_EQ(m["trajectory_events"].get<int64_t>(), std::count(trajectory.begin(), trajectory.end(), '\n'));
  EXPECT_EQ(m["stray_hits"], 0);
  EXPECT_FALSE(Contains(o.output, "warning")) << o.output;
}

// Two spheres and one interior point: the run meshes one and says "1/1 meshed"; the rays that hit the other are
// far from every sample, and the summary says so (it said nothing).
TEST(Cli, RayHitsFarFromEverySampleAreWarnedOf) {
  const std::string path = WriteFile(TestDir() / "twoone.yaml",
                                     "world: {shape: {expr: \"((x-0.8)^2+y^2+z^2-0.25)*((x+0.8)^2+y^2+z^2-0.25)\"}}\n"
                                     "omega: {ball: {center: [0, 0, 0], radius: 1.5}}\n"
                                     "interior_points: [{name: right, point: [0.8, 0, 0]}]\n"
                                     "epsilon: 0.2\n"
                                     "epsilon_s: 0.3\n");
  const fs::path out = TestDir() / "twoone";
  const Outcome o = Shapeprobe("run " + Quote(path) + " --out " + Quote(out.string()));
  ASSERT_EQ(o.code, 0) << o.output;
  EXPECT_TRUE(Contains(o.output, "components     1/1 meshed (right genus 0)")) << o.output;
  EXPECT_TRUE(Contains(o.output, "ray hits lie farther than 0.4 m (2 epsilon) from every sample")) << o.output;
  EXPECT_GT(Metrics(out)["stray_hits"].get<int>(), 0);
  const Outcome both = Shapeprobe("run " + Quote(path) +
                                  " --set 'interior_points=[{name: right, point: [0.8, 0, 0]}, {name: left, point: "
                                  "[-0.8, 0, 0]}]' --out " +
                                  Quote((TestDir() / "both").string()));
  ASSERT_EQ(both.code, 0) << both.output;
  EXPECT_EQ(Metrics(TestDir() / "both")["stray_hits"], 0) << both.output;
}

// A run the prober rejects before any move or ray (the device's range is shorter than the standoff shell's
// diameter) writes nothing: no run directory appears, and an earlier run's files in one stay as they were.
// An output folder that cannot be made (a path under a regular file) is bad input, named before any work.
TEST(Cli, AnUnusableOutputFolderIsInvalidInputBeforeAnyWork) {
  WriteFile(TestDir() / "afile", "not a folder");
  const Outcome run = Shapeprobe("run " + Scenario("sphere.yaml") + " --set epsilon=0.5 --out afile/x");
  EXPECT_EQ(run.code, 2) << run.output;
  EXPECT_TRUE(Contains(run.output, "cannot write the run directory")) << run.output;
  const std::string suite = Quote((fs::path(SHAPEPROBE_SOURCE_DIR) / "bench" / "ci_suite.yaml").string());
  const Outcome bench = Shapeprobe("bench " + suite + " --out afile/x");
  EXPECT_EQ(bench.code, 2) << bench.output;
  EXPECT_TRUE(Contains(bench.output, "--out afile/x: cannot create or write the output folder")) << bench.output;
  EXPECT_FALSE(Contains(bench.output, "samples")) << "no entry ran: " << bench.output;
  const Outcome update = Shapeprobe("bench " + suite + " --out out --update-baseline afile/b.json");
  EXPECT_EQ(update.code, 2) << update.output;
  EXPECT_TRUE(Contains(update.output, "is not a writable folder")) << update.output;
  fs::create_directories(TestDir() / "afolder");
  const Outcome folder = Shapeprobe("bench " + suite + " --out out --update-baseline afolder");
  EXPECT_EQ(folder.code, 2) << folder.output;
  EXPECT_TRUE(Contains(folder.output, "afolder: is a folder, not a file")) << folder.output;
}

// compare: a reconstruction against itself is at distance 0; a reference 100 times its size is named a likely
// --scale mistake before the sampling; a missing mesh is invalid input.
TEST(Cli, CompareMeasuresHausdorffAndWarnsOfAScaleMismatch) {
  const fs::path out = TestDir() / "run";
  ASSERT_EQ(Shapeprobe("run " + Scenario("sphere.yaml") + " --set epsilon=0.5 --out " + Quote(out.string())).code, 0);
  const std::string mesh = Quote((out / "mesh.off").string());
  const Outcome same = Shapeprobe("compare " + Quote(out.string()) + " --mesh " + mesh + " --spacing 0.05");
  EXPECT_EQ(same.code, 0) << same.output;
  const size_t at = same.output.find("two-sided ");
  ASSERT_NE(at, std::string::npos) << same.output;
  EXPECT_LT(std::stod(same.output.substr(at + 10)), 1e-9) << same.output;
  EXPECT_FALSE(Contains(same.output, "warning")) << same.output;
  const Outcome scaled = Shapeprobe("compare " + Quote(out.string()) + " --mesh " + mesh + " --scale 100 --spacing 1");
  EXPECT_EQ(scaled.code, 0) << scaled.output;
  EXPECT_TRUE(Contains(scaled.output, "is --scale right?")) << scaled.output;
  const Outcome missing = Shapeprobe("compare " + Quote(out.string()) + " --mesh nowhere.obj");
  EXPECT_EQ(missing.code, 2) << missing.output;
}

// A spacing far too fine, given or the default of a reference scaled wrongly, is refused before any sampling
// (1e-9 m asked for 3e19 points and never ended), naming --spacing, the spacing that fits and, when the two
// extents differ tenfold, --scale.
TEST(Cli, CompareRefusesASamplingBeyondItsCapAndNamesTheSpacingThatFits) {
  const fs::path out = TestDir() / "run";
  ASSERT_EQ(Shapeprobe("run " + Scenario("sphere.yaml") + " --set epsilon=0.5 --out " + Quote(out.string())).code, 0);
  const std::string mesh = Quote((out / "mesh.off").string());
  const Outcome fine = Shapeprobe("compare " + Quote(out.string()) + " --mesh " + mesh + " --spacing 1e-9");
  EXPECT_EQ(fine.code, 2) << fine.output;
  EXPECT_TRUE(Contains(fine.output, "--spacing 1e-09: about ")) << fine.output;
  EXPECT_TRUE(Contains(fine.output, "more than the 2e+07 allowed: give --spacing ")) << fine.output;
  EXPECT_FALSE(Contains(fine.output, "--scale")) << "the extents agree: " << fine.output;
  EXPECT_FALSE(Contains(fine.output, "sampling about")) << fine.output;
  // The spacing named fits: the two areas / spacing^2 within the cap, and not much coarser than needed.
  const size_t at = fine.output.find("give --spacing ");
  ASSERT_NE(at, std::string::npos);
  const double fit = std::stod(fine.output.substr(at + 15));
  // At four times that spacing (a sixteenth of the points, seconds): 2e7 / 16 at most, and the spacing named is
  // rounded up by less than 10 %, so at least 2e7 / 16 / 1.1^2.
  std::ostringstream coarser;
  coarser.precision(17);
  coarser << 4.0 * fit;
  const Outcome same = Shapeprobe("compare " + Quote(out.string()) + " --mesh " + mesh + " --spacing " + coarser.str());
  EXPECT_EQ(same.code, 0) << same.output;
  const size_t sampling = same.output.find("sampling about ");
  ASSERT_NE(sampling, std::string::npos) << same.output;
  const double points = std::stod(same.output.substr(sampling + 15));
  EXPECT_LE(points, 2e7 / 16 * 1.01) << same.output;  // 1.01: the printed estimate's 3 digits
  EXPECT_GE(points, 2e7 / 16 / 1.21) << same.output;

  const Outcome scaled = Shapeprobe("compare " + Quote(out.string()) + " --mesh " + mesh + " --scale 0.001");
  EXPECT_EQ(scaled.code, 2) << scaled.output;
  EXPECT_TRUE(Contains(scaled.output, "--spacing (default: the reference's diagonal / 1000 = ")) << scaled.output;
  EXPECT_TRUE(Contains(scaled.output, "or check --scale: the reconstruction spans")) << scaled.output;
  EXPECT_TRUE(Contains(Shapeprobe("compare --help").output, "At most 2e+07 points"));
}

// A folder without mesh.off is not a run directory (as render says), not a file that cannot be opened.
TEST(Cli, CompareNamesAFolderThatIsNotARunDirectory) {
  fs::create_directories(TestDir() / "photos");
  WriteFile(TestDir() / "reference.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  const Outcome o = Shapeprobe("compare photos --mesh reference.off");
  EXPECT_EQ(o.code, 2) << o.output;
  EXPECT_TRUE(Contains(o.output, "photos/mesh.off: missing; this is not a run directory (expected mesh.off")) << o.output;
  EXPECT_FALSE(Contains(o.output, "cannot open")) << o.output;
  const Outcome none = Shapeprobe("compare nowhere --mesh reference.off");
  EXPECT_EQ(none.code, 2) << none.output;
  EXPECT_TRUE(Contains(none.output, "nowhere: no such run directory")) << none.output;
}

TEST(Cli, ARunRejectedBeforeProbingLeavesNothing) {
  const fs::path out = TestDir() / "rejected";
  const std::string rejected =
      "run " + Scenario("sphere.yaml") + " --set device.max_range=0.5 --out " + Quote(out.string());
  const Outcome o = Shapeprobe(rejected);
  EXPECT_EQ(o.code, 2) << o.output;
  // Found when the scenario loads (it was the prober's "invalid input" after validate had passed it).
  EXPECT_TRUE(Contains(o.output, "--set device.max_range=0.5: device.max_range: 0.5 m is shorter than the standoff "
                                 "shell's diameter"))
      << o.output;
  EXPECT_EQ(Shapeprobe("validate " + Scenario("sphere.yaml") + " --set device.max_range=0.5").code, 2);
  EXPECT_FALSE(fs::exists(out)) << o.output;

  ASSERT_EQ(Shapeprobe("run " + Scenario("sphere.yaml") + " --set epsilon=0.5 --out " + Quote(out.string())).code, 0);
  const std::string metrics = ReadAll(out / "metrics.json"), samples = ReadAll(out / "samples.xyz");
  EXPECT_EQ(Shapeprobe(rejected).code, 2);
  EXPECT_EQ(ReadAll(out / "metrics.json"), metrics);
  EXPECT_EQ(ReadAll(out / "samples.xyz"), samples);
}

// Two spheres 0.2 apart at epsilon 0.25, seed 24: without the manifold rounds the paper's strategy joins them at
// a vertex, and the summary says so; with them (the default) the summary counts the samples they added.
TEST(Cli, AnOpenOrPinchedMeshIsNamedInTheSummary) {
  const fs::path out = TestDir() / "pinched";
  const std::string args = "run " + Scenario("narrow_gap.yaml") + " --set epsilon=0.25 --set seed=24";
  const Outcome o = Shapeprobe(args + " --set manifold=false --out " + Quote(out.string()));
  ASSERT_EQ(o.code, 0) << o.output;
  EXPECT_EQ(Metrics(out)["topology"]["closed_manifold"], false);
  EXPECT_EQ(Metrics(out)["manifold_rounds"], 0);
  EXPECT_TRUE(Contains(o.output, "mesh           NOT a closed 2-manifold: 0 boundary edges, 0 non-manifold edges, 1 "
                                 "non-manifold vertices")) << o.output;
  EXPECT_TRUE(Contains(o.output, "a smaller one may close it")) << o.output;
  EXPECT_FALSE(Contains(o.output, "  manifold  ")) << o.output;

  const fs::path closed = TestDir() / "closed";
  const Outcome c = Shapeprobe(args + " --out " + Quote(closed.string()));
  ASSERT_EQ(c.code, 0) << c.output;
  EXPECT_EQ(Metrics(closed)["topology"]["closed_manifold"], true);
  EXPECT_GE(Metrics(closed)["manifold_rounds"], 1);
  EXPECT_GE(Metrics(closed)["manifold_samples"], 1);
  EXPECT_TRUE(Contains(c.output, "mesh           closed 2-manifold, oriented, 2 components")) << c.output;
  EXPECT_TRUE(Contains(c.output, "at the facets that kept the mesh from being a closed 2-manifold")) << c.output;
}

// Line casts apply to a head too (issue 9): the run takes them, and no note says otherwise.
TEST(Cli, LineCastsApplyToAHead) {
  const std::string args = "run " + Scenario("sphere.yaml") +
                           " --set epsilon=0.5 --set strategy.planner=shortest_known_free --set device.head_radius=0.01";
  const Outcome line = Shapeprobe(args + " --set strategy.cast_from=line --out " + Quote((TestDir() / "l").string()));
  ASSERT_EQ(line.code, 0) << line.output;
  EXPECT_FALSE(Contains(line.output, "note:")) << line.output;
  const Outcome vertex = Shapeprobe(args + " --out " + Quote((TestDir() / "v").string()));
  ASSERT_EQ(vertex.code, 0) << vertex.output;
  EXPECT_TRUE(Metrics(TestDir() / "l").contains("shortcuts"));
  EXPECT_NE(Metrics(TestDir() / "l")["probes"], Metrics(TestDir() / "v")["probes"]);
}

TEST(Cli, DefaultOutputIsRunsNameInTheWorkingFolder) {
  const Outcome o = Shapeprobe("run " + Scenario("sphere.yaml") + " --set epsilon=0.5 --set name=tiny");
  ASSERT_EQ(o.code, 0) << o.output;
  EXPECT_TRUE(fs::is_regular_file(TestDir() / "runs" / "tiny" / "metrics.json")) << o.output;
}

// Also across the heap's page size: the second run keeps 4 KB pages (sim/huge_pages.h), and the summary says
// which the run had (huge ones wherever the kernel offers transparent huge pages).
TEST(Cli, RunsAreDeterministic) {
  const fs::path a = TestDir() / "a", b = TestDir() / "b";
  const Outcome first = Shapeprobe("run " + Scenario("torus.yaml") + " --set epsilon=0.4 --out " + Quote(a.string()),
                                   "GLIBC_TUNABLES= SHAPEPROBE_HUGE_PAGES=1");
  ASSERT_EQ(first.code, 0) << first.output;
  const Outcome second = Shapeprobe("run " + Scenario("torus.yaml") + " --set epsilon=0.4 --out " + Quote(b.string()),
                                    "SHAPEPROBE_HUGE_PAGES=0");
  ASSERT_EQ(second.code, 0) << second.output;
  EXPECT_TRUE(Contains(second.output, "heap on 4 KB pages")) << second.output;
  std::ifstream thp("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string mode;
  const bool offered = std::getline(thp, mode) && !Contains(mode, "[never]");
  EXPECT_TRUE(Contains(first.output, offered ? "heap on huge pages" : "heap on 4 KB pages")) << first.output;
  for (const char* f : {"mesh.ply", "samples.xyz", "trajectory.jsonl"})
    EXPECT_EQ(ReadAll(a / f), ReadAll(b / f)) << f;
  auto ma = Metrics(a), mb = Metrics(b);
  for (const char* key : {"samples", "facets", "probes", "probe_requests", "displacement", "voronoi_vertices_created",
                          "final_edges"})
    EXPECT_EQ(ma[key], mb[key]) << key;
}

// A MuJoCo world tessellated from its formula: the tessellation, hence the world, the run and its outputs, must
// not depend on where the heap puts things (CGAL's surface mesher once ordered its sets of handles by
// address, and mujoco_torus gave a different run every time). Two processes, one with its heap on huge pages
// and one without, under a sample budget (exit 3, partial outputs).
TEST(Cli, TessellatedMujocoRunsAreDeterministic) {
  const fs::path a = TestDir() / "a", b = TestDir() / "b";
  const std::string args = "run " + Scenario("mujoco_torus.yaml") +
                           " --set epsilon=0.03"
                           " --set budgets.max_samples=60 --out ";
  const Outcome first = Shapeprobe(args + Quote(a.string()), "GLIBC_TUNABLES= SHAPEPROBE_HUGE_PAGES=1");
  ASSERT_EQ(first.code, 3) << first.output;
  const Outcome second = Shapeprobe(args + Quote(b.string()), "SHAPEPROBE_HUGE_PAGES=0");
  ASSERT_EQ(second.code, 3) << second.output;
  for (const char* f : {"mesh.ply", "samples.xyz", "trajectory.jsonl"})
    EXPECT_EQ(ReadAll(a / f), ReadAll(b / f)) << f;
  auto ma = Metrics(a), mb = Metrics(b);
  EXPECT_EQ(ma["samples"], 60);
  for (const char* key : {"samples", "facets", "probes", "probe_requests", "displacement", "voronoi_vertices_created"})
    EXPECT_EQ(ma[key], mb[key]) << key;
  EXPECT_EQ(ma["device_report"]["mujoco.collision_tolerance"], mb["device_report"]["mujoco.collision_tolerance"]);
  EXPECT_EQ(ma["device_report"]["mujoco.contacts"], 0);
}

TEST(Cli, BudgetLimitedRunExitsThreeWithPartialOutputs) {
  const fs::path out = TestDir() / "budget";
  const Outcome o = Shapeprobe("run " + Scenario("sphere.yaml") + " --set epsilon=0.5 --set budgets.max_samples=8 --out " +
                               Quote(out.string()));
  EXPECT_EQ(o.code, 3) << o.output;
  EXPECT_TRUE(Contains(o.output, "budget_exhausted (partial)")) << o.output;
  const auto m = Metrics(out);
  EXPECT_EQ(m["status"], "budget_exhausted");
  EXPECT_EQ(m["partial"], true);
  EXPECT_LE(m["samples"].get<int>(), 8);
  for (const char* f : {"mesh.ply", "mesh.off", "samples.xyz", "trajectory.jsonl"})
    EXPECT_TRUE(fs::is_regular_file(out / f)) << f;
}

TEST(Cli, DeviceFaultExitsFourWithPartialOutputs) {
  // A head of radius 0.3 cannot follow the free paths of a point probe: a move touches the sphere.
  const fs::path out = TestDir() / "fault";
  const Outcome o = Shapeprobe("run " + Scenario("sphere.yaml") + " --set epsilon=0.5 --set device.head_radius=0.3 --out " +
                               Quote(out.string()));
  EXPECT_EQ(o.code, 4) << o.output;
  const auto m = Metrics(out);
  EXPECT_EQ(m["status"], "device_fault");
  EXPECT_EQ(m["partial"], true);
  EXPECT_FALSE(m["message"].get<std::string>().empty());
}

// An internal error inside the core (injected: SHAPEPROBE_FAIL_AFTER_EVENTS) writes the trajectory so far, its
// samples, rays and motion, marked partial, exit 1; the directory still replays (view and render load it).
TEST(Cli, AnInternalErrorWritesTheTrajectorySoFarAndItReplays) {
  const fs::path out = TestDir() / "fault";
  const Outcome o = Shapeprobe("run " + Scenario("sphere.yaml") + " --set epsilon=0.2 --out " + Quote(out.string()),
                               "SHAPEPROBE_FAIL_AFTER_EVENTS=1500");
  EXPECT_EQ(o.code, 1) << o.output;
  EXPECT_TRUE(Contains(o.output, "internal error: fault injected at trajectory event 1500")) << o.output;
  // The summary says what it has: the trajectory's samples, rays and motion, no facets, requests or time split.
  EXPECT_TRUE(Contains(o.output, "the samples, rays and motion are the trajectory's so far, no mesh")) << o.output;
  EXPECT_FALSE(Contains(o.output, "requests")) << o.output;
  EXPECT_FALSE(Contains(o.output, "facets   ")) << o.output;
  const auto m = Metrics(out);
  EXPECT_EQ(m["status"], "internal_error");
  EXPECT_EQ(m["partial"], true);
  EXPECT_EQ(m["partial_outputs"], "trajectory");
  EXPECT_EQ(m["trajectory_events"], 1499);
  const std::string trajectory = ReadAll(out / "trajectory.jsonl"), xyz = ReadAll(out / "samples.xyz");
  EXPECT_EQ(std::count(trajectory.begin(), trajectory.end(), '\n'), 1499);
  const int64_t samples = m["samples"].get<int64_t>();
  EXPECT_GT(samples, 3);
  EXPECT_EQ(static_cast<int64_t>(std::count(xyz.begin(), xyz.end(), '\n')), samples);
  EXPECT_GT(m["probes"].get<int64_t>(), 0);
  const Outcome r = Shapeprobe("render " + Quote(out.string()) + " --out " + Quote((TestDir() / "fault_frames").string()) +
                               " --sheet 1");
  EXPECT_EQ(r.code, 0) << r.output;
}

// Starts `run` on the torus at epsilon 0.02 (minutes), sends `signals` 20 ms apart once it probes, and
// returns its output and wait status.
std::pair<std::string, int> RunAndSignal(const fs::path& out, const std::vector<int>& signals) {
  const std::string scenario = (kScenarios / "torus.yaml").string();
  int fds[2];
  if (pipe(fds) != 0) throw std::runtime_error("pipe failed");
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    dup2(fds[1], STDOUT_FILENO);
    dup2(fds[1], STDERR_FILENO);
    close(fds[0]);
    close(fds[1]);
    // epsilon 0.02 takes minutes: the run is certainly still probing when the signal arrives.
    execl(kBinary.c_str(), kBinary.c_str(), "run", scenario.c_str(), "--set", "epsilon=0.02", "--out", out.c_str(),
          static_cast<char*>(nullptr));
    _exit(127);
  }
  close(fds[1]);
  FILE* child = fdopen(fds[0], "r");
  if (child == nullptr) throw std::runtime_error("fdopen failed");
  std::string output;
  char line[4096];
  bool signalled = false;
  while (std::fgets(line, sizeof line, child) != nullptr) {
    output += line;
    // The first progress line comes from inside the core, after the SIGINT handler is installed.
    if (!signalled && Contains(line, "bad balls")) {
      for (size_t k = 0; k < signals.size(); ++k) {
        if (k > 0) usleep(20000);  // two deliveries, not one signal pending twice
        kill(pid, signals[k]);
      }
      signalled = true;
    }
  }
  std::fclose(child);
  int status = 0;
  EXPECT_EQ(waitpid(pid, &status, 0), pid);
  EXPECT_TRUE(signalled) << output;
  return {output, status};
}

// `signals`: see RunAndSignal (timeout(1) sends its signal to the command and then to the command's process
// group: twice at once).
void InterruptAndCheckPartialOutputs(const fs::path& out, const std::vector<int>& signals, const char* message) {
  const auto [output, status] = RunAndSignal(out, signals);
  ASSERT_TRUE(WIFEXITED(status)) << output;
  EXPECT_EQ(WEXITSTATUS(status), 130) << output;
  EXPECT_TRUE(Contains(output, "interrupted (partial)")) << output;
  EXPECT_TRUE(Contains(output, message)) << output;
  const auto m = Metrics(out);
  EXPECT_EQ(m["status"], "interrupted");
  EXPECT_EQ(m["partial"], true);
  EXPECT_GT(m["probes"].get<int>(), 0);
  EXPECT_GT(m["displacement"]["total"].get<double>(), 0.0);
  EXPECT_TRUE(Contains(ReadAll(out / "trajectory.jsonl"), "{\"kind\":\"probe\""));
  // Stopped between two steps: the samples and Del^v so far are written, not only the trajectory.
  EXPECT_EQ(m["partial_outputs"], "prober");
  const int64_t samples = m["samples"].get<int64_t>();
  EXPECT_GT(samples, 10);
  const std::string xyz = ReadAll(out / "samples.xyz");
  EXPECT_EQ(static_cast<int64_t>(std::count(xyz.begin(), xyz.end(), '\n')), samples);
  EXPECT_GT(m["facets"].get<int64_t>(), 0);
  EXPECT_TRUE(Contains(output, "the samples and mesh are those so far")) << output;
  EXPECT_TRUE(Contains(ReadAll(out / "trajectory.jsonl"), "{\"kind\":\"sample\""));
}

// A new run removes an earlier run's files before it starts (its trajectory is written as it goes), so one
// killed outright leaves no stale metrics.json beside its own trajectory, and the folder's other files alone.
TEST(Cli, ARunKilledOutrightLeavesNoEarlierRunsMetrics) {
  const fs::path out = TestDir() / "killed";
  ASSERT_EQ(Shapeprobe("run " + Scenario("sphere.yaml") + " --set epsilon=0.5 --out " + Quote(out.string())).code, 0);
  std::ofstream(out / "notes.txt") << "mine";
  const auto [output, status] = RunAndSignal(out, {SIGKILL});
  ASSERT_TRUE(WIFSIGNALED(status)) << output;
  EXPECT_FALSE(fs::exists(out / "metrics.json")) << output;
  EXPECT_FALSE(fs::exists(out / "samples.xyz")) << output;
  EXPECT_TRUE(Contains(ReadAll(out / "trajectory.jsonl"), "{\"kind\":\"probe\"")) << output;
  EXPECT_EQ(ReadAll(out / "notes.txt"), "mine");
}

TEST(Cli, CtrlCWritesPartialOutputsAndExits130) {
  const fs::path out = TestDir() / "interrupted";
  InterruptAndCheckPartialOutputs(out, {SIGINT}, "interrupted by Ctrl-C (SIGINT)");
  // The partial run replays: the core is re-run over its log to the end without diverging (no approximation
  // note), and drawn.
  const Outcome r = Shapeprobe("render " + Quote(out.string()) + " --out " + Quote((TestDir() / "frames").string()) +
                               " --sheet 1");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_FALSE(Contains(r.output, "approximated")) << r.output;
  EXPECT_TRUE(Contains(r.output, "re-running the core")) << r.output;
  EXPECT_TRUE(fs::is_regular_file(TestDir() / "frames" / "contact_sheet.png")) << r.output;
}

// timeout(1)'s way: the run died of the second signal before writing anything in about half the tries.
TEST(Cli, AStopSignalledTwiceAtOnceStillWritesThePartialOutputs) {
  InterruptAndCheckPartialOutputs(TestDir() / "twice", {SIGTERM, SIGTERM}, "terminated (SIGTERM)");
}

// The heap-on-huge-pages re-exec (sim/huge_pages.h) keeps the process's name: it showed as `exe` in
// `ps -eo comm`, and `pgrep shapeprobe` found nothing. argv[0] stays as given.
TEST(Cli, TheReExecutedProcessKeepsItsNameAndArgv0) {
  std::string thp;
  std::getline(std::ifstream("/sys/kernel/mm/transparent_hugepage/enabled"), thp);
  const char* wanted = std::getenv("SHAPEPROBE_HUGE_PAGES");
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  // Without transparent huge pages (or with the opt-out, or the tunable already set) there is no re-exec: the
  // name is checked all the same, without waiting for the tunable.
  const bool expect_reexec = !thp.empty() && !Contains(thp, "[never]") &&
                             !(wanted != nullptr && std::string(wanted) == "0") &&
                             !(tunables != nullptr && Contains(tunables, "glibc.malloc.hugetlb"));
  const std::string scenario = (kScenarios / "torus.yaml").string();
  const std::string out = (TestDir() / "named").string();
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const int null = open("/dev/null", O_WRONLY);
    dup2(null, STDOUT_FILENO);
    dup2(null, STDERR_FILENO);
    // epsilon 0.02 takes minutes: the process is alive while it is looked at.
    execl(kBinary.c_str(), kBinary.c_str(), "run", scenario.c_str(), "--set", "epsilon=0.02", "--out", out.c_str(),
          static_cast<char*>(nullptr));
    _exit(127);
  }
  // The re-executed image's environment holds the tunable (setenv before the exec does not show in
  // /proc/PID/environ): only then is the name the re-exec's.
  const fs::path proc = fs::path("/proc") / std::to_string(pid);
  bool reexecuted = false;
  if (!expect_reexec) usleep(200000);  // the process has started
  for (int i = 0; i < 500 && expect_reexec && !reexecuted; ++i) {
    reexecuted = Contains(ReadAll(proc / "environ"), "glibc.malloc.hugetlb=1");
    if (!reexecuted) usleep(10000);
  }
  std::string comm = ReadAll(proc / "comm");
  const std::string cmdline = ReadAll(proc / "cmdline");
  kill(pid, SIGKILL);
  int status = 0;
  EXPECT_EQ(waitpid(pid, &status, 0), pid);
  if (expect_reexec) ASSERT_TRUE(reexecuted) << "no re-exec within 5 s";
  EXPECT_EQ(comm, "shapeprobe\n");
  EXPECT_EQ(cmdline.substr(0, cmdline.find('\0')), kBinary);
}

}  // namespace
