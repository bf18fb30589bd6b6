#include "core/input_tensor.h"

#include <algorithm>
#include <cctype>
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

}  // namespace tbp
