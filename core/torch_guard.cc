#include "core/torch_guard.h"

#include <ATen/Parallel.h>
#include <c10/core/InferenceMode.h>
#include <c10/util/Exception.h>

#include "core/torch_compat.h"

namespace tbp {

Bf16AutocastScope::Bf16AutocastScope(bool enabled) {
  if (enabled) autocast_ = std::make_unique<compat::CudaBf16Autocast>();
}

Bf16AutocastScope::~Bf16AutocastScope() = default;

bool IsReducedFloat(const at::Tensor& t) {
  return t.defined() && (t.scalar_type() == at::kBFloat16 || t.scalar_type() == at::kHalf);
}

at::Tensor Float32IfReduced(const at::Tensor& t) { return IsReducedFloat(t) ? t.to(at::kFloat) : t; }

void SetIntraOpThreads(int threads) {
  if (threads > 0 && at::get_num_threads() != threads) at::set_num_threads(threads);
}

Status RunGuarded(const std::string& what, bool inference_mode, int intra_op_threads, const std::function<Status()>& fn,
                  bool cuda_bf16_autocast) {
  try {
    SetIntraOpThreads(intra_op_threads);
    c10::InferenceMode mode(inference_mode);
    const Bf16AutocastScope autocast(cuda_bf16_autocast);
    return fn();
  } catch (const c10::Error& e) {
    return InternalError(StrCat() << what << " threw: " << e.what_without_backtrace());
  } catch (const std::exception& e) {
    return InternalError(StrCat() << what << " threw: " << e.what());
  } catch (...) {
    return InternalError(StrCat() << what << " threw a non-standard exception");
  }
}

}  // namespace tbp
