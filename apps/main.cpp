// `taihri <command> [args]`: dispatches to the registered subcommands and turns every
// taihri::Error into one line on stderr and exit code 1.
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "apps/command.h"
#include "taihri/error.h"
#include "taihri/version.h"

namespace taihri::app {

std::map<std::string, Command>& command_table() {
  static std::map<std::string, Command> table;
  return table;
}

}  // namespace taihri::app

static void print_usage() {
  std::fprintf(stderr, "usage: taihri <command> [options]\n\ncommands:\n");
  for (const auto& [name, cmd] : taihri::app::command_table()) {
    std::fprintf(stderr, "  %-16s %s\n", name.c_str(), cmd.summary.c_str());
  }
}

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    print_usage();
    return argc < 2 ? 2 : 0;
  }
  if (std::string(argv[1]) == "--version") {
    std::printf("taihri %s\n", TAIHRI_VERSION_STRING);
    return 0;
  }
  auto& table = taihri::app::command_table();
  auto it = table.find(argv[1]);
  if (it == table.end()) {
    std::fprintf(stderr, "taihri: unknown command '%s'\n", argv[1]);
    print_usage();
    return 2;
  }
  std::vector<std::string> args(argv + 2, argv + argc);
  try {
    return it->second.run(args);
  } catch (const taihri::Error& e) {
    std::fprintf(stderr, "taihri %s: error: %s\n", argv[1], e.what());
    return 1;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "taihri %s: error: out of memory\n", argv[1]);
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "taihri %s: internal error: %s\n", argv[1], e.what());
    return 1;
  }
}
