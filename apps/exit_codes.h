// Exit codes of the `shapeprobe` command (README.md, `shapeprobe --help`).
#pragma once

#include "core/prober.h"

namespace shapeprobe::apps {

inline constexpr int kExitConverged = 0;        ///< the run converged; `validate`: the scenario is valid
inline constexpr int kExitInternalError = 1;    ///< an exception after probing started (partial outputs written)
inline constexpr int kExitInvalidInput = 2;     ///< bad scenario, bad --set, bad usage, status invalid_input
inline constexpr int kExitBudgetExhausted = 3;  ///< a budget ended the run (partial outputs written)
inline constexpr int kExitDeviceFault = 4;      ///< the device faulted (partial outputs written)
inline constexpr int kExitInterrupted = 130;    ///< SIGINT (Ctrl-C) during the run (partial outputs written)

/// The text of `--help` that lists the codes above.
inline constexpr const char* kExitCodesHelp =
    "Exit codes:\n"
    "  0    converged (validate: the scenario is valid)\n"
    "  1    internal error (partial outputs are written when probing had started)\n"
    "  2    invalid input: bad scenario, bad --set, bad command line, or status invalid_input\n"
    "  3    budget exhausted (partial outputs written)\n"
    "  4    device fault (partial outputs written)\n"
    "  130  interrupted by Ctrl-C (partial outputs written)\n";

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
