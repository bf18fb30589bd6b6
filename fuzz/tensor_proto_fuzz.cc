// libFuzzer target: a serialised packet (tbp.PacketProto, the form packets take in files and
// between processes) on arbitrary bytes, through core/tensor_proto_checks.h, which the tensor
// codec runs before it allocates. What the checks accept must describe exactly the bytes the
// packet holds, whatever the shape claims (huge dims, zero dims, negative dims, unknown
// dtypes), and must survive a round trip through the wire format.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "core/tensor_proto_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  tbp::PacketProto packet;
  if (!packet.ParseFromArray(data, static_cast<int>(size))) return 0;
  if (!tbp::CheckPacketProto(packet).ok()) return 0;
  for (const tbp::TensorProto& t : packet.tensor()) {
    auto bytes = tbp::TensorDataBytes(t.spec());
    if (!bytes.ok() || *bytes != t.data().size()) std::abort();
    uint8_t sum = 0;  // every promised byte is there to read
    for (char c : t.data()) sum = static_cast<uint8_t>(sum + static_cast<uint8_t>(c));
    (void)sum;
  }
  std::string wire;
  if (!packet.SerializeToString(&wire)) std::abort();
  tbp::PacketProto again;
  if (!again.ParseFromString(wire) || !tbp::CheckPacketProto(again).ok()) std::abort();
  return 0;
}
