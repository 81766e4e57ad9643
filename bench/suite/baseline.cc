#include "bench/suite/baseline.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

namespace shapeprobe::bench {
namespace {

using Json = nlohmann::ordered_json;

enum class CostKind { kCount, kLength, kTime };

/// The checked costs: metric names of shared/DESIGN.md, and the kind that picks the tolerance.
struct CostSpec {
  const char* name;
  CostKind kind;
};
constexpr CostSpec kCostSpecs[] = {
    {"samples", CostKind::kCount},
    {"facets", CostKind::kCount},
    {"probes", CostKind::kCount},
    {"probe_requests", CostKind::kCount},
    {"displacement.total", CostKind::kLength},
    {"displacement.detection", CostKind::kLength},
    {"displacement.positioning", CostKind::kLength},
    {"robot_time_s", CostKind::kTime},
};

const CostSpec* FindSpec(const std::string& name) {
  for (const CostSpec& s : kCostSpecs) {
    if (name == s.name) return &s;
  }
  return nullptr;
}

std::string AllowedCostNames() {
  std::string out;
  for (const CostSpec& s : kCostSpecs) out += std::string(out.empty() ? "" : ", ") + s.name;
  return out;
}

constexpr const char* kToleranceWhy =
    "relative to max(|baseline|, |current|), plus the absolute term. Costs are deterministic (bitwise the same "
    "run to run on one machine and build); these only absorb floating-point differences between compilers and "
    "libms: counts must match exactly (1e-9 relative is below one for any count < 1e9), lengths are sums of "
    "up to ~1e5 segments exact to a few ulps (~1e-10 relative in total), far below 1e-6, while a real change "
    "of strategy moves displacement by percents.";

std::string FormatValue(double value, CostKind kind) {
  char buffer[40];
  if (kind == CostKind::kCount) {
    std::snprintf(buffer, sizeof(buffer), "%.0f", value);
  } else {
    std::snprintf(buffer, sizeof(buffer), "%.10g", value);
  }
  return buffer;
}

std::string G(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.6g", value);
  return buffer;
}

// ---------------------------------------------------------------------------------------------------------
// Strict reading: every error names the file and the key path.

class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void Fail(const std::string& key, const std::string& problem, const std::string& allowed = "") const {
    throw BaselineError(file_ + ": " + (key.empty() ? "(top level)" : key) + ": " + problem +
                        (allowed.empty() ? "" : " (allowed: " + allowed + ")"));
  }

  static std::string TypeOf(const Json& j) {
    if (j.is_null()) return "null";
    if (j.is_boolean()) return "a boolean";
    if (j.is_number()) return "a number";
    if (j.is_string()) return "a string";
    if (j.is_array()) return "a list";
    return "an object";
  }

  const Json& Object(const Json& j, const std::string& key, std::initializer_list<const char*> allowed) const {
    std::string names;
    for (const char* a : allowed) names += std::string(names.empty() ? "" : ", ") + a;
    if (!j.is_object()) Fail(key, "expected an object, got " + TypeOf(j), "an object with " + names);
    for (const auto& [k, v] : j.items()) {
      if (std::find_if(allowed.begin(), allowed.end(), [&](const char* a) { return k == a; }) == allowed.end()) {
        Fail(Join(key, k), "unknown key", names);
      }
    }
    return j;
  }

  const Json& Require(const Json& object, const std::string& key, const char* name, const std::string& allowed) const {
    if (!object.contains(name)) Fail(Join(key, name), "missing required key", allowed);
    return object[name];
  }

  std::string String(const Json& object, const std::string& key, const char* name) const {
    const Json& j = Require(object, key, name, "a string");
    if (!j.is_string()) Fail(Join(key, name), "expected a string, got " + TypeOf(j), "a string");
    return j.get<std::string>();
  }

  double Number(const Json& j, const std::string& key, const std::string& allowed) const {
    if (!j.is_number()) Fail(key, "expected a number, got " + TypeOf(j), allowed);
    const double v = j.get<double>();
    if (!std::isfinite(v)) Fail(key, "not finite", allowed);
    return v;
  }

  double NonNegative(const Json& object, const std::string& key, const char* name) const {
    const double v = Number(Require(object, key, name, "a number >= 0"), Join(key, name), "a number >= 0");
    if (v < 0.0) Fail(Join(key, name), G(v) + " is out of range", "a number >= 0");
    return v;
  }

  static std::string Join(const std::string& parent, const std::string& key) {
    return parent.empty() ? key : parent + "." + key;
  }

 private:
  std::string file_;
};

}  // namespace

std::string GenusText(const std::vector<int>& genus) {
  std::string out = "[";
  for (size_t i = 0; i < genus.size(); ++i) {
    if (i) out += ',';
    out += std::to_string(genus[i]);
  }
  return out + "]";
}


std::vector<BaselineCost> CheckedCosts(const EntryResult& e) {
  const Costs& c = e.costs;
  std::vector<BaselineCost> out = {
      {"samples", static_cast<double>(c.samples)},
      {"facets", static_cast<double>(c.facets)},
      {"probes", static_cast<double>(c.probes)},
      {"probe_requests", static_cast<double>(c.probe_requests)},
      {"displacement.total", c.displacement_total},
      {"displacement.detection", c.displacement_detection},
      {"displacement.positioning", c.displacement_positioning},
  };
  if (e.robot_time_s) out.push_back({"robot_time_s", *e.robot_time_s});
  return out;
}

std::string BaselineCommand(const std::string& program, const std::string& suite, const std::vector<std::string>& sets,
                            const std::string& baseline_path) {
  std::error_code ec;
  const std::filesystem::path here = std::filesystem::current_path(ec);
  const bool root = !ec && std::filesystem::equivalent(here, SHAPEPROBE_SOURCE_DIR, ec);
  std::string command = "from " + (root ? std::string("the repository root") : here.string()) + ": " + program +
                        " bench " + suite;
  for (const std::string& s : sets) command += " --set '" + s + "'";
  return command + " --update-baseline " + baseline_path;
}

void CheckBaselineSuite(const Baseline& baseline, const std::string& baseline_path, const std::string& suite_path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::equivalent(baseline.suite, suite_path, ec)) return;
  if (fs::path(baseline.suite).filename() == fs::path(suite_path).filename()) return;
  throw BaselineError(baseline_path + ": suite: the baseline is for suite " + baseline.suite + ", not " + suite_path +
                      " (allowed: the suite it was written for; write one for " + suite_path +
                      " with --update-baseline FILE)");
}

Baseline MakeBaseline(const SuiteResult& result, const std::string& command, const Tolerance& tolerance) {
  Baseline b;
  b.command = command;
  b.suite = result.suite_path;
  b.tolerance = tolerance;
  for (const EntryResult& e : result.entries) {
    b.entries.push_back(BaselineEntry{e.name, e.scenario, e.world, e.epsilon, e.strategy, e.status,
                                      CheckedCosts(e), e.genus, e.closed});
  }
  return b;
}

void WriteBaseline(const std::string& path, const Baseline& b) {
  Json entries = Json::array();
  for (const BaselineEntry& e : b.entries) {
    Json costs = Json::object();
    for (const BaselineCost& c : e.costs) {
      const CostSpec* spec = FindSpec(c.name);
      if (spec && spec->kind == CostKind::kCount) {
        costs[c.name] = static_cast<int64_t>(std::llround(c.value));
      } else {
        costs[c.name] = c.value;
      }
    }
    entries.push_back(Json{{"name", e.name},
                           {"scenario", e.scenario},
                           {"world", e.world},
                           {"epsilon", e.epsilon},
                           {"strategy", e.strategy},
                           {"status", e.status},
                           {"costs", costs},
                           {"topology", {{"genus", e.genus}, {"closed", e.closed}}}});
  }
  const Tolerance& t = b.tolerance;
  const Json root = {{"format", kBaselineFormat},
                     {"command", b.command},
                     {"suite", b.suite},
                     {"tolerance",
                      {{"counts_relative", t.counts_relative},
                       {"lengths_relative", t.lengths_relative},
                       {"lengths_absolute_m", t.lengths_absolute_m},
                       {"times_relative", t.times_relative},
                       {"times_absolute_s", t.times_absolute_s},
                       {"why", kToleranceWhy}}},
                     {"entries", entries}};
  // nlohmann prints doubles with the shortest text that reads back to the same bits.
  std::ofstream out(path);
  out << root.dump(2) << "\n";
  if (!out.flush()) throw std::runtime_error(path + ": cannot write the baseline");
}

Baseline ReadBaseline(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw BaselineError(path + ": cannot read the baseline file (does it exist?)");
  std::stringstream text;
  text << in.rdbuf();
  Json root;
  try {
    root = Json::parse(text.str());
  } catch (const Json::parse_error& e) {
    // e.byte is the 1-based offset of the error; turn it into a line and column.
    const std::string s = text.str();
    size_t line = 1, col = 1;
    for (size_t i = 0; i + 1 < e.byte && i < s.size(); ++i) {
      if (s[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    throw BaselineError(path + ":" + std::to_string(line) + ":" + std::to_string(col) + ": invalid JSON: " + e.what());
  }
  const Reader r(path);
  r.Object(root, "", {"format", "command", "suite", "tolerance", "entries"});
  const std::string format = r.String(root, "", "format");
  if (format != kBaselineFormat) r.Fail("format", "\"" + format + "\" is not supported", kBaselineFormat);
  Baseline b;
  b.command = r.String(root, "", "command");
  b.suite = r.String(root, "", "suite");
  const Json& tol = r.Object(r.Require(root, "", "tolerance", "an object"), "tolerance",
                             {"counts_relative", "lengths_relative", "lengths_absolute_m", "times_relative",
                              "times_absolute_s", "why"});
  b.tolerance.counts_relative = r.NonNegative(tol, "tolerance", "counts_relative");
  b.tolerance.lengths_relative = r.NonNegative(tol, "tolerance", "lengths_relative");
  b.tolerance.lengths_absolute_m = r.NonNegative(tol, "tolerance", "lengths_absolute_m");
  b.tolerance.times_relative = r.NonNegative(tol, "tolerance", "times_relative");
  b.tolerance.times_absolute_s = r.NonNegative(tol, "tolerance", "times_absolute_s");

  const Json& entries = r.Require(root, "", "entries", "a list of entries");
  if (!entries.is_array()) r.Fail("entries", "expected a list, got " + Reader::TypeOf(entries), "a list of entries");
  std::set<std::string> names;
  for (size_t i = 0; i < entries.size(); ++i) {
    const std::string key = "entries[" + std::to_string(i) + "]";
    const Json& j = r.Object(entries[i], key,
                             {"name", "scenario", "world", "epsilon", "strategy", "status", "costs", "topology"});
    BaselineEntry e;
    e.name = r.String(j, key, "name");
    if (!names.insert(e.name).second) r.Fail(key + ".name", "duplicate entry name \"" + e.name + "\"", "unique names");
    e.scenario = r.String(j, key, "scenario");
    e.world = r.String(j, key, "world");
    e.epsilon = r.NonNegative(j, key, "epsilon");
    e.strategy = r.String(j, key, "strategy");
    e.status = r.String(j, key, "status");
    const Json& costs = r.Require(j, key, "costs", "an object of costs");
    if (!costs.is_object()) r.Fail(key + ".costs", "expected an object, got " + Reader::TypeOf(costs), AllowedCostNames());
    for (const CostSpec& spec : kCostSpecs) {
      const std::string ckey = key + ".costs." + spec.name;
      if (!costs.contains(spec.name)) {
        if (std::string(spec.name) == "robot_time_s") continue;  // only where the device has a robot
        r.Fail(ckey, "missing required key", "a number >= 0");
      }
      const double v = r.Number(costs[spec.name], ckey, "a number >= 0");
      if (v < 0.0) r.Fail(ckey, G(v) + " is out of range", "a number >= 0");
      if (spec.kind == CostKind::kCount && v != std::floor(v)) r.Fail(ckey, G(v) + " is not an integer", "an integer >= 0");
      e.costs.push_back({spec.name, v});
    }
    for (const auto& [k, v] : costs.items()) {
      if (!FindSpec(k)) r.Fail(key + ".costs." + k, "unknown cost", AllowedCostNames());
    }
    const std::string tkey = key + ".topology";
    const Json& topo = r.Object(r.Require(j, key, "topology", "{genus, closed}"), tkey, {"genus", "closed"});
    const Json& genus = r.Require(topo, tkey, "genus", "a list of integers >= 0");
    if (!genus.is_array()) r.Fail(tkey + ".genus", "expected a list, got " + Reader::TypeOf(genus), "a list of integers >= 0");
    for (size_t g = 0; g < genus.size(); ++g) {
      const std::string gkey = tkey + ".genus[" + std::to_string(g) + "]";
      if (!genus[g].is_number_integer() || genus[g].get<int64_t>() < 0) {
        r.Fail(gkey, "expected an integer >= 0, got " + genus[g].dump(), "an integer >= 0");
      }
      e.genus.push_back(genus[g].get<int>());
    }
    const Json& closed = r.Require(topo, tkey, "closed", "true or false");
    if (!closed.is_boolean()) r.Fail(tkey + ".closed", "expected a boolean, got " + Reader::TypeOf(closed), "true or false");
    e.closed = closed.get<bool>();
    b.entries.push_back(std::move(e));
  }
  return b;
}

// ---------------------------------------------------------------------------------------------------------

int CheckReport::regressions() const {
  return static_cast<int>(std::count_if(differences.begin(), differences.end(),
                                        [](const Difference& d) { return d.kind == Difference::Kind::kRegression; }));
}

int CheckReport::improvements() const {
  return static_cast<int>(std::count_if(differences.begin(), differences.end(),
                                        [](const Difference& d) { return d.kind == Difference::Kind::kImprovement; }));
}

CheckReport CheckAgainstBaseline(const SuiteResult& result, const Baseline& baseline, const std::string& baseline_path) {
  CheckReport report;
  report.baseline_path = baseline_path;
  report.command = baseline.command;
  const Tolerance& t = baseline.tolerance;
  std::map<std::string, const BaselineEntry*> by_name;
  for (const BaselineEntry& e : baseline.entries) by_name[e.name] = &e;
  std::set<std::string> seen;
  auto add = [&report](Difference::Kind kind, const std::string& entry, const std::string& key, std::string before,
                       std::string after, std::string detail) {
    report.differences.push_back({kind, entry, key, std::move(before), std::move(after), std::move(detail)});
  };
  using K = Difference::Kind;

  for (const EntryResult& e : result.entries) {
    ++report.entries_checked;
    seen.insert(e.name);
    report.descriptions[e.name] = std::filesystem::path(e.scenario).stem().string() + ", " + e.world + ", eps " +
                                  G(e.epsilon) + ", " + e.strategy;
    const auto it = by_name.find(e.name);
    if (it == by_name.end()) {
      add(K::kRegression, e.name, "entry", "-", "present", "not in the baseline: rebaseline to add it");
      continue;
    }
    const BaselineEntry& b = *it->second;
    auto identity = [&](const char* key, const std::string& before, const std::string& after) {
      if (before != after) add(K::kRegression, e.name, key, before, after, "the entry changed: rebaseline");
    };
    identity("world", b.world, e.world);
    identity("epsilon", G(b.epsilon), G(e.epsilon));
    identity("strategy", b.strategy, e.strategy);
    if (b.status != e.status) {
      const bool better = e.status == "converged";
      add(better ? K::kImprovement : K::kRegression, e.name, "status", b.status, e.status,
          e.message.empty() ? "" : e.message);
    }
    if (b.genus != e.genus) {
      add(K::kRegression, e.name, "topology.genus", GenusText(b.genus), GenusText(e.genus), "topology changed");
    }
    if (b.closed != e.closed) {
      add(K::kRegression, e.name, "topology.closed", b.closed ? "true" : "false", e.closed ? "true" : "false",
          "topology changed");
    }
    const std::vector<BaselineCost> current = CheckedCosts(e);
    for (const CostSpec& spec : kCostSpecs) {
      const auto find = [&spec](const std::vector<BaselineCost>& costs) -> const BaselineCost* {
        for (const BaselineCost& c : costs) {
          if (c.name == spec.name) return &c;
        }
        return nullptr;
      };
      const BaselineCost* before = find(b.costs);
      const BaselineCost* after = find(current);
      if (!before && !after) continue;
      if (!after) {
        add(K::kRegression, e.name, spec.name, FormatValue(before->value, spec.kind), "-", "the run no longer reports it");
        continue;
      }
      if (!before) {
        add(K::kNote, e.name, spec.name, "-", FormatValue(after->value, spec.kind), "not in the baseline");
        continue;
      }
      double relative = 0.0, absolute = 0.0;
      const char* unit = "";
      switch (spec.kind) {
        case CostKind::kCount: relative = t.counts_relative; break;
        case CostKind::kLength: relative = t.lengths_relative; absolute = t.lengths_absolute_m; unit = " m"; break;
        case CostKind::kTime: relative = t.times_relative; absolute = t.times_absolute_s; unit = " s"; break;
      }
      const double x0 = before->value, x1 = after->value;
      const double allowed = relative * std::max(std::abs(x0), std::abs(x1)) + absolute;
      if (std::abs(x1 - x0) <= allowed) continue;
      // Appended piece by piece: "+" + a temporary string draws GCC 12's -Wrestrict false positive.
      std::string change = x1 > x0 ? "+" : "";
      if (x0 != 0.0) change += G(100.0 * (x1 - x0) / std::abs(x0)), change += '%';
      else change += G(x1 - x0), change += unit;
      add(x1 > x0 ? K::kRegression : K::kImprovement, e.name, spec.name, FormatValue(x0, spec.kind),
          FormatValue(x1, spec.kind), change + ", tolerance " + G(relative) + " relative" +
              (absolute > 0 ? " + " + G(absolute) + unit : ""));
    }
  }
  for (const BaselineEntry& b : baseline.entries) {
    if (!seen.count(b.name)) {
      add(K::kRegression, b.name, "entry", "present", "-", "in the baseline but not run by the suite");
    }
  }
  return report;
}

std::string CheckReport::Text() const {
  std::ostringstream out;
  out << "check against " << baseline_path << ":\n";
  std::vector<std::string> order;
  for (const Difference& d : differences) {
    if (std::find(order.begin(), order.end(), d.entry) == order.end()) order.push_back(d.entry);
  }
  size_t key_width = 8;
  for (const Difference& d : differences) key_width = std::max(key_width, d.key.size());
  int entries_regressed = 0;
  for (const std::string& name : order) {
    bool regressed = false, improved = false;
    for (const Difference& d : differences) {
      if (d.entry != name) continue;
      regressed |= d.kind == Difference::Kind::kRegression;
      improved |= d.kind == Difference::Kind::kImprovement;
    }
    entries_regressed += regressed;
    const auto description = descriptions.find(name);
    out << "  " << name << (description == descriptions.end() ? "" : " (" + description->second + ")") << ": "
        << (regressed ? "REGRESSED" : improved ? "improved" : "changed") << "\n";
    for (const Difference& d : differences) {
      if (d.entry != name) continue;
      const char* tag = d.kind == Difference::Kind::kRegression ? "worse" : d.kind == Difference::Kind::kImprovement ? "better" : "note";
      std::string key = d.key;
      key.resize(key_width, ' ');
      out << "    " << tag << (std::string(tag).size() < 6 ? std::string(6 - std::string(tag).size(), ' ') : "") << " "
          << key << "  " << d.before << " -> " << d.after << (d.detail.empty() ? "" : "  (" + d.detail + ")") << "\n";
    }
  }
  size_t changed_run = 0;  // entries of the run with a difference (baseline-only entries are not in the run)
  for (const std::string& name : order) {
    changed_run += std::any_of(differences.begin(), differences.end(), [&name](const Difference& d) {
      return d.entry == name && !(d.key == "entry" && d.after == "-");
    });
  }
  const size_t unchanged = entries_checked - std::min(entries_checked, changed_run);
  out << "  " << entries_checked << " entries checked, " << unchanged << " unchanged, " << regressions()
      << " regression" << (regressions() == 1 ? "" : "s") << " in " << entries_regressed << " entr"
      << (entries_regressed == 1 ? "y" : "ies") << ", " << improvements() << " improvement"
      << (improvements() == 1 ? "" : "s") << "\n";
  if (!passed()) {
    out << "FAILED. If the change is intended, rebaseline with: " << command << "\n";
  } else if (improvements() > 0) {
    out << "PASSED with improvements; keep them by rebaselining: " << command << "\n";
  } else {
    out << "PASSED\n";
  }
  return out.str();
}

}  // namespace shapeprobe::bench
