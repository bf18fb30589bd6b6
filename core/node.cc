#include "core/node.h"

namespace tbp {

std::string RunParams::Get(const std::string& key, const std::string& fallback) const {
  auto it = values.find(key);
  return it == values.end() ? fallback : it->second;
}

ProcessContext::ProcessContext(const std::string* node_name, const NodeContract* contract,
                               std::vector<PacketPtr> inputs, PacketMeta meta)
    : node_name_(node_name),
      contract_(contract),
      inputs_(std::move(inputs)),
      meta_(std::move(meta)),
      emitted_(contract->outputs().size()) {
  // Not a gathering node: each port's single packet is its one part.
  for (const auto& packet : inputs_) parts_.push_back({packet});
}

ProcessContext::ProcessContext(const std::string* node_name, const NodeContract* contract,
                               std::vector<std::vector<PacketPtr>> parts, PacketMeta meta)
    : node_name_(node_name),
      contract_(contract),
      parts_(std::move(parts)),
      meta_(std::move(meta)),
      emitted_(contract->outputs().size()) {
  for (const auto& port : parts_) inputs_.push_back(port.empty() ? nullptr : port.front());
}

namespace {
int CheckedIndex(const NodeContract& contract, const std::string& node, const std::string& tag, size_t size) {
  const int index = contract.InputIndex(tag);
  if (index < 0 || index >= static_cast<int>(size)) {
    // A node asking for a port it did not declare is a programming error in the node.
    throw std::logic_error("node '" + node + "' read undeclared input port '" + tag + "'");
  }
  return index;
}
}  // namespace

PacketPtr ProcessContext::InputPtr(const std::string& tag) const {
  return inputs_[CheckedIndex(*contract_, *node_name_, tag, inputs_.size())];
}

const std::vector<PacketPtr>& ProcessContext::InputParts(const std::string& tag) const {
  const int index = CheckedIndex(*contract_, *node_name_, tag, inputs_.size());
  return parts_[index];
}

Packet ProcessContext::NewPacket() const {
  Packet packet;
  packet.meta = meta_;
  return packet;
}

Status ProcessContext::Emit(const std::string& tag, Packet packet) {
  return Emit(tag, std::make_shared<const Packet>(std::move(packet)));
}

Status ProcessContext::Emit(const std::string& tag, PacketPtr packet) {
  const int index = contract_->OutputIndex(tag);
  if (index < 0) {
    return InternalError(StrCat() << "node '" << *node_name_ << "' emitted on undeclared output port '" << tag << "'");
  }
  emitted_[index].push_back(std::move(packet));
  return OkStatus();
}

}  // namespace tbp
