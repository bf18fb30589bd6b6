#include "core/tensor_proto_checks.h"

namespace tbp {

size_t DTypeSize(DType dtype) {
  switch (dtype) {
    case FLOAT64:
    case INT64: return 8;
    case FLOAT32:
    case INT32: return 4;
    case FLOAT16:
    case BFLOAT16:
    case INT16: return 2;
    case UINT8:
    case INT8:
    case BOOL: return 1;
    default: return 0;
  }
}

StatusOr<uint64_t> TensorDataBytes(const TensorSpec& spec) {
  constexpr uint64_t kMaxBytes = uint64_t{1} << 48;
  const uint64_t element = DTypeSize(spec.dtype());
  if (element == 0) {
    return InvalidArgumentError(StrCat() << "tensor '" << spec.name() << "': unsupported tbp.DType "
                                         << static_cast<int>(spec.dtype()));
  }
  // A zero dim makes the tensor empty whatever the others are; otherwise the product is
  // checked against the bound before each multiplication, so it never overflows.
  bool empty = false;
  for (int64_t dim : spec.shape()) {
    if (dim < 0) return InvalidArgumentError(StrCat() << "tensor '" << spec.name() << "' has negative dim " << dim);
    empty = empty || dim == 0;
  }
  if (empty) return uint64_t{0};
  uint64_t bytes = element;
  for (int64_t dim : spec.shape()) {
    if (static_cast<uint64_t>(dim) > kMaxBytes / bytes) {
      return InvalidArgumentError(StrCat() << "tensor '" << spec.name() << "': shape of " << spec.shape_size()
                                           << " dims holds more than 2^48 bytes");
    }
    bytes *= static_cast<uint64_t>(dim);
  }
  return bytes;
}

Status CheckTensorProto(const TensorProto& proto) {
  TBP_ASSIGN_OR_RETURN(const uint64_t expected, TensorDataBytes(proto.spec()));
  if (proto.data().size() != expected) {
    return DataLossError(StrCat() << "tensor '" << proto.spec().name() << "': " << proto.data().size()
                                  << " bytes of data, shape and dtype need " << expected);
  }
  return OkStatus();
}

Status CheckPacketProto(const PacketProto& proto) {
  for (const TensorProto& t : proto.tensor()) TBP_RETURN_IF_ERROR(CheckTensorProto(t));
  return OkStatus();
}

}  // namespace tbp
