// Subcommands of the `taihri` program. Each apps/cmd_*.cpp registers one with
// TAIHRI_COMMAND(name, summary) { ... }; main() dispatches on argv[1]. Underscores in the C++
// name become dashes on the command line (make_random -> `taihri make-random`).
#pragma once

#include <functional>
#include <map>
#include <string>
#include <vector>

namespace taihri::app {

using CommandFn = int (*)(const std::vector<std::string>& args);

struct Command {
  std::string summary;
  CommandFn run;
};

std::map<std::string, Command>& command_table();

struct CommandRegistrar {
  CommandRegistrar(const char* name, const char* summary, CommandFn fn) {
    std::string cli_name = name;
    for (char& c : cli_name) {
      if (c == '_') c = '-';
    }
    command_table()[cli_name] = Command{summary, fn};
  }
};

}  // namespace taihri::app

#define TAIHRI_COMMAND(name, summary)                                                    \
  static int taihri_cmd_##name(const std::vector<std::string>& args);                   \
  static ::taihri::app::CommandRegistrar taihri_cmd_registrar_##name(#name, summary,    \
                                                                     taihri_cmd_##name); \
  static int taihri_cmd_##name(const std::vector<std::string>& args)
