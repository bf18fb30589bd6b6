#include "core/npy_tensor.h"

#include <ATen/ATen.h>

#include "core/npy.h"

namespace tbp {
namespace {

struct DtypePair {
  c10::ScalarType scalar;
  NpyDtype npy;
};

constexpr DtypePair kDtypes[] = {
    {c10::kFloat, NpyDtype::kFloat32}, {c10::kDouble, NpyDtype::kFloat64}, {c10::kHalf, NpyDtype::kFloat16},
    {c10::kByte, NpyDtype::kUint8},    {c10::kChar, NpyDtype::kInt8},      {c10::kShort, NpyDtype::kInt16},
    {c10::kInt, NpyDtype::kInt32},     {c10::kLong, NpyDtype::kInt64},     {c10::kBool, NpyDtype::kBool},
};

}  // namespace

Status WriteNpy(const std::string& path, const at::Tensor& tensor) {
  const DtypePair* pair = nullptr;
  for (const auto& p : kDtypes) {
    if (p.scalar == tensor.scalar_type()) pair = &p;
  }
  if (pair == nullptr) {
    return InvalidArgumentError(StrCat() << "cannot write " << path << ": dtype " << c10::toString(tensor.scalar_type())
                                         << " has no NumPy equivalent");
  }
  const at::Tensor dense = tensor.cpu().contiguous();
  NpyHeader header;
  header.dtype = pair->npy;
  header.shape.assign(dense.sizes().begin(), dense.sizes().end());
  return WriteNpyArray(path, header, dense.data_ptr());
}

StatusOr<at::Tensor> ReadNpy(const std::string& path) {
  TBP_ASSIGN_OR_RETURN(NpyFile file, OpenNpy(path));
  c10::ScalarType scalar = c10::kFloat;
  for (const auto& p : kDtypes) {
    if (p.npy == file.header.dtype) scalar = p.scalar;
  }
  at::Tensor out = at::empty(file.header.shape, at::TensorOptions().dtype(scalar));
  TBP_RETURN_IF_ERROR(ReadNpyData(&file, out.data_ptr(), path));
  return out;
}

}  // namespace tbp
