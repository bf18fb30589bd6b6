// Exact conversion between in-process packets/tensors and their protobuf form.
//
// Round trip guarantees: dtype, shape and every element's bits are preserved (NaN
// payloads and -0.0 included); spec fields are preserved; strides are not (the result is
// contiguous). Bytes are little-endian; the host must be little-endian too (checked).
#pragma once

#include "core/packet.h"
#include "core/status.h"
#include "core/tensor_proto_checks.h"
#include "proto/packet.pb.h"
#include "proto/tensor.pb.h"

namespace tbp {

StatusOr<DType> DTypeFromTorch(c10::ScalarType type);
StatusOr<c10::ScalarType> DTypeToTorch(DType dtype);
// DTypeSize and the checks of a TensorProto are torch-free: core/tensor_proto_checks.h.

// spec + bytes of `t`. Fails for dtypes outside DType (complex, quantized).
StatusOr<TensorProto> TensorToProto(const NamedTensor& t);
// Checks the proto (CheckTensorProto) before allocating; names the tensor in any error.
StatusOr<NamedTensor> TensorFromProto(const TensorProto& proto);

StatusOr<PacketProto> PacketToProto(const Packet& packet);
// The message payload's type must be linked into this process (generated pool).
StatusOr<Packet> PacketFromProto(const PacketProto& proto);

}  // namespace tbp
