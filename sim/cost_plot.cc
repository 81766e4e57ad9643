#include "sim/cost_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <stdexcept>

namespace shapeprobe::sim {
namespace {

constexpr int kMarginLeft = 78;    // [px] room for the y tick labels
constexpr int kMarginRight = 20;   // [px]
constexpr int kMarginTop = 28;     // [px] panel title
constexpr int kMarginBottom = 40;  // [px] x tick labels and axis name
constexpr int kTicks = 5;

std::string Num(double v) {
  char b[32];
  if (v != 0.0 && (std::fabs(v) >= 1e5 || std::fabs(v) < 1e-2)) std::snprintf(b, sizeof b, "%.2e", v);
  else std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else if (c == '"') out += "&quot;";
    else out += c;
  }
  return out;
}

// A "nice" upper bound for an axis starting at 0.
double NiceMax(double v) {
  if (!(v > 0.0)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(v)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0}) {
    if (m * p >= v) return m * p;
  }
  return 10.0 * p;
}

void Panel(std::string* svg, int top, const CostPlotOptions& o, const std::vector<CostPoint>& curve,
           const std::string& title, const std::string& y_name, const std::string& colour,
           const std::function<double(const CostPoint&)>& y_of) {
  const int x0 = kMarginLeft, x1 = o.width - kMarginRight;
  const int y0 = top + o.panel_height - kMarginBottom, y1 = top + kMarginTop;
  double max_x = 0.0, max_y = 0.0;
  for (const CostPoint& p : curve) {
    max_x = std::max(max_x, double(p.samples));
    max_y = std::max(max_y, y_of(p));
  }
  max_x = NiceMax(max_x);
  max_y = NiceMax(max_y);
  auto X = [&](double v) { return x0 + (x1 - x0) * v / max_x; };
  auto Y = [&](double v) { return y0 - (y0 - y1) * v / max_y; };
  char b[256];
  *svg += "<text x=\"" + std::to_string(x0) + "\" y=\"" + std::to_string(top + 18) +
          "\" font-size=\"14\" font-weight=\"bold\">" + Escape(title) + "</text>\n";
  for (int i = 0; i <= kTicks; ++i) {
    const double vx = max_x * i / kTicks, vy = max_y * i / kTicks;
    std::snprintf(b, sizeof b,
                  "<line x1=\"%.1f\" y1=\"%d\" x2=\"%.1f\" y2=\"%d\" stroke=\"#ddd\"/>"
                  "<text x=\"%.1f\" y=\"%d\" font-size=\"11\" text-anchor=\"middle\">%s</text>\n",
                  X(vx), y1, X(vx), y0, X(vx), y0 + 15, Num(vx).c_str());
    *svg += b;
    std::snprintf(b, sizeof b,
                  "<line x1=\"%d\" y1=\"%.1f\" x2=\"%d\" y2=\"%.1f\" stroke=\"#ddd\"/>"
                  "<text x=\"%d\" y=\"%.1f\" font-size=\"11\" text-anchor=\"end\">%s</text>\n",
                  x0, Y(vy), x1, Y(vy), x0 - 6, Y(vy) + 4, Num(vy).c_str());
    *svg += b;
  }
  std::snprintf(b, sizeof b,
                "<rect x=\"%d\" y=\"%d\" width=\"%d\" height=\"%d\" fill=\"none\" stroke=\"#444\"/>\n", x0, y1,
                x1 - x0, y0 - y1);
  *svg += b;
  std::snprintf(b, sizeof b, "<text x=\"%d\" y=\"%d\" font-size=\"12\" text-anchor=\"middle\">samples N</text>\n",
                (x0 + x1) / 2, y0 + 32);
  *svg += b;
  std::snprintf(b, sizeof b,
                "<text x=\"14\" y=\"%d\" font-size=\"12\" text-anchor=\"middle\" transform=\"rotate(-90 14 %d)\">%s"
                "</text>\n",
                (y0 + y1) / 2, (y0 + y1) / 2, Escape(y_name).c_str());
  *svg += b;
  if (curve.empty()) {
    std::snprintf(b, sizeof b, "<text x=\"%d\" y=\"%d\" font-size=\"13\" text-anchor=\"middle\">no samples</text>\n",
                  (x0 + x1) / 2, (y0 + y1) / 2);
    *svg += b;
    return;
  }
  *svg += "<polyline fill=\"none\" stroke=\"" + colour + "\" stroke-width=\"2\" points=\"";
  for (const CostPoint& p : curve) {
    std::snprintf(b, sizeof b, "%.2f,%.2f ", X(double(p.samples)), Y(y_of(p)));
    *svg += b;
  }
  *svg += "\"/>\n";
}

}  // namespace

void CostPlotOptions::Validate() const {
  if (width < 200) throw std::invalid_argument("CostPlotOptions.width = " + std::to_string(width) + " (allowed: >= 200)");
  if (panel_height < 100) {
    throw std::invalid_argument("CostPlotOptions.panel_height = " + std::to_string(panel_height) +
                                " (allowed: >= 100)");
  }
}

std::string CostPlotSvg(const std::vector<CostPoint>& curve, const CostPlotOptions& o) {
  o.Validate();
  const int caption = 24;
  const int height = caption + 2 * o.panel_height;
  std::string svg = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" +
                    std::to_string(o.width) + "\" height=\"" + std::to_string(height) + "\" viewBox=\"0 0 " +
                    std::to_string(o.width) + " " + std::to_string(height) +
                    "\" font-family=\"sans-serif\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  std::string head = o.title.empty() ? "costs" : o.title;
  if (o.epsilon > 0.0) head += "  (epsilon " + Num(o.epsilon) + ")";
  if (!curve.empty()) {
    const CostPoint& e = curve.back();
    head += ": N = " + std::to_string(e.samples) + ", probes = " + std::to_string(e.probes) +
            ", displacement = " + Num(e.displacement) + " m";
  }
  svg += "<text x=\"10\" y=\"17\" font-size=\"13\">" + Escape(head) + "</text>\n";
  Panel(&svg, caption, o, curve, "probing cost: physical rays", "probes", "#c0392b",
        [](const CostPoint& p) { return double(p.probes); });
  Panel(&svg, caption + o.panel_height, o, curve, "displacement cost: executed motion", "displacement [m]",
        "#2471a3", [](const CostPoint& p) { return p.displacement; });
  svg += "</svg>\n";
  return svg;
}

}  // namespace shapeprobe::sim
