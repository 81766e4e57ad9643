#include "bench/suite/report.h"

#include "bench/suite/baseline.h"  // GenusText

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

namespace shapeprobe::bench {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

std::string Fixed(double value, int digits) {
  char buffer[48];
  std::snprintf(buffer, sizeof(buffer), "%.*f", digits, value);
  return buffer;
}

std::string Full(double value) {
  char buffer[48];
  std::snprintf(buffer, sizeof(buffer), "%.17g", value);
  return buffer;
}

std::string Stem(const std::string& path) { return fs::path(path).stem().string(); }

struct Column {
  std::string header;
  bool numeric;
  std::function<std::string(const EntryResult&)> markdown;
  std::function<std::string(const EntryResult&)> csv;
};

std::vector<Column> Columns() {
  auto text = [](std::string header, std::function<std::string(const EntryResult&)> f) {
    return Column{std::move(header), false, f, f};
  };
  auto number = [](std::string header, int digits, std::function<double(const EntryResult&)> f) {
    return Column{std::move(header), true, [=](const EntryResult& e) { return Fixed(f(e), digits); },
                  [=](const EntryResult& e) { return Full(f(e)); }};
  };
  auto per_n = [](const EntryResult& e, double v) { return e.costs.samples > 0 ? v / double(e.costs.samples) : 0.0; };
  std::vector<Column> cols = {
      text("name", [](const EntryResult& e) { return e.name; }),
      text("scenario", [](const EntryResult& e) { return Stem(e.scenario); }),
      text("world", [](const EntryResult& e) { return e.world; }),
      number("eps", 3, [](const EntryResult& e) { return e.epsilon; }),
      text("strategy", [](const EntryResult& e) { return e.strategy; }),
      text("status", [](const EntryResult& e) { return e.status; }),
      number("N", 0, [](const EntryResult& e) { return double(e.costs.samples); }),
      number("facets", 0, [](const EntryResult& e) { return double(e.costs.facets); }),
      number("probes", 0, [](const EntryResult& e) { return double(e.costs.probes); }),
      number("requests", 0, [](const EntryResult& e) { return double(e.costs.probe_requests); }),
      number("probes/N", 2, [=](const EntryResult& e) { return per_n(e, double(e.costs.probes)); }),
      number("LB/N", 2, [=](const EntryResult& e) { return per_n(e, double(e.costs.final_edges)); }),
      number("disp [m]", 2, [](const EntryResult& e) { return e.costs.displacement_total; }),
      number("detect [m]", 2, [](const EntryResult& e) { return e.costs.displacement_detection; }),
      number("position [m]", 2, [](const EntryResult& e) { return e.costs.displacement_positioning; }),
      number("disp/(N eps)", 2,
             [=](const EntryResult& e) { return per_n(e, e.costs.displacement_total) / e.epsilon; }),
      Column{"robot [s]", true,
             [](const EntryResult& e) { return e.robot_time_s ? Fixed(*e.robot_time_s, 2) : std::string("-"); },
             [](const EntryResult& e) { return e.robot_time_s ? Full(*e.robot_time_s) : std::string(""); }},
      text("genus", [](const EntryResult& e) { return GenusText(e.genus); }),
      text("closed", [](const EntryResult& e) { return std::string(e.closed ? "yes" : "no"); }),
      number("core [s]", 2, [](const EntryResult& e) { return e.costs.time_core_s; }),
      number("wall [s]", 2, [](const EntryResult& e) { return e.wall_s; }),
  };
  return cols;
}

std::string CsvEscape(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

std::string XmlEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

void WriteFile(const fs::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  if (!out.flush()) throw std::runtime_error(path.string() + ": cannot write");
}

/// A log10 axis over [lo, hi] rounded out to decades.
struct LogAxis {
  double lo_decade = 0.0, hi_decade = 1.0;
  void Fit(double lo, double hi) {
    lo_decade = std::floor(std::log10(lo));
    hi_decade = std::ceil(std::log10(hi));
    if (hi_decade <= lo_decade) hi_decade = lo_decade + 1.0;
  }
  double Fraction(double v) const { return (std::log10(v) - lo_decade) / (hi_decade - lo_decade); }
};

}  // namespace

std::string PartialNote(const SuiteResult& result) {
  return "Partial: stopped after " + std::to_string(result.entries.size()) + " of " +
         std::to_string(result.suite_entries) + " entries; only the finished ones are here.";
}

std::string SuiteMarkdown(const SuiteResult& result) {
  const std::vector<Column> cols = Columns();
  std::ostringstream out;
  if (result.partial) out << PartialNote(result) << "\n\n";
  out << "|";
  for (const Column& c : cols) out << " " << c.header << " |";
  out << "\n|";
  for (const Column& c : cols) out << (c.numeric ? " ---: |" : " --- |");
  out << "\n";
  for (const EntryResult& e : result.entries) {
    out << "|";
    for (const Column& c : cols) out << " " << c.markdown(e) << " |";
    out << "\n";
  }
  out << "\ndisp = displacement.total = detect + position (Section 5.3); disp/(N eps) is shared/DESIGN.md's normalised "
         "figure. LB/N: final_edges / N, the Voronoi edges meeting Omega with an active endpoint at the end, a "
         "lower bound on probes/N for any edge-by-edge certification (issue 9; not checked). robot: the robot's "
         "execution time where the device has one. genus: per component of the output mesh; closed: a closed "
         "manifold. core/wall: time in the algorithm / for the whole entry (not checked).\n";
  bool header = false;
  for (const EntryResult& e : result.entries) {
    if (e.message.empty()) continue;
    if (!header) out << "\nMessages:\n";
    header = true;
    out << "- " << e.name << ": " << e.status << ": " << e.message << "\n";
  }
  return out.str();
}

std::string SuiteCsv(const SuiteResult& result) {
  const std::vector<Column> cols = Columns();
  std::ostringstream out;
  for (size_t i = 0; i < cols.size(); ++i) out << (i ? "," : "") << CsvEscape(cols[i].header);
  out << "\n";
  for (const EntryResult& e : result.entries) {
    for (size_t i = 0; i < cols.size(); ++i) out << (i ? "," : "") << CsvEscape(cols[i].csv(e));
    out << "\n";
  }
  return out.str();
}

std::string SuiteJson(const SuiteResult& result) {
  Json entries = Json::array();
  for (const EntryResult& e : result.entries) {
    const Costs& c = e.costs;
    Json costs = {{"samples", c.samples},
                  {"facets", c.facets},
                  {"probes", c.probes},
                  {"probe_requests", c.probe_requests},
                  {"displacement", {{"total", c.displacement_total},
                                    {"detection", c.displacement_detection},
                                    {"positioning", c.displacement_positioning}}},
                  {"voronoi_vertices_created", c.voronoi_vertices_created},
                  {"roadmap_nodes", c.roadmap_nodes},
                  {"final_edges", c.final_edges},
                  {"time", {{"core_s", c.time_core_s}, {"device_s", c.time_device_s}}}};
    if (e.robot_time_s) costs["robot_time_s"] = *e.robot_time_s;
    Json device = Json::object();
    for (const auto& [k, v] : e.device_metrics) device[k] = std::isfinite(v) ? Json(v) : Json(nullptr);
    entries.push_back(Json{{"name", e.name},
                           {"scenario", e.scenario},
                           {"world", e.world},
                           {"epsilon", e.epsilon},
                           {"strategy", e.strategy},
                           {"status", e.status},
                           {"message", e.message},
                           {"costs", costs},
                           {"topology", {{"genus", e.genus}, {"closed", e.closed}}},
                           {"wall_s", e.wall_s},
                           {"device", device}});
  }
  // "partial" as in a run's metrics.json: the suite stopped (Ctrl-C) before its last entry finished.
  return Json{{"suite", result.suite_path},
              {"name", result.suite_name},
              {"partial", result.partial},
              {"suite_entries", result.suite_entries},
              {"entries", entries}}
             .dump(2) +
         "\n";
}

std::string SuiteSvg(const SuiteResult& result) {
  struct Point {
    double n, probes, displacement;
  };
  std::map<std::string, std::vector<Point>> series;  // "scenario / strategy" -> points
  std::vector<std::string> order;
  for (const EntryResult& e : result.entries) {
    if (e.costs.samples <= 0) continue;
    const std::string key = Stem(e.scenario) + " / " + e.strategy;
    if (!series.count(key)) order.push_back(key);
    series[key].push_back({double(e.costs.samples), std::max(1.0, double(e.costs.probes)),
                           std::max(1e-3, e.costs.displacement_total)});
  }
  for (auto& [key, points] : series) {
    std::sort(points.begin(), points.end(), [](const Point& a, const Point& b) { return a.n < b.n; });
  }
  constexpr double kPanelW = 420, kPanelH = 320, kLeft = 70, kTop = 40, kGap = 90, kBottom = 50;
  const double legend_h = 18.0 * static_cast<double>(order.size()) + 20.0;
  const double width = kLeft + 2 * kPanelW + kGap + 30;
  const double height = kTop + kPanelH + kBottom + legend_h;
  static const char* kColors[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
                                  "#e377c2", "#7f7f7f", "#bcbd22", "#17becf", "#000000", "#aec7e8"};
  std::ostringstream out;
  out << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height
      << "\" viewBox=\"0 0 " << width << " " << height << "\" font-family=\"sans-serif\" font-size=\"11\">\n";
  out << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  out << "<text x=\"" << kLeft << "\" y=\"20\" font-size=\"14\">" << XmlEscape(result.suite_name)
      << ": costs against samples N (log-log)" << (result.partial ? " -- " + XmlEscape(PartialNote(result)) : "")
      << "</text>\n";
  if (order.empty()) {
    out << "<text x=\"" << kLeft << "\" y=\"" << kTop + 20 << "\">no entry produced samples</text>\n</svg>\n";
    return out.str();
  }
  double n_lo = std::numeric_limits<double>::infinity(), n_hi = 0;
  double p_lo = n_lo, p_hi = 0, d_lo = n_lo, d_hi = 0;
  for (const auto& [key, points] : series) {
    for (const Point& p : points) {
      n_lo = std::min(n_lo, p.n), n_hi = std::max(n_hi, p.n);
      p_lo = std::min(p_lo, p.probes), p_hi = std::max(p_hi, p.probes);
      d_lo = std::min(d_lo, p.displacement), d_hi = std::max(d_hi, p.displacement);
    }
  }
  LogAxis x;
  x.Fit(n_lo, n_hi);
  struct Panel {
    const char* title;
    const char* y_label;
    double Point::*field;
    LogAxis y;
    double x0;
  };
  Panel panels[2] = {{"probes (physical rays)", "probes", &Point::probes, {}, kLeft},
                     {"displacement.total [m]", "displacement [m]", &Point::displacement, {}, kLeft + kPanelW + kGap}};
  panels[0].y.Fit(p_lo, p_hi);
  panels[1].y.Fit(d_lo, d_hi);
  for (const Panel& panel : panels) {
    auto px = [&](double v) { return panel.x0 + x.Fraction(v) * kPanelW; };
    auto py = [&](double v) { return kTop + (1.0 - panel.y.Fraction(v)) * kPanelH; };
    out << "<g>\n<text x=\"" << panel.x0 << "\" y=\"" << kTop - 8 << "\" font-size=\"12\">" << panel.title << "</text>\n";
    out << "<rect x=\"" << panel.x0 << "\" y=\"" << kTop << "\" width=\"" << kPanelW << "\" height=\"" << kPanelH
        << "\" fill=\"none\" stroke=\"black\"/>\n";
    for (double d = x.lo_decade; d <= x.hi_decade; d += 1.0) {
      const double gx = px(std::pow(10.0, d));
      out << "<line x1=\"" << gx << "\" y1=\"" << kTop << "\" x2=\"" << gx << "\" y2=\"" << kTop + kPanelH
          << "\" stroke=\"#ddd\"/><text x=\"" << gx << "\" y=\"" << kTop + kPanelH + 15
          << "\" text-anchor=\"middle\">1e" << static_cast<int>(d) << "</text>\n";
    }
    for (double d = panel.y.lo_decade; d <= panel.y.hi_decade; d += 1.0) {
      const double gy = py(std::pow(10.0, d));
      out << "<line x1=\"" << panel.x0 << "\" y1=\"" << gy << "\" x2=\"" << panel.x0 + kPanelW << "\" y2=\"" << gy
          << "\" stroke=\"#ddd\"/><text x=\"" << panel.x0 - 5 << "\" y=\"" << gy + 4
          << "\" text-anchor=\"end\">1e" << static_cast<int>(d) << "</text>\n";
    }
    out << "<text x=\"" << panel.x0 + kPanelW / 2 << "\" y=\"" << kTop + kPanelH + 32
        << "\" text-anchor=\"middle\">samples N</text>\n";
    out << "<text transform=\"translate(" << panel.x0 - 48 << "," << kTop + kPanelH / 2
        << ") rotate(-90)\" text-anchor=\"middle\">" << panel.y_label << "</text>\n";
    for (size_t s = 0; s < order.size(); ++s) {
      const char* color = kColors[s % std::size(kColors)];
      const std::vector<Point>& points = series.at(order[s]);
      if (points.size() > 1) {
        out << "<polyline fill=\"none\" stroke=\"" << color << "\" stroke-width=\"1.5\" points=\"";
        for (const Point& p : points) out << Fixed(px(p.n), 1) << "," << Fixed(py(p.*panel.field), 1) << " ";
        out << "\"/>\n";
      }
      for (const Point& p : points) {
        out << "<circle cx=\"" << Fixed(px(p.n), 1) << "\" cy=\"" << Fixed(py(p.*panel.field), 1)
            << "\" r=\"3.5\" fill=\"" << color << "\"><title>" << XmlEscape(order[s]) << ": N " << p.n << ", "
            << panel.y_label << " " << p.*panel.field << "</title></circle>\n";
      }
    }
    out << "</g>\n";
  }
  const double legend_y = kTop + kPanelH + kBottom + 10;
  for (size_t s = 0; s < order.size(); ++s) {
    const double y = legend_y + 18.0 * static_cast<double>(s);
    out << "<circle cx=\"" << kLeft + 5 << "\" cy=\"" << y << "\" r=\"4\" fill=\"" << kColors[s % std::size(kColors)]
        << "\"/><text x=\"" << kLeft + 15 << "\" y=\"" << y + 4 << "\">" << XmlEscape(order[s]) << "</text>\n";
  }
  out << "</svg>\n";
  return out.str();
}

void WriteSuiteReports(const std::string& dir, const SuiteResult& result) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error(dir + ": cannot create the output folder: " + ec.message());
  const fs::path d(dir);
  WriteFile(d / kTableMarkdownFile, SuiteMarkdown(result));
  WriteFile(d / kTableCsvFile, SuiteCsv(result));
  WriteFile(d / kResultsJsonFile, SuiteJson(result));
  WriteFile(d / kCostsSvgFile, SuiteSvg(result));
}

}  // namespace shapeprobe::bench
