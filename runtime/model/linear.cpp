#include "runtime/model/linear.h"

#include <algorithm>
#include <vector>

#include "kernels/ops.h"
#include "kernels/profile.h"
#include "kernels/thread_pool.h"
#include "taihri/error.h"

namespace taihri {
namespace {

// For the stage profile: a multiply-add counts as two operations.
void count_product(int64_t rows, int64_t out, int64_t in) { profile::add_ops(2.0 * double(rows) * double(out) * double(in)); }

}  // namespace

void LinearInput::set(const float* x, int64_t rows, int64_t cols) {
  x_ = x;
  rows_ = rows;
  cols_ = cols;
  quantized_ = false;
}

const kernels::QuantizedActivations& LinearInput::quantized(kernels::ThreadPool* pool) {
  if (!quantized_) {
    const profile::Scope scope("quantize activations");
    q_.quantize(x_, rows_, cols_, pool);
    quantized_ = true;
  }
  return q_;
}

Linear Linear::resolve(const Weights& weights, const LinearSpec& spec) {
  const std::string& weight_name = spec.weight.name;
  const int64_t out = spec.out, in = spec.in;
  Linear l;
  l.out_ = out;
  l.in_ = in;
  if (const kernels::PackedWeight* p = weights.find_packed(weight_name)) {
    if (p->rows() != out || p->cols() != in) {
      throw Error("model tensor " + weight_name + " is packed as [" + std::to_string(p->rows()) +
                  ", " + std::to_string(p->cols()) + "], expected [" + std::to_string(out) + ", " +
                  std::to_string(in) + "]");
    }
    l.packed_ = *p;
  } else {
    const F32Tensor& t = weights.get(weight_name);
    if (t.rows() != out || t.cols() != in) {
      throw Error("model tensor " + weight_name + " has shape " + shape_string(t.shape) +
                  ", expected [" + std::to_string(out) + ", " + std::to_string(in) + "]");
    }
    l.f32_ = t.data;
  }
  if (spec.bias) l.bias_ = weights.get(*spec.bias).data;
  return l;
}

void Linear::run(LinearInput& x, float* y, kernels::ThreadPool* pool,
                 kernels::Activation act) const {
  if (x.cols() != in_) {
    throw Error("linear layer reads " + std::to_string(in_) + " columns, its input has " +
                std::to_string(x.cols()));
  }
  count_product(x.rows(), out_, in_);
  if (!packed()) {
    // Every output of the reference product is one dot product, so rows split over the pool
    // give the same bytes; each share reads the whole weight (the f32 patch embedding of the
    // q8/q4 schemes: 6 MB), so the shares are few and large.
    const int64_t rows = x.rows();
    const int64_t shares = pool ? std::min<int64_t>(rows, 2 * int64_t(pool->size())) : 1;
    const int64_t per_share = (rows + shares - 1) / std::max<int64_t>(shares, 1);
    const auto share = [&](int64_t i) {
      const int64_t r0 = i * per_share, r1 = std::min(rows, r0 + per_share);
      if (r0 < r1) kernels::matmul_f32(x.data() + r0 * in_, f32_, bias_, y + r0 * out_, r1 - r0, out_, in_);
    };
    if (shares > 1) pool->parallel_for(shares, share);
    else share(0);
    const int64_t n = x.rows() * out_;
    switch (act) {
      case kernels::Activation::None: break;
      case kernels::Activation::GeluTanh: kernels::gelu_tanh(y, n); break;
      case kernels::Activation::GeluErf: kernels::gelu_erf(y, n); break;
      case kernels::Activation::Silu: kernels::silu(y, n); break;
      case kernels::Activation::SiluMul:
        throw Error("the reference linear path has no fused SiLU-mul");
    }
    return;
  }
  const kernels::Epilogue epilogue{bias_, act, nullptr};
  if (integer_packed()) {
    kernels::matmul(x.quantized(pool), packed_, y, epilogue, pool);
  } else {
    kernels::matmul(x.data(), x.rows(), in_, packed_, y, epilogue, pool);
  }
}

void Linear::run_rows(LinearInput& x, std::span<const int32_t> ids, float* y,
                      kernels::ThreadPool* pool) const {
  if (x.cols() != in_ || x.rows() != 1) {
    throw Error("sparse linear rows need one input row of " + std::to_string(in_) + " columns");
  }
  for (int32_t id : ids) {
    if (id < 0 || id >= out_) throw Error("output row " + std::to_string(id) + " is out of range");
  }
  if (!packed()) {
    for (size_t i = 0; i < ids.size(); ++i) {
      kernels::matmul_f32(x.data(), f32_ + int64_t(ids[i]) * in_, bias_ ? bias_ + ids[i] : nullptr,
                          y + i, 1, 1, in_);
    }
    return;
  }
  using kernels::kGroupRows;
  thread_local std::vector<int64_t> groups;
  thread_local std::vector<float> rows;
  groups.clear();
  for (int32_t id : ids) groups.push_back(id / kGroupRows);
  std::sort(groups.begin(), groups.end());
  groups.erase(std::unique(groups.begin(), groups.end()), groups.end());
  if (2 * int64_t(groups.size()) > kernels::row_groups(out_)) {
    rows.resize(size_t(out_));
    run(x, rows.data(), pool);
    for (size_t i = 0; i < ids.size(); ++i) y[i] = rows[size_t(ids[i])];
    return;
  }
  rows.resize(groups.size() * kGroupRows);
  count_product(1, int64_t(groups.size()) * kGroupRows, in_);
  if (integer_packed()) kernels::matmul_row_groups(x.quantized(pool), packed_, groups, rows.data(), pool);
  else kernels::matmul_row_groups(x.data(), 1, in_, packed_, groups, rows.data(), pool);
  for (size_t i = 0; i < ids.size(); ++i) {
    const int64_t g = int64_t(std::lower_bound(groups.begin(), groups.end(), ids[i] / kGroupRows) - groups.begin());
    const float v = rows[size_t(g * kGroupRows + ids[i] % kGroupRows)];
    y[i] = bias_ ? v + bias_[ids[i]] : v;
  }
}

void Linear::run_together(LinearInput& x, std::span<const Output> outputs, kernels::ThreadPool* pool) {
  bool fused = outputs.size() <= 4;
  for (const Output& o : outputs) {
    if (o.layer->in_ != x.cols()) {
      throw Error("linear layer reads " + std::to_string(o.layer->in_) + " columns, its input has " +
                  std::to_string(x.cols()));
    }
    fused = fused && o.layer->packed() && o.layer->integer_packed();
  }
  if (!fused) {
    for (const Output& o : outputs) o.layer->run(x, o.y, pool);
    return;
  }
  kernels::MatmulOutput products[4];
  for (size_t i = 0; i < outputs.size(); ++i) {
    count_product(x.rows(), outputs[i].layer->out_, x.cols());
    products[i] = {&outputs[i].layer->packed_, outputs[i].y, {outputs[i].layer->bias_, kernels::Activation::None, nullptr}};
  }
  kernels::matmul_many(x.quantized(pool), std::span(products, outputs.size()), pool);
}

bool Linear::fuses_silu_mul(const Linear& gate, const Linear& up) {
  return gate.packed() && up.packed() && gate.integer_packed() && up.integer_packed() &&
         gate.packed_.format() == up.packed_.format();
}

void Linear::run_silu_mul(LinearInput& x, const Linear& gate, const Linear& up, float* y, float* scratch,
                          kernels::ThreadPool* pool) {
  if (gate.out_ != up.out_ || gate.in_ != x.cols() || up.in_ != x.cols()) {
    throw Error("gate and up layers of different shapes");
  }
  if (fuses_silu_mul(gate, up)) {
    count_product(2 * x.rows(), gate.out_, x.cols());
    kernels::matmul_silu_mul(x.quantized(pool), gate.packed_, up.packed_, gate.bias_, up.bias_, y, pool);
    return;
  }
  if (!scratch) throw Error("the unfused SiLU(gate)*up needs a scratch buffer");
  gate.run(x, y, pool);
  up.run(x, scratch, pool);
  kernels::silu_mul(y, scratch, y, x.rows() * gate.out_);
}

uint64_t Linear::weight_bytes() const {
  return packed() ? packed_.bytes() : uint64_t(out_) * uint64_t(in_) * sizeof(float);
}

}  // namespace taihri
