// taihri convert: the fixture converts bit for bit, sharded and legacy-named checkpoints give the
// same file, other configurations convert without code changes, and bad folders fail clearly.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "convert/safetensors_writer.h"
#include "kernels/ops.h"
#include "runtime/model/tensor_table.h"
#include "taihri/error.h"
#include "weights_tools/convert.h"
#include "weights_tools/hf_config.h"
#include "weights_tools/safetensors.h"

namespace fs = std::filesystem;

namespace taihri {
namespace {

const std::string kFixture = std::string(TAIHRI_SHARED_DIR) + "/fixtures/qwen3vl-tiny";
const std::string kTokenizer = std::string(TAIHRI_SHARED_DIR) + "/tokenizer/tokenizer.json";

ConvertOptions options(WeightScheme weights = WeightScheme::kF32) {
  static const auto tokenizer = std::make_shared<const tok::Tokenizer>(tok::Tokenizer::from_json_file(kTokenizer));
  ConvertOptions o;
  o.weights = weights;
  o.loaded_tokenizer = tokenizer;
  return o;
}

class TempDir {
 public:
  explicit TempDir(const std::string& name) : path_(fs::temp_directory_path() / ("taihri_convert_" + name)) {
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

void write_json(const fs::path& p, const nlohmann::json& j) { std::ofstream(p) << j.dump(2); }

std::map<std::string, testing::RawTensor> fixture_tensors() {
  Checkpoint c = Checkpoint::open_dir(kFixture);
  std::map<std::string, testing::RawTensor> out;
  for (const auto& [name, t] : c.tensors()) {
    out[name] = {st_dtype_name(t.dtype), t.shape, std::vector<uint8_t>(t.bytes.begin(), t.bytes.end())};
  }
  return out;
}

void copy_configs(const fs::path& dst) {
  for (const char* f : {"config.json", "preprocessor_config.json"}) fs::copy_file(fs::path(kFixture) / f, dst / f);
}

void expect_same_tensors(const ModelFile& a, const ModelFile& b) {
  ASSERT_EQ(a.tensors().size(), b.tensors().size());
  for (const auto& t : a.tensors()) {
    const TensorInfo* u = b.find(t.name);
    ASSERT_NE(u, nullptr) << t.name;
    EXPECT_EQ(t.shape, u->shape) << t.name;
    EXPECT_EQ(t.dtype, u->dtype) << t.name;
    ASSERT_EQ(t.size, u->size) << t.name;
    EXPECT_EQ(0, std::memcmp(a.data(t), b.data(*u), t.size)) << t.name;
  }
}

TEST(Convert, FixtureTensorsRoundTripBitForBit) {
  ModelFile f = convert_hf_in_memory(kFixture, options(WeightScheme::kF32));
  Checkpoint src = Checkpoint::open_dir(kFixture);
  EXPECT_EQ(f.tensors().size(), src.tensors().size());
  for (const auto& [name, t] : src.tensors()) {
    const TensorInfo& out = f.tensor(name);
    ASSERT_EQ(out.dtype, DType::F32) << name;
    EXPECT_EQ(out.shape, t.shape) << name;
    ASSERT_EQ(t.dtype, StDType::BF16);
    size_t n = t.bytes.size() / 2;
    ASSERT_EQ(out.size, n * 4);
    const uint8_t* dst = f.data(out);
    for (size_t i = 0; i < n; ++i) {
      uint16_t h;
      std::memcpy(&h, t.bytes.data() + 2 * i, 2);
      uint32_t expect = uint32_t(h) << 16, got;
      std::memcpy(&got, dst + 4 * i, 4);
      ASSERT_EQ(got, expect) << name << " element " << i;
    }
  }
  ModelFile bf = convert_hf_in_memory(kFixture, options(WeightScheme::kBF16));
  for (const auto& [name, t] : src.tensors()) {
    const TensorInfo& out = bf.tensor(name);
    if (out.dtype == DType::BF16) {
      ASSERT_EQ(out.size, t.bytes.size());
      EXPECT_EQ(0, std::memcmp(bf.data(out), t.bytes.data(), out.size)) << name;
    } else {
      EXPECT_EQ(out.shape.size(), 1u) << name << " should be a norm or bias kept in f32";
    }
  }
}

TEST(Convert, FixtureConfigFieldByField) {
  ModelFile f = convert_hf_in_memory(kFixture, options());
  const ModelConfig& c = f.config();
  nlohmann::json j = read_json(fs::path(kFixture) / "config.json");
  auto& t = j["text_config"];
  auto& v = j["vision_config"];
  EXPECT_EQ(c.text.hidden_size, t["hidden_size"].get<int64_t>());
  EXPECT_EQ(c.text.num_hidden_layers, t["num_hidden_layers"].get<int64_t>());
  EXPECT_EQ(c.text.num_attention_heads, t["num_attention_heads"].get<int64_t>());
  EXPECT_EQ(c.text.num_key_value_heads, t["num_key_value_heads"].get<int64_t>());
  EXPECT_EQ(c.text.head_dim, t["head_dim"].get<int64_t>());
  EXPECT_EQ(c.text.intermediate_size, t["intermediate_size"].get<int64_t>());
  EXPECT_EQ(c.text.vocab_size, t["vocab_size"].get<int64_t>());
  EXPECT_EQ(c.text.max_position_embeddings, t["max_position_embeddings"].get<int64_t>());
  EXPECT_EQ(c.text.rms_norm_eps, t["rms_norm_eps"].get<double>());
  EXPECT_EQ(c.text.rope_theta, t["rope_theta"].get<double>());
  EXPECT_EQ(c.text.mrope_section, t["rope_scaling"]["mrope_section"].get<std::vector<int64_t>>());
  EXPECT_TRUE(c.text.mrope_interleaved);
  EXPECT_EQ(c.text.tie_word_embeddings, j["tie_word_embeddings"].get<bool>());
  EXPECT_EQ(c.vision.depth, v["depth"].get<int64_t>());
  EXPECT_EQ(c.vision.hidden_size, v["hidden_size"].get<int64_t>());
  EXPECT_EQ(c.vision.num_heads, v["num_heads"].get<int64_t>());
  EXPECT_EQ(c.vision.intermediate_size, v["intermediate_size"].get<int64_t>());
  EXPECT_EQ(c.vision.num_position_embeddings, v["num_position_embeddings"].get<int64_t>());
  EXPECT_EQ(c.vision.out_hidden_size, v["out_hidden_size"].get<int64_t>());
  EXPECT_EQ(c.vision.deepstack_visual_indexes, v["deepstack_visual_indexes"].get<std::vector<int64_t>>());
  EXPECT_EQ(c.tokens.image_token_id, j["image_token_id"].get<int64_t>());
  EXPECT_EQ(c.tokens.vision_start_token_id, j["vision_start_token_id"].get<int64_t>());
  EXPECT_EQ(c.generation.eos_token_ids, std::vector<int64_t>{151645});
  nlohmann::json p = read_json(fs::path(kFixture) / "preprocessor_config.json");
  EXPECT_EQ(c.preprocess.min_pixels, p["size"]["shortest_edge"].get<int64_t>());
  EXPECT_EQ(c.preprocess.max_pixels, p["size"]["longest_edge"].get<int64_t>());
  EXPECT_EQ(c.preprocess.image_mean, p["image_mean"].get<std::vector<double>>());
  EXPECT_EQ(c.preprocess.image_std, p["image_std"].get<std::vector<double>>());
  EXPECT_GT(f.tokenizer_section().size(), 1000000u);
}

TEST(Convert, TaskSettingsDefaultToTaihriAndCanBeNamedInTheConfig) {
  EXPECT_EQ(read_hf_config(kFixture).task.unified_focal, 1000.0);
  EXPECT_EQ(read_hf_config(kFixture).task.system_prompt, "You are a helpful assistant");

  TempDir dir("task");
  nlohmann::json cfg = read_json(fs::path(kFixture) / "config.json");
  cfg["taihri_task"] = {{"unified_focal", 200.0}, {"min_pixels", 4096}, {"max_pixels", 65536},
                        {"system_prompt", ""}, {"volume_z_max", 3.5}, {"bin_decoding", "median"}};
  write_json(dir.path() / "config.json", cfg);
  TaskConfig task = read_hf_config(dir.path().string()).task;
  EXPECT_EQ(task.unified_focal, 200.0);
  EXPECT_EQ(task.task_min_pixels, 4096);
  EXPECT_EQ(task.task_max_pixels, 65536);
  EXPECT_EQ(task.system_prompt, "");
  EXPECT_EQ(task.volume_z_max, 3.5);
  EXPECT_EQ(task.volume_x_min, -2.5);
  EXPECT_EQ(task.bin_decoding, "median");
  EXPECT_EQ(read_hf_config(kFixture).task.bin_decoding, "argmax");

  cfg["taihri_task"] = {{"unified_focal", -1.0}};
  write_json(dir.path() / "config.json", cfg);
  EXPECT_THROW(read_hf_config(dir.path().string()), Error);
  cfg["taihri_task"] = {{"min_pixels", 100}, {"max_pixels", 50}};
  write_json(dir.path() / "config.json", cfg);
  EXPECT_THROW(read_hf_config(dir.path().string()), Error);
  cfg["taihri_task"] = {{"unified_focal", "wide"}};
  write_json(dir.path() / "config.json", cfg);
  EXPECT_THROW(read_hf_config(dir.path().string()), Error);
  cfg["taihri_task"] = {{"bin_decoding", "mode"}};
  write_json(dir.path() / "config.json", cfg);
  EXPECT_THROW(read_hf_config(dir.path().string()), Error);
}

TEST(Convert, ShardedCheckpointGivesTheSameFile) {
  TempDir dir("sharded");
  copy_configs(dir.path());
  auto all = fixture_tensors();
  std::map<std::string, testing::RawTensor> shards[3];
  nlohmann::json weight_map = nlohmann::json::object();
  int i = 0;
  for (auto& [name, t] : all) {
    int s = i++ % 3;
    std::string file = "model-0000" + std::to_string(s + 1) + "-of-00003.safetensors";
    shards[s][name] = t;
    weight_map[name] = file;
  }
  for (int s = 0; s < 3; ++s) {
    testing::write_safetensors((dir.path() / ("model-0000" + std::to_string(s + 1) + "-of-00003.safetensors")).string(), shards[s]);
  }
  write_json(dir.path() / "model.safetensors.index.json", {{"metadata", {{"total_size", 0}}}, {"weight_map", weight_map}});
  expect_same_tensors(convert_hf_in_memory(kFixture, options()), convert_hf_in_memory(dir.path().string(), options()));

  weight_map.begin().value() = "model-00002-of-00003.safetensors";
  write_json(dir.path() / "model.safetensors.index.json", {{"weight_map", weight_map}});
  EXPECT_THROW(convert_hf_in_memory(dir.path().string(), options()), Error);
}

TEST(Convert, LegacyTensorNamesMapToTheCurrentOnes) {
  TempDir dir("legacy");
  copy_configs(dir.path());
  std::map<std::string, testing::RawTensor> renamed;
  for (auto& [name, t] : fixture_tensors()) {
    std::string legacy = name;
    if (legacy.rfind("model.visual.", 0) == 0) legacy = legacy.substr(6);
    else if (legacy.rfind("model.language_model.", 0) == 0) legacy = "model." + legacy.substr(21);
    renamed[legacy] = t;
  }
  ASSERT_TRUE(renamed.count("visual.patch_embed.proj.weight"));
  ASSERT_TRUE(renamed.count("model.layers.0.mlp.up_proj.weight"));
  testing::write_safetensors((dir.path() / "model.safetensors").string(), renamed);
  expect_same_tensors(convert_hf_in_memory(kFixture, options()), convert_hf_in_memory(dir.path().string(), options()));
}

TEST(Convert, UntiedAndTiedLmHead) {
  TempDir dir("lm_head");
  copy_configs(dir.path());
  auto tensors = fixture_tensors();
  testing::RawTensor head = tensors.at("model.language_model.embed_tokens.weight");
  for (size_t i = 0; i < head.bytes.size(); i += 2) head.bytes[i] ^= 1;
  tensors["lm_head.weight"] = head;
  testing::write_safetensors((dir.path() / "model.safetensors").string(), tensors);

  ConvertSummary tied_summary;
  ModelFile tied = convert_hf_in_memory(dir.path().string(), options(), &tied_summary);
  EXPECT_EQ(tied.find("lm_head.weight"), nullptr);
  ASSERT_FALSE(tied_summary.notes.empty());

  nlohmann::json cfg = read_json(dir.path() / "config.json");
  cfg["tie_word_embeddings"] = false;
  cfg["text_config"]["tie_word_embeddings"] = false;
  write_json(dir.path() / "config.json", cfg);
  ModelFile untied = convert_hf_in_memory(dir.path().string(), options(WeightScheme::kBF16));
  const TensorInfo& lm = untied.tensor("lm_head.weight");
  EXPECT_EQ(0, std::memcmp(untied.data(lm), head.bytes.data(), lm.size));
  EXPECT_FALSE(untied.config().text.tie_word_embeddings);

  tensors.erase("lm_head.weight");
  testing::write_safetensors((dir.path() / "model.safetensors").string(), tensors);
  try {
    convert_hf_in_memory(dir.path().string(), options());
    FAIL() << "an untied config without lm_head.weight converted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("lm_head.weight"), std::string::npos) << e.what();
  }
}

// A configuration unlike the fixture (heads, head_dim, layers, DeepStack taps, pos grid, the 5.x
// rope_parameters spelling), with random weights written from the expected layout.
TEST(Convert, OtherConfigurationConvertsWithoutCodeChanges) {
  TempDir dir("other");
  nlohmann::json cfg = read_json(fs::path(kFixture) / "config.json");
  auto& t = cfg["text_config"];
  t["hidden_size"] = 48;
  t["num_hidden_layers"] = 3;
  t["num_attention_heads"] = 6;
  t["num_key_value_heads"] = 3;
  t["head_dim"] = 8;
  t["intermediate_size"] = 96;
  t["rope_parameters"] = {{"rope_type", "default"}, {"mrope_interleaved", true}, {"mrope_section", {2, 1, 1}},
                          {"rope_theta", 1e6}};
  t.erase("rope_scaling");
  t.erase("rope_theta");
  auto& v = cfg["vision_config"];
  v["depth"] = 5;
  v["hidden_size"] = 32;
  v["num_heads"] = 2;
  v["intermediate_size"] = 80;
  v["num_position_embeddings"] = 36;
  v["out_hidden_size"] = 48;
  v["deepstack_visual_indexes"] = {0, 3, 4};
  write_json(dir.path() / "config.json", cfg);
  fs::copy_file(fs::path(kFixture) / "preprocessor_config.json", dir.path() / "preprocessor_config.json");

  ModelConfig parsed = read_hf_config(dir.path().string());
  std::mt19937 rng(3);
  std::map<std::string, testing::RawTensor> tensors;
  for (const auto& spec : expected_tensors(parsed)) {
    int64_t n = 1;
    for (int64_t d : spec.shape) n *= d;
    testing::RawTensor r{"F32", spec.shape, std::vector<uint8_t>(size_t(n) * 4)};
    std::normal_distribution<float> dist(0.f, 0.05f);
    for (int64_t i = 0; i < n; ++i) {
      float x = dist(rng);
      std::memcpy(r.bytes.data() + 4 * i, &x, 4);
    }
    tensors[spec.name] = std::move(r);
  }
  testing::write_safetensors((dir.path() / "model.safetensors").string(), tensors);
  ModelFile f = convert_hf_in_memory(dir.path().string(), options());
  EXPECT_EQ(f.config().text.rope_theta, 1e6);
  EXPECT_EQ(f.config().text.mrope_section, (std::vector<int64_t>{2, 1, 1}));
  EXPECT_EQ(f.config().vision.deepstack_visual_indexes, (std::vector<int64_t>{0, 3, 4}));
  EXPECT_EQ(f.tensor("model.visual.deepstack_merger_list.2.norm.weight").shape, (std::vector<int64_t>{128}));
  EXPECT_EQ(f.tensor("model.language_model.layers.1.self_attn.q_proj.weight").shape, (std::vector<int64_t>{48, 48}));
  EXPECT_EQ(f.tensor("model.language_model.layers.2.self_attn.k_proj.weight").shape, (std::vector<int64_t>{24, 48}));
  const auto& src = tensors.at("model.visual.blocks.4.mlp.linear_fc1.weight");
  const TensorInfo& dst = f.tensor("model.visual.blocks.4.mlp.linear_fc1.weight");
  EXPECT_EQ(0, std::memcmp(f.data(dst), src.bytes.data(), dst.size));
}

std::string convert_error(const fs::path& dir) {
  try {
    convert_hf_in_memory(dir.string(), options());
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Convert, BadCheckpointsFailWithTheReason) {
  TempDir dir("bad");
  copy_configs(dir.path());
  auto good = fixture_tensors();
  auto st = (dir.path() / "model.safetensors").string();

  auto missing = good;
  missing.erase("model.visual.blocks.2.attn.qkv.weight");
  testing::write_safetensors(st, missing);
  EXPECT_NE(convert_error(dir.path()).find("model.visual.blocks.2.attn.qkv.weight"), std::string::npos);

  auto extra = good;
  extra["model.visual.blocks.9.attn.qkv.weight"] = good.at("model.visual.blocks.2.attn.qkv.weight");
  testing::write_safetensors(st, extra);
  EXPECT_NE(convert_error(dir.path()).find("does not use"), std::string::npos);

  auto wrong = good;
  wrong["model.language_model.norm.weight"].shape = {32, 2};
  testing::write_safetensors(st, wrong);
  EXPECT_NE(convert_error(dir.path()).find("disagree"), std::string::npos);

  auto ints = good;
  ints["model.language_model.norm.weight"].dtype = "I16";
  testing::write_safetensors(st, ints);
  EXPECT_NE(convert_error(dir.path()).find("unsupported dtype"), std::string::npos);

  testing::write_safetensors(st, good);
  fs::resize_file(st, fs::file_size(st) - 100);
  EXPECT_NE(convert_error(dir.path()).find("outside the file"), std::string::npos);
  {
    std::ofstream out(st, std::ios::binary);
    out.write("\xff\xff\xff\xff\xff\xff\xff\x7f{}", 10);
  }
  EXPECT_NE(convert_error(dir.path()).find("header length"), std::string::npos);

  testing::write_safetensors(st, good);
  nlohmann::json cfg = read_json(dir.path() / "config.json");
  cfg["architectures"] = {"LlamaForCausalLM"};
  cfg["model_type"] = "llama";
  write_json(dir.path() / "config.json", cfg);
  EXPECT_NE(convert_error(dir.path()).find("unsupported architecture"), std::string::npos);
  fs::remove(dir.path() / "config.json");
  EXPECT_NE(convert_error(dir.path()).find("config.json"), std::string::npos);
  EXPECT_NE(convert_error(dir.path() / "nonexistent").find("not a folder"), std::string::npos);
}

TEST(Convert, CliConvertsAndInspectListsEveryTensor) {
  TempDir dir("cli");
  fs::path out = dir.path() / "t.taihri";
  std::string cmd = std::string(TAIHRI_CLI) + " convert " + kFixture + " " + out.string() + " --tokenizer " + kTokenizer + " > " +
                    (dir.path() / "convert.txt").string() + " 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  cmd = std::string(TAIHRI_CLI) + " inspect " + out.string() + " > " + (dir.path() / "inspect.txt").string();
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream in(dir.path() / "inspect.txt");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  Checkpoint src = Checkpoint::open_dir(kFixture);
  for (const auto& [name, t] : src.tensors()) {
    std::string shape = "[";
    for (size_t i = 0; i < t.shape.size(); ++i) shape += (i ? ", " : "") + std::to_string(t.shape[i]);
    shape += "]";
    size_t at = text.find(name + " ");
    ASSERT_NE(at, std::string::npos) << name;
    std::string line = text.substr(at, text.find('\n', at) - at);
    EXPECT_NE(line.find(shape), std::string::npos) << line;
  }
  cmd = std::string(TAIHRI_CLI) + " inspect " + (dir.path() / "convert.txt").string() + " 2>/dev/null";
  EXPECT_NE(std::system(cmd.c_str()), 0);
}

}  // namespace
}  // namespace taihri
