// bench/suite: suite files, the baseline check (issue 8), the reports, and the `shapeprobe bench` command.
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "bench/suite/baseline.h"
#include "bench/suite/report.h"
#include "bench/suite/suite.h"

namespace shapeprobe::bench {
namespace {

namespace fs = std::filesystem;

const fs::path kScenarios = fs::path(SHAPEPROBE_SOURCE_DIR) / "scenarios";
const std::string kBinary = std::string(SHAPEPROBE_BINARY_DIR) + "/apps/shapeprobe";

fs::path TestDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  fs::path dir = fs::path(::testing::TempDir()) / ("shapeprobe_suite_test_" + std::to_string(getpid())) /
                 (std::string(info->test_suite_name()) + "." + info->name());
  fs::create_directories(dir);
  return dir;
}

std::string WriteFile(const fs::path& path, const std::string& text) {
  std::ofstream(path) << text;
  return path.string();
}

std::string ReadAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

bool Contains(const std::string& text, const std::string& fragment) { return text.find(fragment) != std::string::npos; }

/// A tiny suite (each run well under a second): a sphere with the paper's strategy, a torus with nearest +
/// shortest, and two spheres (two components). Scenario paths are absolute.
std::string TinySuiteYaml() {
  const std::string s = kScenarios.string();
  return "name: tiny\n"
         "entries:\n"
         "  - {name: sphere_0.3, scenario: " + s + "/sphere.yaml, overrides: [epsilon=0.3]}\n"
         "  - name: torus_0.25_ns\n"
         "    scenario: " + s + "/torus.yaml\n"
         "    overrides: [epsilon=0.25]\n"
         "    strategy: {order: nearest_within_factor, planner: shortest_known_free}\n"
         "  - {name: two_spheres_0.25, scenario: " + s + "/two_spheres.yaml, overrides: [epsilon=0.25]}\n";
}

/// The tiny suite's result and its baseline, computed once (the runs are deterministic).
struct Tiny {
  Suite suite;
  SuiteResult result;
  Baseline baseline;
};
const Tiny& TinyRun() {
  static const Tiny tiny = [] {
    const fs::path dir = fs::path(::testing::TempDir()) / ("shapeprobe_suite_tiny_" + std::to_string(getpid()));
    fs::create_directories(dir);
    Tiny t;
    t.suite = LoadSuite(WriteFile(dir / "tiny.yaml", TinySuiteYaml()));
    t.result = RunSuite(t.suite);
    t.baseline = MakeBaseline(t.result, "shapeprobe bench tiny.yaml --update-baseline tiny_baseline.json");
    return t;
  }();
  return tiny;
}

const Difference* Find(const CheckReport& report, const std::string& entry, const std::string& key) {
  for (const Difference& d : report.differences) {
    if (d.entry == entry && d.key == key) return &d;
  }
  return nullptr;
}

BaselineCost& CostOf(BaselineEntry& entry, const std::string& name) {
  for (BaselineCost& c : entry.costs) {
    if (c.name == name) return c;
  }
  ADD_FAILURE() << "no cost " << name;
  static BaselineCost none;
  return none;
}

template <class F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no exception)";
}

// ---------------------------------------------------------------------------------------------------------

TEST(Suite, LoadsEntriesWithOverridesAndStrategy) {
  const Suite& suite = TinyRun().suite;
  EXPECT_EQ(suite.name, "tiny");
  ASSERT_EQ(suite.entries.size(), 3u);
  EXPECT_EQ(suite.entries[1].name, "torus_0.25_ns");
  EXPECT_EQ(suite.entries[1].scenario, (kScenarios / "torus.yaml").lexically_normal().string());
  const std::vector<std::string> expected = {"epsilon=0.25", "strategy.order=nearest_within_factor",
                                             "strategy.planner=shortest_known_free"};
  EXPECT_EQ(suite.entries[1].overrides, expected);
}

TEST(Suite, RunsEveryEntryToConvergenceWithTheRightTopology) {
  const SuiteResult& r = TinyRun().result;
  ASSERT_EQ(r.entries.size(), 3u);
  for (const EntryResult& e : r.entries) {
    EXPECT_EQ(e.status, "converged") << e.name << ": " << e.message;
    EXPECT_TRUE(e.closed) << e.name;
    EXPECT_GT(e.costs.samples, 0) << e.name;
    EXPECT_NEAR(e.costs.displacement_total, e.costs.displacement_detection + e.costs.displacement_positioning,
                1e-9 * e.costs.displacement_total)
        << e.name;
    EXPECT_FALSE(e.robot_time_s.has_value()) << "the analytic world has no robot";
  }
  EXPECT_EQ(r.entries[0].strategy, "paper");
  EXPECT_EQ(r.entries[1].strategy, "nearest_shortest");
  EXPECT_EQ(r.entries[0].genus, std::vector<int>({0}));
  EXPECT_EQ(r.entries[1].genus, std::vector<int>({1}));
  EXPECT_EQ(r.entries[2].genus, std::vector<int>({0, 0}));
}

TEST(Check, CurrentCodePassesItsOwnBaselineAfterAFileRoundTrip) {
  const Tiny& tiny = TinyRun();
  const fs::path path = TestDir() / "baseline.json";
  WriteBaseline(path.string(), tiny.baseline);
  const Baseline read = ReadBaseline(path.string());
  EXPECT_EQ(read.command, tiny.baseline.command);
  ASSERT_EQ(read.entries.size(), tiny.baseline.entries.size());
  for (size_t i = 0; i < read.entries.size(); ++i) {
    ASSERT_EQ(read.entries[i].costs.size(), tiny.baseline.entries[i].costs.size());
    for (size_t c = 0; c < read.entries[i].costs.size(); ++c) {
      EXPECT_EQ(read.entries[i].costs[c].value, tiny.baseline.entries[i].costs[c].value)  // bit for bit
          << read.entries[i].name << " " << read.entries[i].costs[c].name;
    }
  }
  // A second, independent run of the suite: costs are deterministic, so nothing differs at all.
  const SuiteResult again = RunSuite(tiny.suite);
  const CheckReport report = CheckAgainstBaseline(again, read, path.string());
  EXPECT_TRUE(report.passed()) << report.Text();
  EXPECT_TRUE(report.differences.empty()) << report.Text();
  EXPECT_EQ(report.entries_checked, 3u);
  EXPECT_TRUE(Contains(report.Text(), "PASSED")) << report.Text();
}

TEST(Check, WorsenedStrategyFailsWithADiffNamingTheScenarioAndTheCost) {
  const Tiny& tiny = TinyRun();
  SuiteOptions worse;
  worse.test_worsen = true;
  const SuiteResult worsened = RunSuite(tiny.suite, worse);
  const CheckReport report = CheckAgainstBaseline(worsened, tiny.baseline, "tiny_baseline.json");
  const std::string text = report.Text();
  EXPECT_FALSE(report.passed()) << text;
  for (const EntryResult& e : tiny.result.entries) {
    const Difference* d = Find(report, e.name, "displacement.total");
    ASSERT_NE(d, nullptr) << e.name << "\n" << text;
    EXPECT_EQ(d->kind, Difference::Kind::kRegression) << text;
    // The line of the diff names the cost, both values and the relative growth.
    const std::regex line(e.name + " \\([^)]*\\): REGRESSED[\\s\\S]*worse +displacement\\.total +[0-9.]+ -> [0-9.]+ +\\(\\+[0-9.]+%");
    EXPECT_TRUE(std::regex_search(text, line)) << e.name << "\n" << text;
  }
  // The torus entry also loses its strategy: reported as an entry change.
  const Difference* strategy = Find(report, "torus_0.25_ns", "strategy");
  ASSERT_NE(strategy, nullptr) << text;
  EXPECT_EQ(strategy->before, "nearest_shortest");
  EXPECT_EQ(strategy->after, "paper");
  EXPECT_TRUE(Contains(text, "FAILED")) << text;
  EXPECT_TRUE(Contains(text, "--update-baseline tiny_baseline.json")) << text;
}

TEST(Check, TopologyChangeFails) {
  const Tiny& tiny = TinyRun();
  Baseline b = tiny.baseline;
  b.entries[1].genus = {0};     // the torus was a sphere
  b.entries[2].closed = false;  // two spheres had a hole
  const CheckReport report = CheckAgainstBaseline(tiny.result, b);
  EXPECT_FALSE(report.passed());
  const Difference* genus = Find(report, "torus_0.25_ns", "topology.genus");
  ASSERT_NE(genus, nullptr) << report.Text();
  EXPECT_EQ(genus->before, "[0]");
  EXPECT_EQ(genus->after, "[1]");
  ASSERT_NE(Find(report, "two_spheres_0.25", "topology.closed"), nullptr) << report.Text();
  EXPECT_EQ(report.regressions(), 2) << report.Text();
  EXPECT_TRUE(Contains(report.Text(), "torus_0.25_ns (torus, analytic, eps 0.25, nearest_shortest): REGRESSED")) << report.Text();
}

TEST(Check, ImprovementsAreReportedAndPass) {
  const Tiny& tiny = TinyRun();
  Baseline b = tiny.baseline;
  CostOf(b.entries[0], "displacement.positioning").value *= 1.10;  // the baseline was 10% worse
  CostOf(b.entries[0], "probes").value += 7;
  const CheckReport report = CheckAgainstBaseline(tiny.result, b);
  EXPECT_TRUE(report.passed()) << report.Text();
  EXPECT_EQ(report.improvements(), 2) << report.Text();
  const Difference* d = Find(report, "sphere_0.3", "displacement.positioning");
  ASSERT_NE(d, nullptr);
  EXPECT_EQ(d->kind, Difference::Kind::kImprovement);
  EXPECT_TRUE(Contains(report.Text(), "better")) << report.Text();
  EXPECT_TRUE(Contains(report.Text(), "PASSED with improvements")) << report.Text();
}

TEST(Check, ToleranceAbsorbsRoundingButNotOneMoreProbe) {
  const Tiny& tiny = TinyRun();
  // A relative change of 1e-9 in a length is floating-point noise (tolerance 1e-6): passes.
  constexpr double kRoundingNoise = 1e-9;  // [-]
  Baseline noisy = tiny.baseline;
  for (BaselineEntry& e : noisy.entries) CostOf(e, "displacement.total").value *= 1.0 - kRoundingNoise;
  CheckReport report = CheckAgainstBaseline(tiny.result, noisy);
  EXPECT_TRUE(report.passed()) << report.Text();
  EXPECT_TRUE(report.differences.empty()) << report.Text();
  // One probe more than the baseline is a change of the algorithm's decisions: fails.
  Baseline fewer = tiny.baseline;
  CostOf(fewer.entries[2], "probes").value -= 1;
  report = CheckAgainstBaseline(tiny.result, fewer);
  EXPECT_FALSE(report.passed());
  ASSERT_NE(Find(report, "two_spheres_0.25", "probes"), nullptr) << report.Text();
}

TEST(Check, MissingAndExtraEntriesFail) {
  const Tiny& tiny = TinyRun();
  Baseline b = tiny.baseline;
  b.entries.erase(b.entries.begin());  // the suite now runs an entry the baseline lacks
  BaselineEntry ghost = b.entries.back();
  ghost.name = "removed_entry";  // and the baseline has one the suite no longer runs
  b.entries.push_back(ghost);
  const CheckReport report = CheckAgainstBaseline(tiny.result, b);
  EXPECT_FALSE(report.passed());
  ASSERT_NE(Find(report, "sphere_0.3", "entry"), nullptr) << report.Text();
  ASSERT_NE(Find(report, "removed_entry", "entry"), nullptr) << report.Text();
}

TEST(Check, StatusChangeFails) {
  const Tiny& tiny = TinyRun();
  SuiteResult r = tiny.result;
  r.entries[0].status = "budget_exhausted";
  const CheckReport report = CheckAgainstBaseline(r, tiny.baseline);
  EXPECT_FALSE(report.passed());
  ASSERT_NE(Find(report, "sphere_0.3", "status"), nullptr) << report.Text();
}

// A baseline written for another suite: every entry would differ; it is named as such instead.
TEST(Check, ABaselineOfAnotherSuiteIsRefusedNamingBothSuites) {
  const fs::path dir = TestDir();
  const std::string tiny = WriteFile(dir / "tiny.yaml", TinySuiteYaml());
  Baseline b = TinyRun().baseline;
  b.suite = "bench/ci_suite.yaml";
  const std::string error = ErrorOf([&] { CheckBaselineSuite(b, "bench/baseline.json", tiny); });
  EXPECT_TRUE(Contains(error, "bench/baseline.json: suite: the baseline is for suite bench/ci_suite.yaml, not " + tiny))
      << error;
  // The suite it was written for, given by another path: the same file, or one of the same name (the path is
  // as it was given where the baseline was written).
  b.suite = tiny;
  EXPECT_NO_THROW(CheckBaselineSuite(b, "b.json", (dir / "." / "tiny.yaml").string()));
  b.suite = "elsewhere/tiny.yaml";
  EXPECT_NO_THROW(CheckBaselineSuite(b, "b.json", tiny));
  fs::create_symlink(tiny, dir / "alias.yaml");
  b.suite = tiny;
  EXPECT_NO_THROW(CheckBaselineSuite(b, "b.json", (dir / "alias.yaml").string()));
  // The committed baseline is the CI suite's.
  const fs::path root = SHAPEPROBE_SOURCE_DIR;
  const Baseline ci = ReadBaseline((root / "bench" / "baseline.json").string());
  EXPECT_NO_THROW(CheckBaselineSuite(ci, "bench/baseline.json", (root / "bench" / "ci_suite.yaml").string()));
}

// The baseline's command is true from where it was written: "the repository root" there (the committed
// baseline's header reads as it would be written), the folder's path elsewhere.
TEST(Check, TheBaselineCommandNamesTheFolderItIsTrueFrom) {
  const fs::path before = fs::current_path();
  const fs::path root = SHAPEPROBE_SOURCE_DIR;
  fs::current_path(root);
  const std::string at_root =
      BaselineCommand("build/apps/shapeprobe", "bench/ci_suite.yaml", {}, "bench/baseline.json");
  fs::current_path(TestDir());
  const std::string elsewhere = BaselineCommand("../shapeprobe", "tiny.yaml", {"epsilon=0.3"}, "b.json");
  fs::current_path(before);
  EXPECT_EQ(at_root, ReadBaseline((root / "bench" / "baseline.json").string()).command);
  EXPECT_EQ(elsewhere, "from " + fs::canonical(TestDir()).string() +
                           ": ../shapeprobe bench tiny.yaml --set 'epsilon=0.3' --update-baseline b.json");
}

// SuiteOptions::stop between two entries ends the suite there; during one it abandons the entry at the core's
// next progress report. The finished entries come back marked partial, and the reports say so.
TEST(Suite, StopEndsTheSuiteAndKeepsTheFinishedEntriesMarkedPartial) {
  const Tiny& tiny = TinyRun();
  std::vector<sim::Scenario> scenarios = LoadSuiteScenarios(tiny.suite);
  int finished = 0;
  SuiteOptions options;
  options.log = [&finished](const std::string& line) { finished += Contains(line, ": converged"); };
  options.stop = [&finished] { return finished >= 1; };
  SuiteResult r = RunSuite(tiny.suite, scenarios, options);
  EXPECT_TRUE(r.partial);
  EXPECT_EQ(r.suite_entries, 3u);
  ASSERT_EQ(r.entries.size(), 1u);
  EXPECT_EQ(r.entries[0].costs.samples, tiny.result.entries[0].costs.samples);

  // The torus at 0.02 takes ~7 s: stopped as soon as it starts, it is left out within a progress period.
  const std::string s = kScenarios.string();
  const Suite slow = LoadSuite(WriteFile(TestDir() / "slow.yaml",
                                         "entries:\n"
                                         "  - {name: sphere_0.3, scenario: " + s + "/sphere.yaml, overrides: [epsilon=0.3]}\n"
                                         "  - {name: torus_0.02, scenario: " + s + "/torus.yaml, overrides: [epsilon=0.02]}\n"
                                         "  - {name: sphere_0.25, scenario: " + s + "/sphere.yaml, overrides: [epsilon=0.25]}\n"));
  bool started = false;
  options.log = [&started](const std::string& line) { started |= Contains(line, "[2/3] torus_0.02"); };
  options.stop = [&started] { return started; };
  const auto start = std::chrono::steady_clock::now();
  r = RunSuite(slow, options);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 20.0);
  EXPECT_TRUE(r.partial);
  ASSERT_EQ(r.entries.size(), 1u);
  EXPECT_EQ(r.entries[0].name, "sphere_0.3");
  EXPECT_TRUE(SuiteMarkdown(r).starts_with("Partial: stopped after 1 of 3 entries")) << SuiteMarkdown(r);
  const nlohmann::json json = nlohmann::json::parse(SuiteJson(r));
  EXPECT_EQ(json["partial"], true);
  EXPECT_EQ(json["suite_entries"], 3);
  EXPECT_EQ(json["entries"].size(), 1u);
  EXPECT_TRUE(Contains(SuiteSvg(r), "Partial: stopped after 1 of 3 entries"));
  EXPECT_EQ(nlohmann::json::parse(SuiteJson(tiny.result))["partial"], false);
}

// ---------------------------------------------------------------------------------------------------------
// Malformed files: the error names the file and the key.

TEST(BaselineFile, MalformedFilesNameTheFileAndTheKey) {
  const Tiny& tiny = TinyRun();
  const fs::path dir = TestDir();
  const fs::path good = dir / "good.json";
  WriteBaseline(good.string(), tiny.baseline);
  const nlohmann::ordered_json base = nlohmann::ordered_json::parse(ReadAll(good));

  auto variant = [&](const std::string& name, const std::function<void(nlohmann::ordered_json&)>& edit) {
    nlohmann::ordered_json j = base;
    edit(j);
    return WriteFile(dir / name, j.dump(2));
  };
  struct Case {
    std::string file;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {variant("missing_cost.json", [](auto& j) { j["entries"][1]["costs"].erase("probes"); }),
       "entries[1].costs.probes: missing required key"},
      {variant("wrong_type.json", [](auto& j) { j["entries"][0]["costs"]["displacement.total"] = "far"; }),
       "entries[0].costs.displacement.total: expected a number, got a string"},
      {variant("unknown_cost.json", [](auto& j) { j["entries"][0]["costs"]["displacment.total"] = 1.0; }),
       "entries[0].costs.displacment.total: unknown cost"},
      {variant("bad_format.json", [](auto& j) { j["format"] = "v0"; }), "format: \"v0\" is not supported"},
      {variant("negative_tolerance.json", [](auto& j) { j["tolerance"]["lengths_relative"] = -1; }),
       "tolerance.lengths_relative: -1 is out of range"},
      {variant("duplicate.json", [](auto& j) { j["entries"][1]["name"] = j["entries"][0]["name"]; }),
       "entries[1].name: duplicate entry name \"sphere_0.3\""},
      {variant("bad_genus.json", [](auto& j) { j["entries"][2]["topology"]["genus"][0] = 0.5; }),
       "entries[2].topology.genus[0]: expected an integer >= 0"},
      {variant("no_entries.json", [](auto& j) { j.erase("entries"); }), "entries: missing required key"},
      {WriteFile(dir / "truncated.json", "{\n  \"format\": \"shapeprobe-bench-baseline/1\",\n  \"entries\": [\n"),
       "truncated.json:4:1: invalid JSON"},
  };
  for (const Case& c : cases) {
    const std::string error = ErrorOf([&] { ReadBaseline(c.file); });
    EXPECT_TRUE(Contains(error, c.file.substr(c.file.rfind('/') + 1))) << c.file << ": " << error;
    EXPECT_TRUE(Contains(error, c.expected)) << c.file << ": " << error << "\n  expected: " << c.expected;
  }
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadBaseline((dir / "absent.json").string()); }), "absent.json: cannot read"));
}

TEST(SuiteFile, MalformedFilesNameTheFileLineAndKey) {
  const fs::path dir = TestDir();
  const std::string torus = (kScenarios / "torus.yaml").string();
  struct Case {
    std::string text;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {"entries:\n  - {name: a, scenaro: x.yaml}\n", ":2:15: entries[0].scenaro: unknown key"},
      {"entries:\n  - {name: a}\n", "entries[0].scenario: missing required key"},
      {"entries:\n  - {name: a, scenario: nowhere.yaml}\n", ":2:25: entries[0].scenario: no such file"},
      {"entries:\n  - {name: a, scenario: " + torus + "}\n  - {name: a, scenario: " + torus + "}\n",
       ":3:12: entries[1].name: duplicate name \"a\""},
      {"entries:\n  - {name: 'a b', scenario: " + torus + "}\n", "entries[0].name: \"a b\" is not a valid name"},
      {"entries:\n  - {name: a, scenario: " + torus + ", overrides: epsilon=0.2}\n",
       "entries[0].overrides: expected a sequence"},
      {"entries:\n  - {name: a, scenario: " + torus + ", overrides: [epsilon]}\n",
       "entries[0].overrides[0]: \"epsilon\" has no key.path="},
      {"entries:\n  - {name: a, scenario: " + torus + ", strategy: {speed: fast}}\n",
       "entries[0].strategy.speed: unknown key"},
      {"entries: []\n", "entries: the list is empty"},
      {"# nothing\n", "the suite file is empty"},
      {"entries:\n  - {name: a, scenario: " + torus + "}\nentries: []\n", "duplicate key"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string file = WriteFile(dir / ("suite" + std::to_string(i) + ".yaml"), cases[i].text);
    const std::string error = ErrorOf([&] { LoadSuite(file); });
    EXPECT_TRUE(Contains(error, file)) << cases[i].text << " -> " << error;
    EXPECT_TRUE(Contains(error, cases[i].expected)) << cases[i].text << " -> " << error
                                                   << "\n  expected: " << cases[i].expected;
  }
}

TEST(SuiteFile, InvalidScenarioValuesNameTheEntryAndTheScenarioKey) {
  const fs::path dir = TestDir();
  const std::string torus = (kScenarios / "torus.yaml").string();
  const std::string file = WriteFile(dir / "bad_strategy.yaml", "entries:\n  - {name: ok, scenario: " + torus +
                                                                    "}\n  - name: bad\n    scenario: " + torus +
                                                                    "\n    strategy: {order: smallest_first}\n");
  const Suite suite = LoadSuite(file);  // the scenario loader checks the values
  const std::string error = ErrorOf([&] { RunSuite(suite); });
  EXPECT_TRUE(Contains(error, file + ":3:5: entries[1] (bad)")) << error;
  EXPECT_TRUE(Contains(error, "strategy.order")) << error;
  EXPECT_TRUE(Contains(error, "smallest_first")) << error;

  SuiteOptions options;
  options.overrides = {"epsilon=-1"};
  const std::string override_error = ErrorOf([&] { RunSuite(LoadSuite(WriteFile(dir / "ok.yaml", "entries:\n  - {name: ok, scenario: " + torus + "}\n")), options); });
  EXPECT_TRUE(Contains(override_error, "entries[0] (ok)")) << override_error;
  EXPECT_TRUE(Contains(override_error, "--set epsilon=-1")) << override_error;
}

TEST(Suite, ARunThatThrowsBecomesAnErrorRowAndTheSuiteGoesOn) {
  const fs::path dir = TestDir();
  const std::string sphere = (kScenarios / "sphere.yaml").string();
  const Suite suite = LoadSuite(WriteFile(dir / "s.yaml", "entries:\n  - {name: boom, scenario: " + sphere +
                                                              ", overrides: [epsilon=0.3]}\n  - {name: fine, scenario: " +
                                                              sphere + ", overrides: [epsilon=0.3]}\n"));
  SuiteOptions options;
  int calls = 0;
  options.make_device = [&calls](const sim::Scenario& s) {
    if (calls++ == 0) throw std::runtime_error("device on fire");
    return MakeSuiteDevice(s);
  };
  const SuiteResult r = RunSuite(suite, options);
  ASSERT_EQ(r.entries.size(), 2u);
  EXPECT_EQ(r.entries[0].status, "error");
  EXPECT_EQ(r.entries[0].message, "device on fire");
  EXPECT_EQ(r.entries[1].status, "converged");
}

// ---------------------------------------------------------------------------------------------------------

TEST(Reports, TableCsvJsonAndPlotCoverEveryEntry) {
  const SuiteResult& r = TinyRun().result;
  const fs::path dir = TestDir() / "out";
  WriteSuiteReports(dir.string(), r);
  const std::string md = ReadAll(dir / kTableMarkdownFile);
  const std::string csv = ReadAll(dir / kTableCsvFile);
  const std::string svg = ReadAll(dir / kCostsSvgFile);
  const nlohmann::json json = nlohmann::json::parse(ReadAll(dir / kResultsJsonFile));
  for (const EntryResult& e : r.entries) {
    EXPECT_TRUE(Contains(md, "| " + e.name + " |")) << md;
    EXPECT_TRUE(Contains(csv, "\n" + e.name + ",")) << csv;
    EXPECT_TRUE(Contains(svg, e.name.substr(0, e.name.find('_'))));
  }
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + static_cast<long>(r.entries.size()));
  ASSERT_EQ(json["entries"].size(), r.entries.size());
  EXPECT_EQ(json["entries"][1]["costs"]["displacement"]["total"].get<double>(), r.entries[1].costs.displacement_total);
  EXPECT_EQ(json["entries"][1]["costs"]["samples"].get<int64_t>(), r.entries[1].costs.samples);
  EXPECT_EQ(json["entries"][1]["costs"]["final_edges"].get<int64_t>(), r.entries[1].costs.final_edges);
  EXPECT_GT(r.entries[1].costs.final_edges, 0);
  EXPECT_TRUE(Contains(md, " LB/N |")) << md;
  // Two panels, one point per entry in each; every coordinate finite.
  EXPECT_TRUE(svg.starts_with("<svg ")) << svg.substr(0, 100);
  EXPECT_TRUE(svg.ends_with("</svg>\n"));
  size_t points = 0;
  for (size_t at = svg.find("<circle cx="); at != std::string::npos; at = svg.find("<circle cx=", at + 1)) ++points;
  EXPECT_EQ(points, 2 * r.entries.size() + r.entries.size());  // two panels + the legend (one series each)
  EXPECT_FALSE(Contains(svg, "nan"));
  EXPECT_FALSE(Contains(svg, "inf"));
}

// ---------------------------------------------------------------------------------------------------------
// The command: exit codes and the diff on stdout.

struct Outcome {
  int code = -1;
  std::string output;
};

// Runs `shapeprobe ARGS`, in `folder` when one is given.
Outcome Shapeprobe(const std::string& args, const fs::path& folder = {}) {
  Outcome o;
  const std::string cd = folder.empty() ? "" : "cd '" + folder.string() + "' && ";
  FILE* pipe = popen((cd + "'" + kBinary + "' " + args + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return o;
  std::array<char, 4096> buffer;
  size_t n;
  while ((n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) o.output.append(buffer.data(), n);
  const int status = pclose(pipe);
  o.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return o;
}

TEST(BenchCommand, UpdateThenCheckPassesAndATamperedBaselineExitsFive) {
  const fs::path dir = TestDir();
  const std::string suite = WriteFile(dir / "tiny.yaml", TinySuiteYaml());
  const std::string baseline = (dir / "baseline.json").string();
  Outcome o = Shapeprobe("bench " + suite + " --out " + (dir / "a").string() + " --update-baseline " + baseline);
  ASSERT_EQ(o.code, 0) << o.output;
  EXPECT_TRUE(Contains(o.output, "baseline written")) << o.output;
  EXPECT_TRUE(fs::is_regular_file(dir / "a" / kCostsSvgFile));
  EXPECT_TRUE(Contains(ReadAll(baseline), "--update-baseline " + baseline));
  // Written from another folder than the repository root, the command says which, with the program as given.
  o = Shapeprobe("bench tiny.yaml --out a2 --update-baseline b2.json", dir);
  ASSERT_EQ(o.code, 0) << o.output;
  EXPECT_EQ(ReadBaseline((dir / "b2.json").string()).command,
            "from " + fs::canonical(dir).string() + ": " + kBinary + " bench tiny.yaml --update-baseline b2.json");

  o = Shapeprobe("bench " + suite + " --out " + (dir / "b").string() + " --check " + baseline);
  EXPECT_EQ(o.code, 0) << o.output;
  EXPECT_TRUE(Contains(o.output, "PASSED")) << o.output;

  nlohmann::ordered_json j = nlohmann::ordered_json::parse(ReadAll(baseline));
  j["entries"][0]["costs"]["displacement.total"] = 0.5 * j["entries"][0]["costs"]["displacement.total"].get<double>();
  WriteFile(baseline, j.dump(2));
  o = Shapeprobe("bench " + suite + " --out " + (dir / "c").string() + " --check " + baseline);
  EXPECT_EQ(o.code, 5) << o.output;
  EXPECT_TRUE(Contains(o.output, "sphere_0.3 (sphere, analytic, eps 0.3, paper): REGRESSED")) << o.output;
  EXPECT_TRUE(Contains(o.output, "displacement.total")) << o.output;
  EXPECT_TRUE(Contains(ReadAll(dir / "c" / kCheckFile), "FAILED"));
}

TEST(BenchCommand, InvalidInputsExitTwo) {
  const fs::path dir = TestDir();
  const std::string suite = WriteFile(dir / "tiny.yaml", TinySuiteYaml());
  Outcome o = Shapeprobe("bench " + (dir / "absent.yaml").string());
  EXPECT_EQ(o.code, 2) << o.output;
  o = Shapeprobe("bench " + suite + " --check " + WriteFile(dir / "bad.json", "[]"));
  EXPECT_EQ(o.code, 2) << o.output;
  EXPECT_TRUE(Contains(o.output, "bad.json: (top level): expected an object")) << o.output;
  o = Shapeprobe("bench " + suite + " --set epsilon=abc --out " + (dir / "x").string());
  EXPECT_EQ(o.code, 2) << o.output;
  EXPECT_TRUE(Contains(o.output, "--set epsilon=abc")) << o.output;
  EXPECT_FALSE(fs::exists(dir / "x")) << "the output folder is made only for valid inputs";
  o = Shapeprobe("bench " + suite + " --check " + (dir / "absent.json").string() + " --out " + (dir / "y").string());
  EXPECT_EQ(o.code, 2) << o.output;
  EXPECT_FALSE(fs::exists(dir / "y"));
  // Another suite's baseline (the committed one is the CI suite's): named as such before any entry runs, with
  // no regressions listed and no hint to overwrite it.
  const std::string ci = (fs::path(SHAPEPROBE_SOURCE_DIR) / "bench" / "baseline.json").string();
  o = Shapeprobe("bench " + suite + " --check " + ci + " --out " + (dir / "z").string());
  EXPECT_EQ(o.code, 2) << o.output;
  EXPECT_TRUE(Contains(o.output, ci + ": suite: the baseline is for suite bench/ci_suite.yaml, not " + suite))
      << o.output;
  EXPECT_FALSE(Contains(o.output, "REGRESSED")) << o.output;
  EXPECT_FALSE(Contains(o.output, "rebaseline")) << o.output;
  EXPECT_FALSE(Contains(o.output, "[1/3]")) << o.output;
  EXPECT_FALSE(fs::exists(dir / "z"));
  o = Shapeprobe("bench " + suite + " --check a.json --update-baseline b.json");
  EXPECT_EQ(o.code, 2) << o.output;  // CLI11: mutually exclusive options
}

// Ctrl-C during the second entry: a line saying so, the first entry's table and JSON marked partial, no check
// and no baseline, exit 130 (it exited 130 without a word or a table).
TEST(BenchCommand, CtrlCWritesTheFinishedEntriesMarkedPartialAndExits130) {
  const fs::path dir = TestDir();
  const std::string s = kScenarios.string();
  const std::string suite = WriteFile(dir / "slow.yaml",
                                      "entries:\n"
                                      "  - {name: sphere_0.3, scenario: " + s + "/sphere.yaml, overrides: [epsilon=0.3]}\n"
                                      "  - {name: torus_0.02, scenario: " + s + "/torus.yaml, overrides: [epsilon=0.02]}\n");
  const std::string out = (dir / "out").string(), baseline = (dir / "b.json").string();
  int fds[2];
  ASSERT_EQ(pipe(fds), 0);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    dup2(fds[1], STDOUT_FILENO);
    dup2(fds[1], STDERR_FILENO);
    close(fds[0]);
    close(fds[1]);
    // The torus at 0.02 takes ~7 s: it is certainly running when the signal arrives (0.3 s in).
    execl(kBinary.c_str(), kBinary.c_str(), "bench", suite.c_str(), "--out", out.c_str(), "--update-baseline",
          baseline.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  close(fds[1]);
  FILE* child = fdopen(fds[0], "r");
  ASSERT_NE(child, nullptr);
  std::string output;
  char line[4096];
  bool signalled = false;
  while (std::fgets(line, sizeof line, child) != nullptr) {
    output += line;
    if (!signalled && Contains(line, "[2/2] torus_0.02")) {
      usleep(300000);  // into the core, past its first progress report
      kill(pid, SIGINT);
      signalled = true;
    }
  }
  std::fclose(child);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(signalled) << output;
  ASSERT_TRUE(WIFEXITED(status)) << output;
  EXPECT_EQ(WEXITSTATUS(status), 130) << output;
  EXPECT_TRUE(Contains(output, "shapeprobe bench: stopped: interrupted by Ctrl-C (SIGINT) after 1 of 2 entries"))
      << output;
  EXPECT_TRUE(Contains(output, baseline + " is not rewritten: the suite did not finish")) << output;
  const std::string md = ReadAll(fs::path(out) / kTableMarkdownFile);
  EXPECT_TRUE(md.starts_with("Partial: stopped after 1 of 2 entries")) << md;
  EXPECT_TRUE(Contains(md, "| sphere_0.3 |")) << md;
  EXPECT_FALSE(Contains(md, "| torus_0.02 |")) << md;
  const nlohmann::json json = nlohmann::json::parse(ReadAll(fs::path(out) / kResultsJsonFile));
  EXPECT_EQ(json["partial"], true);
  ASSERT_EQ(json["entries"].size(), 1u);
  EXPECT_EQ(json["entries"][0]["status"], "converged");
  EXPECT_FALSE(fs::exists(baseline));
}

}  // namespace
}  // namespace shapeprobe::bench
