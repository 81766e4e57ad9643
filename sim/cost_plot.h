// The cost plot of `shapeprobe render` (issue 7): the probing cost (physical rays) and the displacement cost
// (executed motion) against the number of samples N, as in Section 5 of the paper. SVG text, no library.
#pragma once

#include <string>
#include <vector>

#include "sim/replay.h"

namespace shapeprobe::sim {

struct CostPlotOptions {
  int width = 720;           ///< [px], >= 200
  int panel_height = 260;    ///< height of each of the two panels [px], >= 100
  std::string title;         ///< e.g. the run's name; empty: none
  double epsilon = 0.0;      ///< shown in the caption when > 0 [m]
  /// @throws std::invalid_argument naming the field and its allowed range.
  void Validate() const;
};

/// An SVG document with two panels: probes against samples, displacement [m] against samples, one polyline
/// each through `curve` (in order). An empty curve gives the axes and a "no samples" note.
std::string CostPlotSvg(const std::vector<CostPoint>& curve, const CostPlotOptions& options);

}  // namespace shapeprobe::sim
