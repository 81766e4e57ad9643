// `shapeprobe bench SUITE.yaml [--out DIR] [--check BASELINE | --update-baseline BASELINE] [--set k=v]...`:
// runs a suite of scenarios (bench/suite/suite.h), writes the cost table (markdown, CSV), JSON and a plot, and
// checks the costs against a committed baseline or rewrites it (bench/suite/baseline.h). Progress goes to
// stderr; the table and the check's diff to stdout.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <ctime>
#include <exception>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "apps/cli_common.h"
#include "apps/command_registry.h"
#include "apps/exit_codes.h"
#include "bench/suite/baseline.h"
#include "bench/suite/report.h"
#include "bench/suite/suite.h"

namespace shapeprobe::apps {
namespace {

/// `--check` found a regression: a cost grew beyond its tolerance, a topology or status changed, or an entry
/// is missing on one side. Distinct from the run command's codes (3 budget, 4 device fault).
constexpr int kExitCheckFailed = 5;

constexpr const char* kBenchExitCodesHelp =
    "Exit codes:\n"
    "  0    every entry ran (and --check passed; improvements are reported, not failures)\n"
    "  1    internal error, or an entry's run threw (its row says status error)\n"
    "  2    invalid input: bad suite file, scenario, --set, baseline file (or one for another suite), or command "
    "line\n"
    "  5    --check failed: a cost grew beyond its tolerance, or a topology, status or entry changed\n"
    "  130  interrupted by Ctrl-C or SIGTERM: the finished entries' table and JSON written, marked partial; no "
    "check, no baseline\n";

struct BenchArgs {
  std::string suite;
  std::string out;
  std::string check;
  std::string update;
  std::vector<std::string> sets;
};

// Ctrl-C (or SIGTERM) stops the suite (InstallStopHandlers, cli_common.h): the entry running is abandoned at the
// core's next progress report (the torus at 0.02: 22-26 ms from the signal to the exit), and the entries that
// finished are written, marked partial (they were lost: the default action ended the process without a word).

/// argv[0] as this process was started (the huge-pages re-exec keeps it), for the baseline's command; plain
/// "shapeprobe" when it cannot be read.
std::string ProgramAsInvoked() {
  std::ifstream cmdline("/proc/self/cmdline", std::ios::binary);
  std::string argv0;
  if (!std::getline(cmdline, argv0, '\0') || argv0.empty()) return "shapeprobe";
  return argv0;
}

int Bench(const BenchArgs& args) {
  bench::SuiteOptions options;
  options.overrides = args.sets;
  options.log = [](const std::string& line) {
    std::fprintf(stderr, "%s\n", line.c_str());
    std::fflush(stderr);
  };
  // Every input before hours of runs, and before the output folder is made: the suite, its scenarios with the
  // overrides, and the baseline, which must be the suite's own (another suite's listed every entry as a
  // regression and then suggested overwriting it).
  bench::Suite suite;
  std::vector<sim::Scenario> scenarios;
  std::optional<bench::Baseline> baseline;
  try {
    suite = bench::LoadSuite(args.suite);
    if (!args.check.empty()) {
      baseline = bench::ReadBaseline(args.check);
      bench::CheckBaselineSuite(*baseline, args.check, args.suite);
    }
    scenarios = bench::LoadSuiteScenarios(suite, options);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shapeprobe bench: %s\n", e.what());
    return kExitInvalidInput;
  }
  // The outputs' folders before hours of runs: a folder that cannot be made is bad input, reported now.
  const std::string out = args.out.empty()
                              ? (std::filesystem::path("runs") / "bench" / suite.name).string()
                              : args.out;
  {
    std::error_code ec;
    std::filesystem::create_directories(out, ec);
    if (ec || !std::filesystem::is_directory(out, ec) || access(out.c_str(), W_OK | X_OK) != 0) {
      std::fprintf(stderr, "shapeprobe bench: --out %s: cannot create or write the output folder%s%s\n", out.c_str(),
                   ec ? ": " : "", ec ? ec.message().c_str() : "");
      return kExitInvalidInput;
    }
    if (!args.update.empty()) {
      const std::filesystem::path parent = std::filesystem::absolute(args.update).parent_path();
      std::string problem;
      if (std::filesystem::is_directory(args.update, ec)) problem = "is a folder, not a file";
      else if (!std::filesystem::is_directory(parent, ec) || access(parent.c_str(), W_OK | X_OK) != 0)
        problem = "its folder " + parent.string() + " is not a writable folder";
      else if (std::filesystem::exists(args.update, ec) && access(args.update.c_str(), W_OK) != 0)
        problem = "the file is not writable";
      if (!problem.empty()) {
        std::fprintf(stderr, "shapeprobe bench: --update-baseline %s: %s\n", args.update.c_str(), problem.c_str());
        return kExitInvalidInput;
      }
    }
  }
  InstallStopHandlers();  // they stay while the outputs are written (cli_common.h)
  options.stop = [] { return StopSignal() != 0; };
  bench::SuiteResult result;
  try {
    result = bench::RunSuite(suite, scenarios, options);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shapeprobe bench: internal error: %s\n", e.what());
    return kExitInternalError;
  }
  if (result.partial) {
    std::fprintf(stderr,
                 "shapeprobe bench: stopped: %s after %zu of %zu entries; writing the finished ones (partial)\n",
                 StopSignalText(),
                 result.entries.size(), result.suite_entries);
  }

  try {
    bench::WriteSuiteReports(out, result);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shapeprobe bench: %s\n", e.what());
    return kExitInternalError;
  }
  std::fputs(bench::SuiteMarkdown(result).c_str(), stdout);
  std::printf("\noutputs: %s/{%s,%s,%s,%s}\n", out.c_str(), bench::kTableMarkdownFile, bench::kTableCsvFile,
              bench::kResultsJsonFile, bench::kCostsSvgFile);
  if (result.partial) {
    // A check of some entries would report the others missing, and a baseline of some would drop the others.
    if (baseline) std::printf("not checked against %s: the suite did not finish\n", args.check.c_str());
    if (!args.update.empty()) std::printf("%s is not rewritten: the suite did not finish\n", args.update.c_str());
    return kExitInterrupted;
  }

  int errors = 0;
  for (const bench::EntryResult& e : result.entries) errors += e.status == "error";
  int code = errors > 0 ? kExitInternalError : kExitConverged;

  if (baseline) {
    bench::CheckReport report = bench::CheckAgainstBaseline(result, *baseline, args.check);
    // The rebaseline hint for the file checked, from here (the baseline stores the command that wrote it).
    std::string again = "shapeprobe bench " + args.suite;
    for (const std::string& set : args.sets) again += " --set '" + set + "'";
    report.command = again + " --update-baseline " + args.check;
    const std::string text = report.Text();
    std::printf("\n%s", text.c_str());
    std::ofstream file(std::filesystem::path(out) / bench::kCheckFile);
    file << text;
    if (!report.passed()) code = kExitCheckFailed;
  }
  if (!args.update.empty()) {
    if (errors > 0) {
      std::fprintf(stderr, "shapeprobe bench: %d entr%s failed with an error; the baseline %s is not rewritten\n",
                   errors, errors == 1 ? "y" : "ies", args.update.c_str());
      return kExitInternalError;
    }
    try {
      bench::WriteBaseline(args.update, bench::MakeBaseline(result, bench::BaselineCommand(ProgramAsInvoked(), args.suite,
                                                                                        args.sets, args.update)));
    } catch (const std::exception& e) {
      std::fprintf(stderr, "shapeprobe bench: %s\n", e.what());
      return kExitInternalError;
    }
    std::printf("\nbaseline written: %s (%zu entries)\n", args.update.c_str(), result.entries.size());
  }
  return code;
}

const bool kRegistered = RegisterCommand(
    {"bench", "Run a suite of scenarios; tabulate, plot and check the costs against a baseline", 30,
     [](CLI::App& sub) {
       auto args = std::make_shared<BenchArgs>();
       sub.add_option("suite", args->suite, "Suite file (YAML: name, entries: [{name, scenario, overrides, strategy}])")
           ->required()
           ->type_name("SUITE.yaml");
       sub.add_option("--out", args->out, "Output folder for table.md, table.csv, results.json, costs.svg, check.txt "
                                          "(default: runs/bench/<suite name>)")
           ->type_name("DIR");
       auto* check = sub.add_option("--check", args->check, "Compare the costs with this baseline; exit 5 on a regression")
                         ->type_name("BASELINE");
       auto* update = sub.add_option("--update-baseline", args->update, "Rewrite this baseline from the run")
                          ->type_name("BASELINE");
       check->excludes(update);
       sub.add_option("--set", args->sets, "Override key.path=value in every scenario (after the entry's own)")
           ->type_name("KEY=VALUE");
       sub.footer(kBenchExitCodesHelp);
       return [args] { return Bench(*args); };
     }});

}  // namespace
}  // namespace shapeprobe::apps
