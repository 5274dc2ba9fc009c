// Load time of a full-size model file from a warm page cache: mapping plus every header, index
// and bounds check, and the embedded Qwen3 tokenizer. The tensors are holes of a sparse file, since opening never reads them.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "runtime/model/model_file.h"
#include "runtime/model/tensor_table.h"
#include "tokenizer/tokenizer.h"
#include "weights_tools/model_writer.h"
#include "weights_tools/presets.h"

namespace {

std::string sparse_model(const std::string& preset) {
  auto path = std::filesystem::temp_directory_path() / ("taihri_bench_v1_" + preset + ".taihri");
  if (std::filesystem::exists(path)) return path.string();
  taihri::ModelConfig config = taihri::preset_config(preset);
  taihri::ModelWriter w = taihri::ModelWriter::to_file(path.string());
  std::vector<uint8_t> blob =
      taihri::tok::Tokenizer::from_json_file(std::string(TAIHRI_SHARED_DIR) + "/tokenizer/tokenizer.json").to_blob();
  w.begin(config, blob);
  for (const auto& spec : taihri::expected_tensors(config)) {
    bool vector = spec.shape.size() == 1;
    w.add_zero_tensor(spec.name, vector ? taihri::DType::F32 : taihri::DType::BF16, spec.shape);
  }
  w.finish();
  return path.string();
}

void BM_ModelFileOpen(benchmark::State& state, const std::string& preset) {
  std::string path = sparse_model(preset);
  size_t tensors = 0;
  uint64_t bytes = 0;
  for (auto _ : state) {
    taihri::ModelFile f = taihri::ModelFile::open(path);
    tensors = f.tensors().size();
    bytes = f.file_size();
    taihri::tok::Tokenizer tokenizer = taihri::tok::Tokenizer::from_blob(f.tokenizer_section());
    benchmark::DoNotOptimize(tokenizer.size());
  }
  state.counters["tensors"] = double(tensors);
  state.counters["file_GB"] = double(bytes) / 1e9;
}

BENCHMARK_CAPTURE(BM_ModelFileOpen, qwen3vl_2b_bf16, std::string("qwen3vl-2b"))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ModelFileOpen, qwen3vl_4b_bf16, std::string("qwen3vl-4b"))->Unit(benchmark::kMillisecond);

}  // namespace
