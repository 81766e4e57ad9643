#include "bench/suite/suite.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <set>
#include <utility>

#include "core/mesh.h"
#include "sim/analytic_device.h"
#include "sim/implicit_shape.h"
// The strict YAML reader of the scenario loader: the same positions, duplicate-key, alias and binary-file
// checks for suite files as for scenarios.
#include "sim/yaml_checked.h"

#if SHAPEPROBE_HAS_MUJOCO
#include "sim/mujoco/mujoco_device.h"
#endif

namespace shapeprobe::bench {
namespace {

namespace fs = std::filesystem;
using sim::internal::MapReader;
using sim::internal::YamlNode;

/// The longest ray, as a multiple of the standoff shell's circumradius: the shell's diameter plus margin,
/// so a ray from any shell point reaches any point of Omega [-].
constexpr double kMaxRangeShellFactor = 2.5;

bool IsNameChar(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-' ||
         c == '.';
}

std::string ReadName(const YamlNode& node, const std::string& path) {
  const std::string allowed = "letters, digits, _, - and .";
  const std::string name = sim::internal::ReadString(node, path, allowed);
  if (name.empty() || !std::all_of(name.begin(), name.end(), IsNameChar)) {
    sim::internal::Fail(node, path, "\"" + name + "\" is not a valid name", allowed);
  }
  return name;
}

/// A strategy map's value as override text: scalars verbatim (the scenario loader checks them).
std::string ScalarText(const YamlNode& node, const std::string& path) {
  if (node.kind != YamlNode::Kind::kScalar) {
    sim::internal::Fail(node, path, "expected a scalar, got " + node.Describe(),
                        "a name or number as in a scenario's strategy map");
  }
  return node.quoted ? "\"" + node.scalar + "\"" : node.scalar;
}

SuiteEntry ReadEntry(const YamlNode& node, const std::string& path, const fs::path& folder) {
  const MapReader map(node, path, {"name", "scenario", "overrides", "strategy"});
  SuiteEntry entry;
  entry.where = node.where;
  entry.name = ReadName(map.Require("name", "a unique name"), map.Child("name"));
  const YamlNode& scenario = map.Require("scenario", "a scenario file, relative to the suite file's folder");
  const std::string file =
      sim::internal::ReadString(scenario, map.Child("scenario"), "a scenario file, relative to the suite's folder");
  const fs::path resolved = fs::path(file).is_absolute() ? fs::path(file) : folder / file;
  std::error_code ec;
  if (!fs::is_regular_file(resolved, ec)) {
    sim::internal::Fail(scenario, map.Child("scenario"), "no such file: " + resolved.string(),
                        "an existing scenario file, relative to the suite file's folder");
  }
  entry.scenario = resolved.lexically_normal().string();
  if (const YamlNode* overrides = map.Find("overrides")) {
    const std::string allowed = "a list of \"key.path=value\" strings";
    const auto& items = sim::internal::ReadSequence(*overrides, map.Child("overrides"), allowed);
    for (size_t i = 0; i < items.size(); ++i) {
      const std::string item_path = sim::internal::IndexPath(map.Child("overrides"), i);
      const std::string text = sim::internal::ReadString(items[i], item_path, allowed);
      if (text.find('=') == std::string::npos || text.front() == '=') {
        sim::internal::Fail(items[i], item_path, "\"" + text + "\" has no key.path=", allowed);
      }
      entry.overrides.push_back(text);
    }
  }
  if (const YamlNode* strategy = map.Find("strategy")) {
    const MapReader s(*strategy, map.Child("strategy"), sim::StrategyKeys());
    for (const auto& [key, value] : strategy->entries) {
      entry.overrides.push_back("strategy." + key.scalar + "=" + ScalarText(value, s.Child(key.scalar)));
    }
  }
  return entry;
}

/// Thrown from the core's progress report when SuiteOptions::stop asks to stop: unwinds the entry running.
struct Stopped {};

std::string StatusOf(const ProbeResult& result) { return ToString(result.status); }

std::string Short(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.4g", value);
  return buffer;
}

}  // namespace

Suite LoadSuite(const std::string& path) {
  try {
    const YamlNode root = sim::internal::ParseYaml(sim::internal::ReadTextFile(path), path);
    if (root.kind == YamlNode::Kind::kNull) {
      throw SuiteError(path + ":1:1: entries: the suite file is empty (allowed: a map with name and entries)");
    }
    const MapReader map(root, "", {"name", "entries"});
    Suite suite;
    suite.path = path;
    suite.name = map.Has("name") ? ReadName(*map.Find("name"), "name") : fs::path(path).stem().string();
    const YamlNode& entries = map.Require("entries", "a list of {name, scenario, overrides, strategy}");
    const auto& items = sim::internal::ReadSequence(entries, "entries", "a list of {name, scenario, overrides, strategy}");
    if (items.empty()) sim::internal::Fail(entries, "entries", "the list is empty", "at least one entry");
    const fs::path folder = fs::path(path).parent_path();
    std::set<std::string> names;
    for (size_t i = 0; i < items.size(); ++i) {
      const std::string item_path = sim::internal::IndexPath("entries", i);
      SuiteEntry entry = ReadEntry(items[i], item_path, folder);
      if (!names.insert(entry.name).second) {
        sim::internal::Fail(*MapReader(items[i], item_path, {"name", "scenario", "overrides", "strategy"}).Find("name"),
                            item_path + ".name", "duplicate name \"" + entry.name + "\"", "names unique in the suite");
      }
      suite.entries.push_back(std::move(entry));
    }
    return suite;
  } catch (const sim::ScenarioError& e) {
    throw SuiteError(e.what());
  }
}

SuiteDevice MakeSuiteDevice(const sim::Scenario& scenario) {
  SuiteDevice out;
  if (scenario.world.type == sim::WorldSpec::Type::kAnalytic) {
    sim::AnalyticDeviceOptions options;
    options.max_range = scenario.device.max_range > 0.0
                            ? scenario.device.max_range
                            : kMaxRangeShellFactor * scenario.probe.omega.Inflated(scenario.probe.standoff).CircumRadius();
    options.head_radius = scenario.device.head_radius;
    options.guard = 0.5 * scenario.device.head_radius;  // the head's proximity guard (issue 5)
    options.feature_size = scenario.probe.epsilon_s;
    options.object_bound = scenario.probe.omega;
    out.device = std::make_unique<sim::AnalyticDevice>(sim::ImplicitShape::Compile(scenario.world.shape), options);
    return out;
  }
#if SHAPEPROBE_HAS_MUJOCO
  out.device = sim::MakeMujocoDevice(scenario);
  if (auto* mujoco = dynamic_cast<sim::MujocoDevice*>(out.device.get())) {
    out.metrics = [mujoco] {
      std::map<std::string, double> m;
      for (const auto& [name, value] : mujoco->Metrics()) m[name] = value;
      return m;
    };
  }
  return out;
#else
  throw std::invalid_argument(scenario.path +
                              ": world.type: mujoco, but this build has no MuJoCo (configure with "
                              "-DSHAPEPROBE_WITH_MUJOCO=ON and install libmujoco-dev)");
#endif
}

std::string StrategyName(RefineOrder order, Planner planner, CastFrom cast_from, bool reuse_lines, bool defer,
                         bool nearest_visits) {
  const bool nearest = order == RefineOrder::kNearestWithinFactor;
  const bool shortest = planner == Planner::kShortestKnownFree;
  const std::string reuse =
      std::string(reuse_lines ? "_reuse" : "") + (defer ? "_defer" : "") + (nearest_visits ? "_visits" : "");
  if (cast_from == CastFrom::kLine) return (nearest ? "nearest_shortest_line" : "shortest_line") + reuse;
  if (nearest && shortest) return "nearest_shortest" + reuse;
  if (nearest) return "nearest" + reuse;
  if (shortest) return "shortest" + reuse;
  return "paper" + reuse;
}

std::vector<sim::Scenario> LoadSuiteScenarios(const Suite& suite, const SuiteOptions& options) {
  auto label = [&suite](size_t i) {
    const SuiteEntry& e = suite.entries[i];
    return e.where + ": " + sim::internal::IndexPath("entries", i) + " (" + e.name + ")";
  };
  std::vector<sim::Scenario> scenarios;
  for (size_t i = 0; i < suite.entries.size(); ++i) {
    const SuiteEntry& e = suite.entries[i];
    std::vector<std::string> overrides = e.overrides;
    overrides.insert(overrides.end(), options.overrides.begin(), options.overrides.end());
    try {
      sim::Scenario s = sim::LoadScenario(e.scenario, overrides);
      if (options.test_worsen) {
        s.probe.order = RefineOrder::kLargestFirst;
        s.probe.planner = Planner::kPaper;
        s.probe.cast_from = CastFrom::kVertex;
        s.probe.reuse_lines = false;
        s.probe.defer_beyond = 0.0;
        s.probe.update_order = UpdateOrder::kCreation;
        s.probe.standoff *= 2.0;
      }
      s.probe.Validate();
      scenarios.push_back(std::move(s));
    } catch (const std::exception& err) {
      throw SuiteError(label(i) + ": " + err.what());
    }
  }
  return scenarios;
}

SuiteResult RunSuite(const Suite& suite, const SuiteOptions& options) {
  return RunSuite(suite, LoadSuiteScenarios(suite, options), options);
}

SuiteResult RunSuite(const Suite& suite, const std::vector<sim::Scenario>& scenarios, const SuiteOptions& options) {
  if (!options.make_device) throw std::invalid_argument("SuiteOptions::make_device: empty (allowed: a factory)");
  if (scenarios.size() != suite.entries.size()) {
    throw std::invalid_argument("RunSuite: " + std::to_string(scenarios.size()) + " scenarios for " +
                                std::to_string(suite.entries.size()) + " entries (allowed: LoadSuiteScenarios')");
  }
  SuiteResult result;
  result.suite_path = suite.path;
  result.suite_name = suite.name;
  result.suite_entries = suite.entries.size();
  for (size_t i = 0; i < suite.entries.size(); ++i) {
    if (options.stop && options.stop()) {
      result.partial = true;
      break;
    }
    const SuiteEntry& e = suite.entries[i];
    const sim::Scenario& s = scenarios[i];
    EntryResult r;
    r.name = e.name;
    r.scenario = e.scenario;
    r.world = s.world.type == sim::WorldSpec::Type::kMujoco ? "mujoco" : "analytic";
    r.epsilon = s.probe.epsilon;
    r.strategy = StrategyName(s.probe.order, s.probe.planner, s.probe.cast_from, s.probe.reuse_lines,
                              s.probe.defer_beyond > 0.0, s.probe.update_order == UpdateOrder::kNearestFirst);
    if (options.log) {
      options.log("[" + std::to_string(i + 1) + "/" + std::to_string(suite.entries.size()) + "] " + e.name + " (" +
                  s.name + ", " + r.world + ", epsilon " + sim::internal::FormatDouble(r.epsilon) + ", " +
                  r.strategy + ") ...");
    }
    const auto start = std::chrono::steady_clock::now();
    try {
      SuiteDevice device = options.make_device(s);
      ProbeOptions probe = s.probe;
      probe.record_trajectory = false;
      if (options.stop) {
        probe.progress = [&options](const ProbeProgress&) {
          if (options.stop()) throw Stopped();
        };
      }
      const ProbeResult run = Probe(*device.device, probe);
      r.status = StatusOf(run);
      r.message = run.message;
      r.costs = run.costs;
      const MeshTopology topology = AnalyzeTopology(run.mesh);
      r.genus = topology.genus;
      std::sort(r.genus.begin(), r.genus.end());
      r.closed = topology.closed_manifold();
      if (device.metrics) r.device_metrics = device.metrics();
      if (auto it = r.device_metrics.find(kRobotTimeMetric); it != r.device_metrics.end()) {
        r.robot_time_s = it->second;
      }
    } catch (const Stopped&) {
      result.partial = true;
      if (options.log) options.log("      " + e.name + ": stopped, left out");
      break;
    } catch (const std::exception& err) {
      r.status = "error";
      r.message = err.what();
    }
    r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (options.log) {
      options.log("      " + e.name + ": " + r.status + ", N " + std::to_string(r.costs.samples) + ", probes " +
                  std::to_string(r.costs.probes) + ", displacement " +
                  Short(r.costs.displacement_total) + " m, " + Short(r.wall_s) + " s" +
                  (r.message.empty() ? "" : " -- " + r.message));
    }
    result.entries.push_back(std::move(r));
  }
  return result;
}

}  // namespace shapeprobe::bench
