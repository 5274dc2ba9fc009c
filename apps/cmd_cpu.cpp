// taihri cpu: the CPU features found and the kernel path each op runs with, so a log from a board
// or an emulated core says what was used. TAIHRI_ISA forces a path here as everywhere else.
#include <cstdio>
#include <string>

#include "apps/command.h"
#include "apps/flags.h"
#include "kernels/cpu_features.h"
#include "kernels/dispatch.h"

TAIHRI_COMMAND(cpu, "print the CPU features found and the kernel paths chosen for them") {
  taihri::app::Flags flags(args, {}, {"help"});
  if (flags.has("help") || !flags.positionals().empty()) {
    std::fprintf(stderr, "usage: taihri cpu   (TAIHRI_ISA=<isa> forces a kernel path)\n");
    return flags.has("help") ? 0 : 2;
  }
  namespace k = taihri::kernels;
  std::string supported;
  for (k::Isa isa : k::supported_isas()) supported += std::string(supported.empty() ? "" : " ") + k::isa_name(isa);
  std::printf("cpu features: %s\n", k::describe(k::cpu_features()).c_str());
  std::printf("supported isas: %s\n", supported.c_str());
  std::printf("best isa: %s\n", k::isa_name(k::best_isa()));
  std::printf("%s\n", k::describe_kernels().c_str());
  return 0;
}
