// executor.device resolved against the build and the machine (core/device.h).
#include "core/device.h"

#include <c10/core/DeviceType.h>
#include <torch/cuda.h>

#include <cstdlib>
#include <regex>

namespace tbp {
namespace {

std::string Quoted(const std::string& text) { return "executor.device '" + text + "'"; }

std::string VisibleDevicesNote() {
  const char* visible = std::getenv("CUDA_VISIBLE_DEVICES");
  return visible == nullptr ? "CUDA_VISIBLE_DEVICES is unset" : std::string("CUDA_VISIBLE_DEVICES='") + visible + "'";
}

StatusOr<c10::Device> ResolveCudaDevice(const std::string& text, int index) {
  if (!BuildHasCuda()) {
    return FailedPreconditionError(Quoted(text) +
                                   ": this build of tbp has no CUDA (build the CUDA configuration: "
                                   "bash scripts/build.sh --cuda, docs/gpu.md)");
  }
  const int64_t visible = static_cast<int64_t>(torch::cuda::device_count());
  if (visible == 0) {
    return FailedPreconditionError(Quoted(text) + ": no CUDA device is visible to this process (" +
                                   VisibleDevicesNote() + ")");
  }
  if (index >= visible) {
    return FailedPreconditionError(StrCat() << Quoted(text) << ": this process sees " << visible
                                            << " CUDA device(s), cuda:0 to cuda:" << visible - 1 << " ("
                                            << VisibleDevicesNote() << ")");
  }
  return c10::Device(c10::DeviceType::CUDA, static_cast<c10::DeviceIndex>(index));
}

}  // namespace

bool BuildHasCuda() {
#ifdef TBP_WITH_CUDA
  return true;
#else
  return false;
#endif
}

StatusOr<c10::Device> ResolveDevice(const std::string& text) {
  if (text == "cpu") return c10::Device(c10::DeviceType::CPU);
  static const std::regex kCuda("^cuda(:([0-9]{1,3}))?$");
  std::smatch m;
  if (!std::regex_match(text, m, kCuda)) {
    return InvalidArgumentError(Quoted(text) + ": expected cpu, cuda or cuda:N");
  }
  return ResolveCudaDevice(text, m[2].matched ? std::stoi(m[2].str()) : 0);
}

c10::Device RunDevice(const RunParams& params) {
  const std::string text = params.Get(kRunDeviceParam);
  return text.empty() ? c10::Device(c10::DeviceType::CPU) : c10::Device(text);
}

}  // namespace tbp
