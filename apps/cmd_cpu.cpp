// taihri cpu: the CPU features found and the kernel path each op runs with, so a log from a board
// or an emulated core says what was used. TAIHRI_ISA forces a path here as everywhere else.
#include <cstdio>
#include <string>

#include "apps/command.h"
#include "apps/flags.h"
#include "kernels/cpu_features.h"
#include "kernels/dispatch.h"

namespace {

const taihri::app::CommandSpec kCpuSpec{
    "",
    {},
    {},
    0,
    "TAIHRI_ISA=<isa> (one of the supported isas it lists) forces a kernel path, here as in every command.\n"};

}  // namespace

TAIHRI_COMMAND(cpu, kUser, "print the CPU features found and the kernel paths chosen for them", kCpuSpec) {
  namespace k = taihri::kernels;
  std::string supported;
  for (k::Isa isa : k::supported_isas()) supported += std::string(supported.empty() ? "" : " ") + k::isa_name(isa);
  std::printf("cpu features: %s\n", k::describe(k::cpu_features()).c_str());
  std::printf("supported isas: %s\n", supported.c_str());
  std::printf("best isa: %s\n", k::isa_name(k::best_isa()));
  std::printf("%s\n", k::describe_kernels().c_str());
  return 0;
}
