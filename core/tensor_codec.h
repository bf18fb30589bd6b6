// Exact conversion between in-process packets/tensors and their protobuf form.
//
// Round trip guarantees: dtype, shape and every element's bits are preserved (NaN
// payloads and -0.0 included); spec fields are preserved; strides are not (the result is
// contiguous). Bytes are little-endian; the host must be little-endian too (checked).
#pragma once

#include "core/packet.h"
#include "core/status.h"
#include "proto/packet.pb.h"
#include "proto/tensor.pb.h"

namespace tbp {

StatusOr<DType> DTypeFromTorch(c10::ScalarType type);
StatusOr<c10::ScalarType> DTypeToTorch(DType dtype);
// Bytes per element of `dtype`, 0 for DTYPE_UNSPECIFIED.
size_t DTypeSize(DType dtype);

// spec + bytes of `t`. Fails for dtypes outside DType (complex, quantized).
StatusOr<TensorProto> TensorToProto(const NamedTensor& t);
// Checks that data size matches dtype x shape; names the tensor in any error.
StatusOr<NamedTensor> TensorFromProto(const TensorProto& proto);

StatusOr<PacketProto> PacketToProto(const Packet& packet);
// The message payload's type must be linked into this process (generated pool).
StatusOr<Packet> PacketFromProto(const PacketProto& proto);

}  // namespace tbp
