#include "model/kernels/dense.h"

#include <omp.h>

#include <map>
#include <memory>
#include <mutex>
#include <oneapi/dnnl/dnnl.hpp>
#include <sstream>
#include <stdexcept>
#include <tuple>
#include <unordered_map>
#include <vector>

#include "model/kernels/dense_shape.h"

// matmul::desc is oneDNN 2's API (3.0 folded it into primitive_desc).
#if DNNL_VERSION_MAJOR != 2
#error "model/kernels/dense.cc is written for oneDNN 2.x"
#endif

namespace tbp::kernels {
namespace {

using dnnl::memory;

struct Key {
  int64_t rows, in_features, in_stride, out_features, out_stride;
  bool bias, accumulate;
  Activation activation;
  int threads;
  bool operator<(const Key& o) const {
    return std::tie(rows, in_features, in_stride, out_features, out_stride, bias, accumulate, activation, threads) <
           std::tie(o.rows, o.in_features, o.in_stride, o.out_features, o.out_stride, o.bias, o.accumulate,
                    o.activation, o.threads);
  }
};

struct Primitive {
  dnnl::matmul::primitive_desc pd;
  dnnl::matmul matmul;
  size_t scratch_bytes = 0;
};

const dnnl::engine& Engine() {
  static const dnnl::engine engine(dnnl::engine::kind::cpu, 0);
  return engine;
}

// The shapes a model uses are few (a handful of layer widths times a chunk size and its tail),
// so the cache is only cleared if something unexpected floods it.
constexpr size_t kMaxCachedPrimitives = 4096;

Primitive Build(const Key& k) {
  const memory::desc src({k.rows, k.in_features}, memory::data_type::f32, {k.in_stride, 1});
  // weight [out, in] row-major is the matmul's [in, out] operand with strides (1, in).
  const memory::desc weights({k.in_features, k.out_features}, memory::data_type::f32, {1, k.in_features});
  const memory::desc bias({1, k.out_features}, memory::data_type::f32, memory::format_tag::ab);
  const memory::desc dst({k.rows, k.out_features}, memory::data_type::f32, {k.out_stride, 1});
  dnnl::post_ops ops;
  if (k.activation == Activation::kRelu) ops.append_eltwise(1.0f, dnnl::algorithm::eltwise_relu, 0.0f, 0.0f);
  if (k.activation == Activation::kGeluErf) ops.append_eltwise(1.0f, dnnl::algorithm::eltwise_gelu_erf, 0.0f, 0.0f);
  if (k.accumulate) ops.append_sum(1.0f);
  dnnl::primitive_attr attr;
  attr.set_post_ops(ops);
  attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);
  const dnnl::matmul::desc desc =
      k.bias ? dnnl::matmul::desc(src, weights, bias, dst) : dnnl::matmul::desc(src, weights, dst);
  Primitive p;
  p.pd = dnnl::matmul::primitive_desc(desc, attr, Engine());
  p.matmul = dnnl::matmul(p.pd);
  p.scratch_bytes = p.pd.scratchpad_desc().get_size();
  return p;
}

// Shared, so that clearing the cache never pulls a primitive from under a running call.
std::shared_ptr<const Primitive> Lookup(const Key& key) {
  static std::mutex mutex;
  static std::map<Key, std::shared_ptr<const Primitive>> cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  if (cache.size() >= kMaxCachedPrimitives) cache.clear();
  try {
    return cache.emplace(key, std::make_shared<const Primitive>(Build(key))).first->second;
  } catch (const dnnl::error& e) {
    std::ostringstream os;
    os << "Dense: oneDNN rejects a matmul of " << key.rows << " rows, " << key.in_features << " -> " << key.out_features
       << " features (strides " << key.in_stride << ", " << key.out_stride << "): " << e.what();
    throw std::runtime_error(os.str());
  }
}

}  // namespace

void Dense(const float* in, int64_t rows, int64_t in_features, int64_t in_stride, const float* weight,
           const float* bias, int64_t out_features, float* out, int64_t out_stride, Activation activation,
           bool accumulate) {
  if (rows <= 0) return;
  CheckDenseShape(rows, in_features, in_stride, out_features, out_stride);
  const int threads = omp_in_parallel() ? 1 : omp_get_max_threads();
  const Key key{rows,       in_features, in_stride, out_features, out_stride, bias != nullptr,
                accumulate, activation,  threads};
  const std::shared_ptr<const Primitive> primitive = Lookup(key);
  const Primitive& p = *primitive;
  thread_local dnnl::stream stream(Engine());
  thread_local std::vector<char> scratch;
  if (scratch.size() < p.scratch_bytes) scratch.resize(p.scratch_bytes);
  const auto& engine = Engine();
  // oneDNN takes non-const handles; it only reads src, weights and bias.
  memory src(p.pd.src_desc(), engine, const_cast<float*>(in));
  memory wei(p.pd.weights_desc(), engine, const_cast<float*>(weight));
  memory dst(p.pd.dst_desc(), engine, out);
  memory pad(p.pd.scratchpad_desc(), engine, scratch.data());
  std::unordered_map<int, memory> args = {
      {DNNL_ARG_SRC, src}, {DNNL_ARG_WEIGHTS, wei}, {DNNL_ARG_DST, dst}, {DNNL_ARG_SCRATCHPAD, pad}};
  if (bias != nullptr) {
    args.emplace(DNNL_ARG_BIAS, memory(p.pd.bias_desc(), engine, const_cast<float*>(bias)));
  }
  try {
    p.matmul.execute(stream, args);
    stream.wait();
  } catch (const dnnl::error& e) {
    std::ostringstream os;
    os << "Dense: oneDNN failed on a matmul of " << rows << " rows, " << in_features << " -> " << out_features
       << " features: " << e.what();
    throw std::runtime_error(os.str());
  }
}

}  // namespace tbp::kernels
