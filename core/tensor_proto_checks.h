// What a serialised tensor (tbp.TensorProto) must satisfy before any memory is allocated for
// it: a known dtype, non-negative dims whose product does not overflow, and exactly the bytes
// they need. Torch-free, so that the fuzzers (fuzz/tensor_proto_fuzz.cc) reach it without
// LibTorch; core/tensor_codec.h builds tensors only from protos that pass.
#pragma once

#include <cstddef>
#include <cstdint>

#include "core/status.h"
#include "proto/packet.pb.h"
#include "proto/tensor.pb.h"

namespace tbp {

// Bytes per element of `dtype`, 0 for DTYPE_UNSPECIFIED and values outside the enum.
size_t DTypeSize(DType dtype);

// The bytes a tensor of `spec` holds. Fails, naming the tensor, on an unknown dtype, a
// negative dim, or a size past 2^48 bytes (256 TiB: larger is a corrupt header, not data).
StatusOr<uint64_t> TensorDataBytes(const TensorSpec& spec);

// TensorDataBytes, and the data holding exactly that many bytes.
Status CheckTensorProto(const TensorProto& proto);

// CheckTensorProto for every tensor of the packet.
Status CheckPacketProto(const PacketProto& proto);

}  // namespace tbp
