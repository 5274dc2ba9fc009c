// taihri inspect <file.taihri> [--config-only]
#include <cstdio>

#include "apps/command.h"
#include "apps/flags.h"
#include "runtime/model/model_file.h"

TAIHRI_COMMAND(inspect, "print a .taihri file's configuration and tensor table") {
  taihri::app::Flags flags(args, {}, {"config-only", "help"});
  if (flags.has("help") || flags.positionals().size() != 1) {
    std::fprintf(stderr, "usage: taihri inspect <file.taihri> [--config-only]\n");
    return flags.has("help") ? 0 : 2;
  }
  taihri::ModelFile f = taihri::ModelFile::open(flags.positionals()[0]);
  std::printf("file: %s\nformat version: %u\nsize: %llu bytes\ntokenizer section: %zu bytes\n\n",
              f.path().c_str(), f.version(), (unsigned long long)f.file_size(), f.tokenizer_section().size());
  std::printf("config:\n");
  for (const auto& [key, value] : taihri::describe_config(f.config())) {
    std::printf("  %-34s %s\n", key.c_str(), value.c_str());
  }
  if (flags.has("config-only")) return 0;
  std::printf("\ntensors: %zu\n", f.tensors().size());
  std::printf("  %-64s %-6s %-24s %14s %14s\n", "name", "dtype", "shape", "offset", "bytes");
  uint64_t total = 0;
  for (const auto& t : f.tensors()) {
    std::string shape = "[";
    for (size_t i = 0; i < t.shape.size(); ++i) shape += (i ? ", " : "") + std::to_string(t.shape[i]);
    shape += "]";
    std::string dtype = taihri::dtype_name(t.dtype);
    if (t.layout) dtype += "/L" + std::to_string(t.layout);
    std::printf("  %-64s %-6s %-24s %14llu %14llu\n", t.name.c_str(), dtype.c_str(), shape.c_str(),
                (unsigned long long)t.offset, (unsigned long long)t.size);
    total += t.size;
  }
  std::printf("  total tensor bytes: %llu\n", (unsigned long long)total);
  return 0;
}
