// `taihri <command> [args]`: parses the command line with the command's spec and dispatches;
// `--help` and `help CMD` print to stdout, a usage mistake is one line on stderr and exit 2, every
// other taihri::Error one line on stderr and exit 1.
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "apps/command.h"
#include "apps/flags.h"
#include "taihri/error.h"
#include "taihri/version.h"

namespace taihri::app {

std::map<std::string, Command>& command_table() {
  static std::map<std::string, Command> table;
  return table;
}

}  // namespace taihri::app

namespace {

using taihri::app::CommandKind;

void print_overview(std::FILE* out) {
  std::fprintf(out,
               "usage: taihri <command> [flags]      taihri <command> --help (or taihri help <command>): its flags\n"
               "       taihri --version\n");
  for (CommandKind kind : {CommandKind::kUser, CommandKind::kDeveloper}) {
    std::fprintf(out, "\n%s\n", kind == CommandKind::kUser ? "commands:" : "developer commands (the project's tests and benchmarks):");
    for (const auto& [name, cmd] : taihri::app::command_table()) {
      if (cmd.kind == kind) std::fprintf(out, "  %-16s %s\n", name.c_str(), cmd.summary.c_str());
    }
  }
}

const taihri::app::Command* find_command(const std::string& name) {
  auto& table = taihri::app::command_table();
  auto it = table.find(name);
  if (it != table.end()) return &it->second;
  std::fprintf(stderr, "taihri: unknown command '%s' (taihri --help lists them)\n", name.c_str());
  return nullptr;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "taihri: no command given\n");
    print_overview(stderr);
    return 2;
  }
  const std::string first = argv[1];
  if (first == "--help" || first == "-h" || (first == "help" && argc == 2)) {
    print_overview(stdout);
    return 0;
  }
  if (first == "--version") {
    std::printf("taihri %s\n", TAIHRI_VERSION_STRING);
    return 0;
  }
  if (first == "help") {
    if (argc > 3) {
      std::fprintf(stderr, "taihri help: give one command, e.g. taihri help run\n");
      return 2;
    }
    const taihri::app::Command* cmd = find_command(argv[2]);
    if (!cmd) return 2;
    std::fputs(taihri::app::command_help(argv[2], cmd->summary, *cmd->spec).c_str(), stdout);
    return 0;
  }
  const taihri::app::Command* cmd = find_command(first);
  if (!cmd) return 2;
  const std::vector<std::string> args(argv + 2, argv + argc);
  try {
    const taihri::app::Flags flags(args, *cmd->spec);
    if (flags.help()) {
      std::fputs(taihri::app::command_help(first, cmd->summary, *cmd->spec).c_str(), stdout);
      return 0;
    }
    return cmd->run(flags);
  } catch (const taihri::app::UsageError& e) {
    std::fprintf(stderr, "taihri %s: error: %s (taihri %s --help lists the flags)\n", first.c_str(), e.what(),
                 first.c_str());
    return 2;
  } catch (const taihri::Error& e) {
    std::fprintf(stderr, "taihri %s: error: %s\n", first.c_str(), e.what());
    return 1;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "taihri %s: error: out of memory\n", first.c_str());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "taihri %s: internal error: %s\n", first.c_str(), e.what());
    return 1;
  }
}
