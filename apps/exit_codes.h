// Exit codes of the `shapeprobe` command (README.md, `shapeprobe --help`).
#pragma once

#include <string>

#include "core/prober.h"

namespace shapeprobe::apps {

inline constexpr int kExitConverged = 0;        ///< the run converged; `validate`: the scenario is valid
inline constexpr int kExitInternalError = 1;    ///< an exception after probing started (partial outputs written)
inline constexpr int kExitInvalidInput = 2;     ///< bad scenario, bad --set, bad usage, status invalid_input
inline constexpr int kExitBudgetExhausted = 3;  ///< a budget ended the run (partial outputs written)
inline constexpr int kExitDeviceFault = 4;      ///< the device faulted (partial outputs written)
inline constexpr int kExitInterrupted = 130;    ///< SIGINT (Ctrl-C) during the run (partial outputs written)

/// `shapeprobe --help`: every code of every subcommand.
inline constexpr const char* kExitCodesHelp =
    "Exit codes:\n"
    "  0    done: the run converged, the scenario is valid, the images or distances are written\n"
    "  1    internal error (a run writes partial outputs when probing had started)\n"
    "  2    invalid input: bad scenario, bad --set, bad run directory or mesh, bad command line, or status "
    "invalid_input\n"
    "  3    run: budget exhausted (partial outputs written)\n"
    "  4    run: device fault (partial outputs written)\n"
    "  5    bench: --check failed\n"
    "  130  run, bench: interrupted by Ctrl-C or SIGTERM (partial outputs written)\n";

/// `shapeprobe run --help`.
inline constexpr const char* kRunExitCodesHelp =
    "Exit codes:\n"
    "  0    converged\n"
    "  1    internal error (partial outputs are written when probing had started)\n"
    "  2    invalid input: bad scenario, bad --set, bad command line, or status invalid_input\n"
    "  3    budget exhausted (partial outputs written)\n"
    "  4    device fault (partial outputs written)\n"
    "  130  interrupted by Ctrl-C or SIGTERM (partial outputs written)\n";

/// `validate --help`, `compare --help`, `view --help`, `render --help` (ToolExitCodesHelp picks one).
inline constexpr const char* kValidateExitCodesHelp =
    "Exit codes:\n"
    "  0  the scenario is valid (its world built)\n"
    "  1  internal error\n"
    "  2  invalid input: bad scenario or --set, bad command line\n";
inline constexpr const char* kCompareExitCodesHelp =
    "Exit codes:\n"
    "  0  the distances are printed\n"
    "  1  internal error\n"
    "  2  invalid input: not a run directory, a mesh that does not read, bad --scale or --spacing, bad command "
    "line\n";
inline constexpr const char* kRenderExitCodesHelp =
    "Exit codes:\n"
    "  0  the images are written\n"
    "  1  internal error\n"
    "  2  invalid input: not a run directory (or one whose scenario no longer loads), bad --events, --size or "
    "--sheet, an output folder that cannot be made, bad command line\n";
inline constexpr const char* kViewExitCodesHelp =
    "Exit codes:\n"
    "  0  the viewer was closed (or the --frames were drawn)\n"
    "  1  internal error\n"
    "  2  invalid input: not a run directory, no display, bad --frames or --screenshot, bad command line\n";
inline const char* ToolExitCodesHelp(const std::string& command) {
  return command == "compare" ? kCompareExitCodesHelp
         : command == "render" ? kRenderExitCodesHelp
         : command == "view"   ? kViewExitCodesHelp
                               : kValidateExitCodesHelp;
}

inline int ExitCodeFor(RunStatus status) {
  switch (status) {
    case RunStatus::kConverged: return kExitConverged;
    case RunStatus::kBudgetExhausted: return kExitBudgetExhausted;
    case RunStatus::kDeviceFault: return kExitDeviceFault;
    case RunStatus::kInvalidInput: return kExitInvalidInput;
  }
  return kExitInternalError;
}

}  // namespace shapeprobe::apps
