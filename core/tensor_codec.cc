#include "core/tensor_codec.h"

#include <ATen/ATen.h>
#include <google/protobuf/any.pb.h>
#include <google/protobuf/descriptor.h>
#include <google/protobuf/dynamic_message.h>

#include <cstring>

namespace tbp {
namespace {

struct DTypeEntry {
  DType dtype;
  c10::ScalarType scalar;
};

constexpr DTypeEntry kDTypes[] = {
    {FLOAT32, c10::kFloat}, {FLOAT64, c10::kDouble}, {FLOAT16, c10::kHalf}, {BFLOAT16, c10::kBFloat16},
    {UINT8, c10::kByte},    {INT8, c10::kChar},      {INT16, c10::kShort},  {INT32, c10::kInt},
    {INT64, c10::kLong},    {BOOL, c10::kBool},
};

bool HostIsLittleEndian() {
  const uint16_t probe = 1;
  uint8_t first;
  std::memcpy(&first, &probe, 1);
  return first == 1;
}

}  // namespace

StatusOr<DType> DTypeFromTorch(c10::ScalarType type) {
  for (const auto& e : kDTypes) {
    if (e.scalar == type) return e.dtype;
  }
  return InvalidArgumentError(StrCat() << "tensor dtype " << c10::toString(type) << " has no tbp.DType");
}

StatusOr<c10::ScalarType> DTypeToTorch(DType dtype) {
  for (const auto& e : kDTypes) {
    if (e.dtype == dtype) return e.scalar;
  }
  return InvalidArgumentError(StrCat() << "unsupported tbp.DType " << DType_Name(dtype));
}

StatusOr<TensorProto> TensorToProto(const NamedTensor& t) {
  if (!HostIsLittleEndian()) return UnimplementedError("tensor codec needs a little-endian host");
  if (!t.tensor.defined()) {
    return InvalidArgumentError(StrCat() << "tensor '" << t.spec.name() << "' is undefined");
  }
  TBP_ASSIGN_OR_RETURN(DType dtype, DTypeFromTorch(t.tensor.scalar_type()));
  TensorProto proto;
  *proto.mutable_spec() = t.spec;
  proto.mutable_spec()->set_dtype(dtype);
  proto.mutable_spec()->clear_shape();
  for (int64_t s : t.tensor.sizes()) proto.mutable_spec()->add_shape(s);
  // Logical order; a no-op for tensors that are already contiguous on the CPU.
  const at::Tensor dense = t.tensor.cpu().contiguous();
  const size_t bytes = dense.numel() * dense.element_size();
  proto.set_data(std::string(static_cast<const char*>(dense.data_ptr()), bytes));
  return proto;
}

StatusOr<NamedTensor> TensorFromProto(const TensorProto& proto) {
  if (!HostIsLittleEndian()) return UnimplementedError("tensor codec needs a little-endian host");
  const TensorSpec& spec = proto.spec();
  TBP_ASSIGN_OR_RETURN(c10::ScalarType scalar, DTypeToTorch(spec.dtype()));
  // Validated before anything is allocated: a corrupt shape is an error, not an allocation.
  TBP_RETURN_IF_ERROR(CheckTensorProto(proto));
  const std::vector<int64_t> shape(spec.shape().begin(), spec.shape().end());
  const size_t expected = proto.data().size();
  NamedTensor out;
  out.spec = spec;
  out.tensor = at::empty(shape, at::TensorOptions().dtype(scalar));
  if (expected > 0) std::memcpy(out.tensor.data_ptr(), proto.data().data(), expected);
  return out;
}

StatusOr<PacketProto> PacketToProto(const Packet& packet) {
  PacketProto proto;
  *proto.mutable_meta() = packet.meta;
  for (const auto& t : packet.tensors) {
    TBP_ASSIGN_OR_RETURN(*proto.add_tensor(), TensorToProto(t));
  }
  if (packet.message) proto.mutable_message()->PackFrom(*packet.message);
  if (packet.failure) {
    proto.set_error(packet.failure->reason);
    proto.set_error_node(packet.failure->node);
  }
  return proto;
}

StatusOr<Packet> PacketFromProto(const PacketProto& proto) {
  Packet packet;
  packet.meta = proto.meta();
  for (const auto& t : proto.tensor()) {
    TBP_ASSIGN_OR_RETURN(NamedTensor entry, TensorFromProto(t));
    packet.tensors.push_back(std::move(entry));
  }
  if (proto.has_message()) {
    const std::string& url = proto.message().type_url();
    const std::string type_name = url.substr(url.rfind('/') + 1);
    const auto* descriptor = google::protobuf::DescriptorPool::generated_pool()->FindMessageTypeByName(type_name);
    if (descriptor == nullptr) {
      return NotFoundError(StrCat() << "packet message type '" << type_name << "' is not linked into this process");
    }
    std::shared_ptr<google::protobuf::Message> message(
        google::protobuf::MessageFactory::generated_factory()->GetPrototype(descriptor)->New());
    if (!proto.message().UnpackTo(message.get())) {
      return DataLossError(StrCat() << "packet message of type '" << type_name << "' does not parse");
    }
    packet.message = std::move(message);
  }
  if (proto.has_error()) {
    packet.failure = std::make_shared<PacketFailure>(PacketFailure{proto.error_node(), proto.error()});
  }
  return packet;
}

}  // namespace tbp
