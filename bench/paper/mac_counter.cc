#include "bench/paper/mac_counter.h"

#include <ATen/record_function.h>

#include <atomic>
#include <cstring>

namespace tbp::bench {
namespace {

std::atomic<int64_t> g_macs{0};

std::vector<int64_t> SizesOf(const c10::IValue& v) {
  return v.isTensor() ? v.toTensor().sizes().vec() : std::vector<int64_t>{};
}

int64_t Product(const std::vector<int64_t>& v, size_t from, size_t to) {
  int64_t p = 1;
  for (size_t i = from; i < to; ++i) p *= v[i];
  return p;
}

// aten::convolution(input, weight, bias, stride, padding, dilation, transposed, output_padding,
// groups): MACs = (output elements) x (input channels per group) x (kernel elements) for a
// forward convolution, and (input elements) x (output channels per group) x (kernel elements)
// for a transposed one.
int64_t ConvolutionMacs(c10::ArrayRef<const c10::IValue> in) {
  if (in.size() < 9) return 0;
  const std::vector<int64_t> x = SizesOf(in[0]), w = SizesOf(in[1]);
  if (x.size() < 3 || w.size() != x.size()) return 0;
  const std::vector<int64_t> stride = in[3].toIntVector(), padding = in[4].toIntVector(),
                             dilation = in[5].toIntVector();
  const bool transposed = in[6].toBool();
  const int64_t groups = in[8].toInt();
  const size_t spatial = x.size() - 2;
  const int64_t kernel = Product(w, 2, w.size());
  if (transposed) return Product(x, 0, x.size()) * (w[1]) * kernel;  // w [C_in, C_out / g, k...]
  int64_t out = x[0] * w[0];
  for (size_t d = 0; d < spatial; ++d) {
    const int64_t s = stride.size() > d ? stride[d] : stride[0];
    const int64_t p = padding.size() > d ? padding[d] : padding[0];
    const int64_t dl = dilation.size() > d ? dilation[d] : dilation[0];
    out *= (x[2 + d] + 2 * p - dl * (w[2 + d] - 1) - 1) / s + 1;
  }
  return out * (x[1] / groups) * kernel;
}

int64_t MatmulMacs(const char* name, c10::ArrayRef<const c10::IValue> in) {
  auto sizes = [&](size_t i) { return i < in.size() ? SizesOf(in[i]) : std::vector<int64_t>{}; };
  if (std::strcmp(name, "aten::mm") == 0 || std::strcmp(name, "aten::bmm") == 0) {
    const auto a = sizes(0), b = sizes(1);
    return a.empty() || b.empty() ? 0 : Product(a, 0, a.size()) * b.back();
  }
  if (std::strcmp(name, "aten::addmm") == 0 || std::strcmp(name, "aten::baddbmm") == 0) {
    const auto a = sizes(1), b = sizes(2);
    return a.empty() || b.empty() ? 0 : Product(a, 0, a.size()) * b.back();
  }
  return 0;
}

std::unique_ptr<at::ObserverContext> OnStart(const at::RecordFunction& fn) {
  const char* name = fn.name();
  if (std::strcmp(name, "aten::convolution") == 0) {
    g_macs += ConvolutionMacs(fn.inputs());
  } else {
    g_macs += MatmulMacs(name, fn.inputs());
  }
  return nullptr;
}

}  // namespace

MacCounter::MacCounter() {
  g_macs = 0;
  handle_ =
      at::addGlobalCallback(at::RecordFunctionCallback(&OnStart).needsInputs(true).scopes({at::RecordScope::FUNCTION}));
}

MacCounter::~MacCounter() { at::removeCallback(handle_); }

int64_t MacCounter::macs() const { return g_macs.load(); }

}  // namespace tbp::bench
