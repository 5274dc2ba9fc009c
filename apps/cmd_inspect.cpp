// taihri inspect: a .taihri file's summary (weight types, parameter count), configuration and
// tensor table, as text or JSON.
#include <cstdio>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "apps/command.h"
#include "apps/flags.h"
#include "runtime/model/model_file.h"

namespace {

const taihri::app::CommandSpec kInspectSpec{
    "(<file.taihri> | --model FILE) [--config-only] [--json]",
    {
        {"model", "FILE", "the model file (or give it as the argument)", false, 'm'},
        {"config-only", "", "leave out the tensor table"},
        {"json", "", "write everything as one JSON object on standard output"},
    },
    {"file.taihri"},
    0,
    "The summary line counts parameters (tensor elements) and the bytes of each weight type.\n"};

std::string shape_text(const taihri::TensorInfo& t) {
  std::string shape = "[";
  for (size_t i = 0; i < t.shape.size(); ++i) shape += (i ? ", " : "") + std::to_string(t.shape[i]);
  return shape + "]";
}

uint64_t elements(const taihri::TensorInfo& t) {
  uint64_t n = 1;
  for (int64_t d : t.shape) n *= uint64_t(d);
  return n;
}

}  // namespace

TAIHRI_COMMAND(inspect, kUser, "print a .taihri file's summary, configuration and tensor table", kInspectSpec) {
  if (flags.has("model") == !flags.positionals().empty()) {
    throw taihri::app::UsageError("give the model file once: as the argument or with --model");
  }
  const std::string path = flags.has("model") ? flags.require("model") : flags.positionals()[0];
  const taihri::ModelFile f = taihri::ModelFile::open(path);
  uint64_t parameters = 0;
  std::map<std::string, uint64_t> bytes_by_type;
  for (const auto& t : f.tensors()) {
    parameters += elements(t);
    bytes_by_type[taihri::dtype_name(t.dtype)] += t.size;
  }
  if (flags.has("json")) {
    nlohmann::ordered_json out;
    out["file"] = f.path();
    out["format_version"] = f.version();
    out["size_bytes"] = f.file_size();
    out["parameters"] = parameters;
    out["bytes_by_type"] = bytes_by_type;
    out["tokenizer_bytes"] = f.tokenizer_section().size();
    nlohmann::ordered_json config = nlohmann::ordered_json::object();
    for (const auto& [key, value] : taihri::describe_config(f.config())) config[key] = value;
    out["config"] = std::move(config);
    if (!flags.has("config-only")) {
      nlohmann::ordered_json tensors = nlohmann::ordered_json::array();
      for (const auto& t : f.tensors()) {
        tensors.push_back({{"name", t.name}, {"dtype", taihri::dtype_name(t.dtype)}, {"layout", t.layout},
                           {"shape", t.shape}, {"offset", t.offset}, {"bytes", t.size}});
      }
      out["tensors"] = std::move(tensors);
    }
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  }
  std::string types;
  for (const auto& [type, bytes] : bytes_by_type) {
    char text[64];
    std::snprintf(text, sizeof text, "%s%s %.1f MB", types.empty() ? "" : ", ", type.c_str(), double(bytes) / 1e6);
    types += text;
  }
  const bool billions = parameters >= 1000000000;
  std::printf("%s: %.2f %s parameters in %zu tensors (%s), %llu bytes\n\n", f.path().c_str(),
              double(parameters) / (billions ? 1e9 : 1e6), billions ? "billion" : "million", f.tensors().size(),
              types.c_str(), (unsigned long long)f.file_size());
  std::printf("format version: %u\ntokenizer section: %zu bytes\n\n", f.version(), f.tokenizer_section().size());
  std::printf("config:\n");
  for (const auto& [key, value] : taihri::describe_config(f.config())) {
    std::printf("  %-34s %s\n", key.c_str(), value.c_str());
  }
  if (flags.has("config-only")) return 0;
  std::printf("\ntensors: %zu\n", f.tensors().size());
  std::printf("  %-64s %-6s %-24s %14s %14s\n", "name", "dtype", "shape", "offset", "bytes");
  uint64_t total = 0;
  for (const auto& t : f.tensors()) {
    std::string dtype = taihri::dtype_name(t.dtype);
    if (t.layout) dtype += "/L" + std::to_string(t.layout);
    std::printf("  %-64s %-6s %-24s %14llu %14llu\n", t.name.c_str(), dtype.c_str(), shape_text(t).c_str(),
                (unsigned long long)t.offset, (unsigned long long)t.size);
    total += t.size;
  }
  std::printf("  total tensor bytes: %llu\n", (unsigned long long)total);
  return 0;
}
