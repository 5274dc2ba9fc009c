#include "kernels/dispatch.h"

#include <atomic>
#include <cstdlib>
#include <mutex>

#include "kernels/cpu_features.h"
#include "kernels/kernel_table.h"
#include "kernels/ops_generic.h"
#include "taihri/error.h"

namespace taihri::kernels {
namespace {

constexpr Isa kAllIsas[] = {Isa::Generic, Isa::Avx2,  Isa::Avx512,  Isa::Avx512Vnni,
                            Isa::Avx512Bf16, Isa::Neon, Isa::Dotprod, Isa::I8mm};

// The element type of a format's activations as the kernels of the table read them.
const char* activation_type(WeightFormat f, const KernelTable& t) {
  switch (f) {
    case WeightFormat::Q8_0:
    case WeightFormat::Q4_0: return "q8_0";
    case WeightFormat::BF16: return t.bf16_wants_bf16_activations ? "bf16" : "f32";
    case WeightFormat::F32: return "f32";
  }
  return "?";
}

// The grammar of kernels/README.md: <weights>_<activations>_<gemv|gemm>_<rows>x<cols>__<isa>.
std::string tile_kernel_name(WeightFormat f, const KernelTable& t, const char* kind, const TileKernel& k) {
  return std::string(format_name(f)) + "_" + activation_type(f, t) + "_" + kind + "_" +
         std::to_string(k.tile.rows) + "x" + std::to_string(k.tile.cols) + "__" + isa_name(k.isa);
}

KernelTable make_table(Isa isa) {
  KernelTable t;
  t.isa = isa;
  // Mostly one tile function per format and ISA file serves both entries, with its two register
  // tiles; set_gemm replaces only the GEMM entry.
  auto set_gemm = [&](WeightFormat f, Isa from, TileFn fn, TileShape gemm) {
    t.gemm[int(f)] = {fn, gemm, from, {}};
  };
  auto set = [&](WeightFormat f, Isa from, TileFn fn, TileShape gemv, TileShape gemm) {
    t.gemv[int(f)] = {fn, gemv, from, {}};
    set_gemm(f, from, fn, gemm);
  };
  auto set_quantize = [&](Isa from, QuantizeFn fn) {
    t.quantize = fn;
    t.quantize_name = std::string("f32_q8_0_quantize__") + isa_name(from);
  };
  set(WeightFormat::F32, Isa::Generic, generic::f32_tile, generic::f32_gemv_tile, generic::f32_gemm_tile);
  set(WeightFormat::BF16, Isa::Generic, generic::bf16_tile, generic::bf16_gemv_tile, generic::bf16_gemm_tile);
  set(WeightFormat::Q8_0, Isa::Generic, generic::q8_tile, generic::q8_gemv_tile, generic::q8_gemm_tile);
  set(WeightFormat::Q4_0, Isa::Generic, generic::q4_tile, generic::q4_gemv_tile, generic::q4_gemm_tile);
  set_quantize(Isa::Generic, generic::quantize_rows);
  t.ops.name = "generic";
  t.ops.matmul_f32 = matmul_f32_generic;
  t.ops.matmul_bf16w = matmul_bf16w_generic;
  t.ops.rmsnorm = rmsnorm_generic;
  t.ops.layernorm = layernorm_generic;
  t.ops.softmax = softmax_generic;
  t.ops.exp_minus_max = exp_minus_max_generic;
  t.ops.gelu_tanh = gelu_tanh_generic;
  t.ops.gelu_erf = gelu_erf_generic;
  t.ops.silu = silu_generic;
  t.ops.silu_mul = silu_mul_generic;
  t.ops.add_inplace = add_inplace_generic;
  t.ops.rope_rotate_half = rope_rotate_half_generic;
  t.ops.attention_f32 = attention_f32_generic;
  t.ops.attention_f16kv = attention_f16kv_generic;
  t.ops.f32_to_f16_row = f32_to_f16_row_generic;
#if defined(__x86_64__)
  if (isa >= Isa::Avx2 && isa <= Isa::Avx512Bf16) {
    set(WeightFormat::F32, Isa::Avx2, avx2::f32_tile, avx2::f32_gemv_tile, avx2::f32_gemm_tile);
    set(WeightFormat::BF16, Isa::Avx2, avx2::bf16_tile, avx2::bf16_gemv_tile, avx2::bf16_gemm_tile);
    set(WeightFormat::Q8_0, Isa::Avx2, avx2::q8_tile, avx2::q8_gemv_tile, avx2::q8_gemm_tile);
    set(WeightFormat::Q4_0, Isa::Avx2, avx2::q4_tile, avx2::q4_gemv_tile, avx2::q4_gemm_tile);
    set_quantize(Isa::Avx2, avx2::quantize_rows);
    t.ops = avx2::ops_table();
  }
  if (isa >= Isa::Avx512 && isa <= Isa::Avx512Bf16) {
    set(WeightFormat::F32, Isa::Avx512, avx512::f32_tile, avx512::f32_gemv_tile, avx512::f32_gemm_tile);
    set(WeightFormat::BF16, Isa::Avx512, avx512::bf16_tile, avx512::bf16_gemv_tile, avx512::bf16_gemm_tile);
    set(WeightFormat::Q8_0, Isa::Avx512, avx512::q8_tile, avx512::q8_gemv_tile, avx512::q8_gemm_tile);
    set(WeightFormat::Q4_0, Isa::Avx512, avx512::q4_tile, avx512::q4_gemv_tile, avx512::q4_gemm_tile);
    set_quantize(Isa::Avx512, avx512::quantize_rows);
    t.ops = avx512::ops_table();
  }
  if (isa >= Isa::Avx512Vnni && isa <= Isa::Avx512Bf16) {
    set(WeightFormat::Q8_0, Isa::Avx512Vnni, avx512vnni::q8_tile, avx512vnni::q8_gemv_tile,
        avx512vnni::q8_gemm_tile);
    set(WeightFormat::Q4_0, Isa::Avx512Vnni, avx512vnni::q4_tile, avx512vnni::q4_gemv_tile,
        avx512vnni::q4_gemm_tile);
  }
  if (isa == Isa::Avx512Bf16) {
    set(WeightFormat::BF16, Isa::Avx512Bf16, avx512bf16::bf16_tile, avx512bf16::bf16_gemv_tile,
        avx512bf16::bf16_gemm_tile);
    t.bf16_wants_bf16_activations = true;
  }
#elif defined(__aarch64__)
  if (isa >= Isa::Neon && isa <= Isa::I8mm) {
    set(WeightFormat::F32, Isa::Neon, neon::f32_tile, neon::f32_gemv_tile, neon::f32_gemm_tile);
    set(WeightFormat::BF16, Isa::Neon, neon::bf16_tile, neon::bf16_gemv_tile, neon::bf16_gemm_tile);
    set(WeightFormat::Q8_0, Isa::Neon, neon::q8_tile, neon::q8_gemv_tile, neon::q8_gemm_tile);
    set(WeightFormat::Q4_0, Isa::Neon, neon::q4_tile, neon::q4_gemv_tile, neon::q4_gemm_tile);
    set_quantize(Isa::Neon, neon::quantize_rows);
    t.ops = neon::ops_table();
  }
  if (isa >= Isa::Dotprod && isa <= Isa::I8mm) {
    set(WeightFormat::Q8_0, Isa::Dotprod, dotprod::q8_tile, dotprod::q8_gemv_tile, dotprod::q8_gemm_tile);
    set(WeightFormat::Q4_0, Isa::Dotprod, dotprod::q4_tile, dotprod::q4_gemv_tile, dotprod::q4_gemm_tile);
  }
  if (isa == Isa::I8mm) {
    // smmla multiplies two activation rows at once, so a single row would waste half its work:
    // the GEMV entries stay dotprod's (set above; both files read the same rows16 groups).
    set_gemm(WeightFormat::Q8_0, Isa::I8mm, i8mm::q8_tile, i8mm::q8_gemm_tile);
    set_gemm(WeightFormat::Q4_0, Isa::I8mm, i8mm::q4_tile, i8mm::q4_gemm_tile);
  }
#endif
  for (int f = 0; f < 4; ++f) {
    t.gemv[f].name = tile_kernel_name(WeightFormat(f), t, "gemv", t.gemv[f]);
    t.gemm[f].name = tile_kernel_name(WeightFormat(f), t, "gemm", t.gemm[f]);
  }
  return t;
}

bool cpu_runs(Isa isa) {
  const CpuFeatures& f = cpu_features();
  switch (isa) {
    case Isa::Generic: return true;
#if defined(__x86_64__)
    case Isa::Avx2: return f.avx2;
    case Isa::Avx512: return f.avx512;
    case Isa::Avx512Vnni: return f.avx512vnni;
    case Isa::Avx512Bf16: return f.avx512vnni && f.avx512bf16;
#elif defined(__aarch64__)
    case Isa::Neon: return f.neon;
    case Isa::Dotprod: return f.dotprod;
    case Isa::I8mm: return f.i8mm;
#endif
    default: return false;  // not compiled into this binary's architecture
  }
}

struct Active {
  std::mutex mu;
  std::atomic<const KernelTable*> table{nullptr};
  KernelTable tables[std::size(kAllIsas)];
};

Active& active() {
  static Active a;
  return a;
}

const KernelTable* table_for(Isa isa) {
  Active& a = active();
  KernelTable& t = a.tables[int(isa)];
  if (!t.quantize) t = make_table(isa);
  return &t;
}

void check_supported(Isa isa) {
  if (!isa_supported(isa)) {
    std::string have;
    for (Isa s : supported_isas()) have += std::string(have.empty() ? "" : ", ") + isa_name(s);
    throw Error(std::string("kernel ISA '") + isa_name(isa) +
                "' is not supported by this CPU or build (supported: " + have + ")");
  }
}

}  // namespace

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::Generic: return "generic";
    case Isa::Avx2: return "avx2";
    case Isa::Avx512: return "avx512";
    case Isa::Avx512Vnni: return "avx512vnni";
    case Isa::Avx512Bf16: return "avx512bf16";
    case Isa::Neon: return "neon";
    case Isa::Dotprod: return "dotprod";
    case Isa::I8mm: return "i8mm";
  }
  return "?";
}

Isa parse_isa(std::string_view name) {
  for (Isa isa : kAllIsas) {
    if (name == isa_name(isa)) return isa;
  }
  throw Error("unknown kernel ISA '" + std::string(name) +
              "' (expected generic, avx2, avx512, avx512vnni, avx512bf16, neon, dotprod or i8mm)");
}

bool isa_supported(Isa isa) { return cpu_runs(isa); }

std::vector<Isa> supported_isas() {
  std::vector<Isa> out;
  for (Isa isa : kAllIsas) {
    if (isa_supported(isa)) out.push_back(isa);
  }
  return out;
}

Isa best_isa() { return supported_isas().back(); }

const KernelTable& active_kernels() {
  Active& a = active();
  if (const KernelTable* t = a.table.load(std::memory_order_acquire)) return *t;
  std::lock_guard lock(a.mu);
  if (const KernelTable* t = a.table.load(std::memory_order_relaxed)) return *t;
  Isa isa = best_isa();
  if (const char* forced = std::getenv("TAIHRI_ISA"); forced && *forced) {
    isa = parse_isa(forced);
    check_supported(isa);
  }
  const KernelTable* t = table_for(isa);
  a.table.store(t, std::memory_order_release);
  return *t;
}

Isa active_isa() { return active_kernels().isa; }

const OpsTable& active_ops() { return active_kernels().ops; }

void set_isa(Isa isa) {
  check_supported(isa);
  Active& a = active();
  std::lock_guard lock(a.mu);
  a.table.store(table_for(isa), std::memory_order_release);
}

std::string describe_kernels() {
  const KernelTable& t = active_kernels();
  std::string s = std::string("kernels: isa ") + isa_name(t.isa) + " (cpu: " +
                  describe(cpu_features()) + ")";
  for (WeightFormat f : {WeightFormat::F32, WeightFormat::BF16, WeightFormat::Q8_0,
                         WeightFormat::Q4_0}) {
    s += std::string("\n  matmul ") + format_name(f) + ": " + t.gemv[int(f)].name + ", " + t.gemm[int(f)].name;
  }
  s += std::string("\n  activation quantization: ") + t.quantize_name;
  s += std::string("\n  f32 ops (norms, activations, softmax, rope, attention): ") + t.ops.name;
  return s;
}

}  // namespace taihri::kernels
