// Subcommands of the `taihri` program. Each apps/cmd_*.cpp registers one with
// TAIHRI_COMMAND(name, kind, summary, spec) { ... }, where spec is its CommandSpec (apps/flags.h);
// main() parses the command line with that spec, answers --help from it and calls the body with
// the parsed flags. Underscores in the C++ name become dashes (make_random -> `taihri make-random`).
#pragma once

#include <map>
#include <string>

#include "apps/flags.h"

namespace taihri::app {

// What `taihri --help` lists first: what a user runs, then the tools of the project's own tests.
enum class CommandKind { kUser, kDeveloper };

using CommandFn = int (*)(const Flags& flags);

struct Command {
  CommandKind kind;
  std::string summary;
  const CommandSpec* spec;
  CommandFn run;
};

std::map<std::string, Command>& command_table();

struct CommandRegistrar {
  CommandRegistrar(const char* name, CommandKind kind, const char* summary, const CommandSpec* spec, CommandFn fn) {
    std::string cli_name = name;
    for (char& c : cli_name) {
      if (c == '_') c = '-';
    }
    command_table()[cli_name] = Command{kind, summary, spec, fn};
  }
};

}  // namespace taihri::app

#define TAIHRI_COMMAND(name, kind, summary, spec)                                                       \
  static int taihri_cmd_##name(const ::taihri::app::Flags& flags);                                      \
  static ::taihri::app::CommandRegistrar taihri_cmd_registrar_##name(#name, ::taihri::app::CommandKind::kind, \
                                                                     summary, &(spec), taihri_cmd_##name); \
  static int taihri_cmd_##name([[maybe_unused]] const ::taihri::app::Flags& flags)
