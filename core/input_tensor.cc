#include "core/input_tensor.h"

#include <algorithm>
#include <cctype>
#include <map>
#include <sstream>

#include "core/tensor_codec.h"

namespace tbp {

std::string DimsText(const std::vector<Dim>& dims) {
  std::ostringstream os;
  os << "[";
  for (size_t i = 0; i < dims.size(); ++i) {
    if (i) os << ", ";
    if (dims[i].size > 0) {
      os << dims[i].size;
    } else {
      os << dims[i].name;
    }
  }
  os << "]";
  return os.str();
}

std::string DtypeText(at::ScalarType dtype) {
  // The packets' own dtype names (tbp.DType), in lower case: FLOAT32 -> "float32".
  StatusOr<DType> named = DTypeFromTorch(dtype);
  if (!named.ok()) return std::string(c10::toString(dtype));
  std::string text = DType_Name(*named);
  std::transform(text.begin(), text.end(), text.begin(), [](unsigned char c) { return std::tolower(c); });
  return text;
}

StatusOr<at::Tensor> InputTensor(const Packet& packet, const std::string& port, const std::string& name,
                                 std::optional<at::ScalarType> dtype, const std::vector<Dim>& dims) {
  StatusOr<at::Tensor> found = packet.Get(name);
  if (!found.ok()) {
    return Status(found.status().code(), StrCat() << "input " << port << ": " << found.status().message());
  }
  const at::Tensor t = *found;
  TBP_RET_CHECK(t.defined(), "input " << port << ": tensor '" << name << "' is undefined");
  bool ok = (!dtype || t.scalar_type() == *dtype) && t.dim() == static_cast<int64_t>(dims.size());
  for (size_t i = 0; ok && i < dims.size(); ++i) {
    ok = dims[i].size < 0 ? t.size(i) > 0 : t.size(i) == dims[i].size;
  }
  TBP_RET_CHECK(ok, "input " << port << ": tensor '" << name << "' must be " << (dtype ? DtypeText(*dtype) + " " : "")
                             << DimsText(dims) << ", got " << t.scalar_type() << " " << t.sizes());
  return t;
}

namespace {

// A model tensor on the wrong device (CheckInputTensors); `device` is unset on an input whose
// node uploads what it reads.
Status CheckPlacement(const at::Tensor& t, const std::string& port, const TensorType& type,
                      const std::optional<c10::Device>& device) {
  if (!device || type.dtype != kComputeDtype || t.device() == *device) return OkStatus();
  return FailedPreconditionError(StrCat() << "input " << port << ": tensor '" << type.name << "' is a model tensor on "
                                          << t.device() << ", the run's device is " << *device
                                          << " (a node before this one moved it off the device)");
}

// One present tensor against its type; `sizes` holds the sizes the call's free symbols took
// so far. With `leading`, the type describes the tensor's last dims (a batch's leading axes).
Status CheckShape(const at::Tensor& t, const std::string& port, const TensorType& type,
                  const std::string& compute_dtype, bool leading, std::map<std::string, int64_t>* sizes) {
  TBP_RET_CHECK(t.defined(), "input " << port << ": tensor '" << type.name << "' is undefined");
  const std::string dtype = ResolvedDtype(type.dtype, compute_dtype);
  std::vector<Dim> expected;  // for the message: known sizes as numbers
  for (const TensorDim& d : type.dims) {
    auto it = d.size > 0 ? sizes->end() : sizes->find(d.symbol);
    expected.push_back({d.symbol.c_str(), d.size > 0 ? d.size : (it != sizes->end() ? it->second : -1)});
  }
  const int64_t lead = t.dim() - static_cast<int64_t>(expected.size());
  bool ok = (dtype == kAnyTensorDtype || DtypeText(t.scalar_type()) == dtype) && (leading ? lead >= 0 : lead == 0);
  for (size_t i = 0; ok && i < expected.size(); ++i) {
    const int64_t size = t.size(lead + static_cast<int64_t>(i));
    ok = expected[i].size < 0 ? size > 0 : size == expected[i].size;
  }
  const std::string dims = DimsText(expected);
  TBP_RET_CHECK(
      ok, "input " << port << ": tensor '" << type.name << "' must be " << (dtype == kAnyTensorDtype ? "" : dtype + " ")
                   << (leading ? "[..., " + dims.substr(1) : dims) << ", got " << t.scalar_type() << " " << t.sizes());
  for (size_t i = 0; i < expected.size(); ++i) {
    if (expected[i].size < 0) sizes->emplace(type.dims[i].symbol, t.size(lead + static_cast<int64_t>(i)));
  }
  return OkStatus();
}

// Every tensor one port declares: `find` gives it or null, `missing` the error for an absent
// one that is not optional.
template <typename Find, typename Missing>
Status CheckPort(const std::string& port, const PortTensors& types, const Find& find, const Missing& missing,
                 const std::string& compute_dtype, const std::optional<c10::Device>& device, bool leading,
                 std::map<std::string, int64_t>* sizes) {
  for (const TensorType& type : types.tensors) {
    const at::Tensor* t = find(type.name);
    if (t == nullptr && type.optional) continue;
    if (t == nullptr) return missing(type.name);
    TBP_RETURN_IF_ERROR(CheckShape(*t, port, type, compute_dtype, leading, sizes));
    TBP_RETURN_IF_ERROR(CheckPlacement(*t, port, type, device));
  }
  return OkStatus();
}

// Where port `p`'s model tensors must be: the run's device, or anywhere on an uploading input.
std::optional<c10::Device> PortDevice(const NodeContract& contract, size_t p, c10::Device compute_device) {
  if (contract.uploads_input(contract.inputs()[p].tag)) return std::nullopt;
  return compute_device;
}

}  // namespace

Status CheckInputTensors(const NodeContract& contract, const std::vector<PortTensors>& types,
                         const std::vector<std::vector<PacketPtr>>& packets, const std::string& compute_dtype,
                         c10::Device compute_device) {
  std::map<std::string, int64_t> sizes;
  for (size_t p = 0; p < types.size() && p < packets.size(); ++p) {
    const std::string& port = contract.inputs()[p].tag;
    for (const PacketPtr& packet : packets[p]) {
      auto find = [&](const std::string& name) -> const at::Tensor* {
        const NamedTensor* entry = packet->Find(name);
        return entry != nullptr ? &entry->tensor : nullptr;
      };
      auto missing = [&](const std::string& name) {
        return Status(packet->Get(name).status()).WithPrefix("input " + port);
      };
      TBP_RETURN_IF_ERROR(CheckPort(port, types[p], find, missing, compute_dtype,
                                    PortDevice(contract, p, compute_device), /*leading=*/false, &sizes));
    }
  }
  return OkStatus();
}

Status CheckBatchTensors(const NodeContract& contract, const std::vector<PortTensors>& types,
                         const std::vector<std::map<std::string, at::Tensor>>& batches,
                         const std::string& compute_dtype, c10::Device compute_device) {
  std::map<std::string, int64_t> sizes;
  for (size_t p = 0; p < types.size() && p < batches.size(); ++p) {
    const std::string& port = contract.inputs()[p].tag;
    const std::map<std::string, at::Tensor>& batch = batches[p];
    auto find = [&](const std::string& name) -> const at::Tensor* {
      auto it = batch.find(name);
      // A tensor the port carries after an activation comes raw in a batch (model/batched_node.h).
      if (it == batch.end()) it = batch.find(name + "_logits");
      return it != batch.end() ? &it->second : nullptr;
    };
    auto missing = [&](const std::string& name) {
      std::string have;
      for (const auto& [n, tensor] : batch) have += (have.empty() ? "" : ", ") + n;
      return InvalidArgumentError(StrCat()
                                  << "input " << port << " has no tensor '" << name << "' (has: " << have << ")");
    };
    TBP_RETURN_IF_ERROR(CheckPort(port, types[p], find, missing, compute_dtype, PortDevice(contract, p, compute_device),
                                  /*leading=*/true, &sizes));
  }
  return OkStatus();
}

}  // namespace tbp
