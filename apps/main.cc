// `shapeprobe`: learn the shape of an object by probing it (README.md). Subcommands live in apps/*_command.cc.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <functional>
#include <string>
#include <vector>

#include "apps/command_registry.h"
#include "apps/exit_codes.h"
#include "shapeprobe/version.h"
#include "sim/huge_pages.h"
#include "sim/mujoco/mujoco_device.h"

int main(int argc, char** argv) {
  shapeprobe::sim::UseHugePagesForHeap(argv);
  using namespace shapeprobe::apps;
  CLI::App app{"shapeprobe " SHAPEPROBE_VERSION
               ": learns the shape of an unknown smooth object by probing it with a laser\n"
               "(Boissonnat, Guibas, Oudot, \"Learning Smooth Shapes by Probing\", CGTA 2007).",
               "shapeprobe"};
  app.footer(kExitCodesHelp);
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string(SHAPEPROBE_VERSION " (CGAL " SHAPEPROBE_CGAL_VERSION ", MuJoCo ") +
                                        shapeprobe::sim::MujocoVersion() + ")");

  std::function<int()> chosen;
  for (const Command& command : RegisteredCommands()) {
    CLI::App* sub = app.add_subcommand(command.name, command.description);
    sub->footer(command.name == "run" ? kRunExitCodesHelp : ToolExitCodesHelp(command.name));  // bench sets its own
    std::function<int()> runner = command.setup(*sub);
    sub->callback([&chosen, runner] { chosen = runner; });
  }
  // A first word that is neither an option nor a subcommand: CLI11 would say only that a subcommand is required.
  if (argc > 1 && argv[1][0] != '-') {
    std::string names;
    bool known = false;
    for (const Command& command : RegisteredCommands()) {
      known |= command.name == argv[1];
      names += (names.empty() ? "" : ", ") + command.name;
    }
    if (!known) {
      std::fprintf(stderr, "shapeprobe: unknown subcommand '%s' (allowed: %s; shapeprobe --help)\n", argv[1],
                   names.c_str());
      return kExitInvalidInput;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ArgumentMismatch& e) {
    // CLI11 says "print was given a disallowed flag override" for --print=3: name the flag as it is written.
    const std::string what = e.what();
    const size_t at = what.find(" was given a disallowed flag override");
    if (at == std::string::npos) return app.exit(e) == 0 ? kExitConverged : kExitInvalidInput;
    const std::string flag = "--" + what.substr(0, at);
    std::string given = flag + "=...";
    for (int i = 1; i < argc; ++i)
      if (std::string(argv[i]).rfind(flag + "=", 0) == 0) given = argv[i];
    std::fprintf(stderr, "shapeprobe: %s: %s is a flag and takes no value\n", given.c_str(), flag.c_str());
    return kExitInvalidInput;
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitConverged : kExitInvalidInput;
  }
  try {
    return chosen ? chosen() : kExitInvalidInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shapeprobe: internal error: %s\n", e.what());
  } catch (...) {
    std::fprintf(stderr, "shapeprobe: internal error: unknown exception\n");
  }
  return kExitInternalError;
}
