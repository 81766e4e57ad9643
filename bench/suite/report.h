// What a suite run writes: the cost table as markdown and CSV, every record as JSON, and a plot of probes
// and displacement against the number of samples (SVG, log-log, one series per scenario and strategy).
//
//   DIR/table.md   DIR/table.csv   DIR/results.json   DIR/costs.svg   (and DIR/check.txt after --check)
#pragma once

#include <string>

#include "bench/suite/suite.h"

namespace shapeprobe::bench {

inline constexpr const char* kTableMarkdownFile = "table.md";
inline constexpr const char* kTableCsvFile = "table.csv";
inline constexpr const char* kResultsJsonFile = "results.json";
inline constexpr const char* kCostsSvgFile = "costs.svg";
inline constexpr const char* kCheckFile = "check.txt";

/// "Partial: stopped after 2 of 40 entries; ...": what the reports of a suite stopped early (SuiteResult::partial)
/// say first.
std::string PartialNote(const SuiteResult& result);

/// One row per entry: name, scenario, world, epsilon, strategy, status, N, facets, probes, probe_requests,
/// probes/N, LB/N (final_edges/N, a lower bound on probes/N), displacement total / detection / positioning
/// [m], displacement/(N eps), robot time [s], genus, closed, core and wall time [s].
std::string SuiteMarkdown(const SuiteResult& result);
/// The same columns; numbers with 17 significant digits.
std::string SuiteCsv(const SuiteResult& result);
/// {"suite", "name", "partial", "suite_entries", "entries": [{name, scenario, ..., "costs": {DESIGN.md names},
/// "topology", "device"}]}.
std::string SuiteJson(const SuiteResult& result);
/// Two log-log panels, probes vs N and displacement.total vs N; a polyline per (scenario, strategy) through
/// its entries sorted by N, a point per entry. Entries without samples are left out.
std::string SuiteSvg(const SuiteResult& result);

/// Creates `dir` and writes the four files. @throws std::runtime_error naming the file that cannot be written.
void WriteSuiteReports(const std::string& dir, const SuiteResult& result);

}  // namespace shapeprobe::bench
