// NodeContract: what a node type declares about itself, checked when a graph is built.
//
//   static NodeContract Contract() {
//     return NodeContract("Multiplies every tensor by a factor.")
//         .Input("TENSOR", kTensorsType, "tensors to scale")
//         .Output("TENSOR", kTensorsType, "the scaled tensors")
//         .Options<ScaleOptions>()
//         .Unlimited();
//   }
//
// Port types are names compared exactly when streams are connected ("Tensors",
// "tbp.SampleRef", ...): a producer's output type must equal each consumer's input type.
// A port of tensors also declares which (TensorInput / TensorOutput, core/port_types.h), and
// a Binding gives its symbols their sizes from the node's options:
//
//   NodeContract("HD-map head ...")
//       .TensorInput("BEV", "bev: compute[T+1, C_bev, X, Y]", "present last")
//       .TensorOutput("MAP", "map_feat: compute[C_map, X, Y]; hdmap: compute[n_map, X, Y]")
//       .Options<MapHeadOptions>()
//       .Binding<MapHeadOptions>([](const MapHeadOptions& o) {
//         return ContractBinding{{{"C_bev", o.in_channels()}, {"C_map", o.channels()}}, {}};
//       });
#pragma once

#include <google/protobuf/message.h>

#include <functional>
#include <string>
#include <vector>

#include "core/port_types.h"

namespace tbp {

// A packet whose content is a set of named tensors, interpretation up to the node.
inline constexpr const char* kTensorsType = "Tensors";
// An input port of this type accepts packets of any type (generic sinks such as DiscardNode).
inline constexpr const char* kAnyType = "Any";

struct PortSpec {
  std::string tag;   // UPPER_CASE port name, e.g. "IMAGES"
  std::string type;  // packet type name, compared exactly between producer and consumer
  std::string doc;
  std::string tensors;  // the tensors of a kTensorsType port (core/port_types.h); "" = generic
};

using ContractBindingFn = std::function<ContractBinding(const google::protobuf::Message* options)>;

class NodeContract {
 public:
  // How many bodies of one node may run at once.
  static constexpr int kSerial = 1;
  static constexpr int kUnlimited = 0;

  explicit NodeContract(std::string doc = "") : doc_(std::move(doc)) {}

  NodeContract& Input(std::string tag, std::string type, std::string doc = "") {
    inputs_.push_back({std::move(tag), std::move(type), std::move(doc)});
    return *this;
  }
  NodeContract& Output(std::string tag, std::string type, std::string doc = "") {
    outputs_.push_back({std::move(tag), std::move(type), std::move(doc)});
    return *this;
  }
  // Ports of named tensors with their types, e.g. "bev: compute[T+1, C_bev, X, Y]".
  NodeContract& TensorInput(std::string tag, std::string tensors, std::string doc = "") {
    inputs_.push_back({std::move(tag), kTensorsType, std::move(doc), std::move(tensors)});
    return *this;
  }
  NodeContract& TensorOutput(std::string tag, std::string tensors, std::string doc = "") {
    outputs_.push_back({std::move(tag), kTensorsType, std::move(doc), std::move(tensors)});
    return *this;
  }
  // What the node's options give its ports: symbol sizes and replaced port texts. `bind`
  // gets the options the config set (the defaults when it set none).
  template <typename OptionsMessage>
  NodeContract& Binding(std::function<ContractBinding(const OptionsMessage&)> bind) {
    binding_ = [bind = std::move(bind)](const google::protobuf::Message* options) {
      const auto* typed = dynamic_cast<const OptionsMessage*>(options);
      return bind(typed != nullptr ? *typed : OptionsMessage::default_instance());
    };
    return *this;
  }
  // The options message the node accepts in its config's `options` field.
  template <typename OptionsMessage>
  NodeContract& Options() {
    options_prototype_ = &OptionsMessage::default_instance();
    return *this;
  }
  NodeContract& Serial() {
    max_concurrency_ = kSerial;
    return *this;
  }
  NodeContract& Unlimited() {
    max_concurrency_ = kUnlimited;
    return *this;
  }
  // Inputs arrive in source order (a sequencer is inserted); implies serial. The node's
  // Reset() runs whenever the scene changes between two consecutive samples.
  NodeContract& Ordered() {
    ordered_ = true;
    max_concurrency_ = kSerial;
    return *this;
  }
  // The node merges a fan-out: the runtime collects all parts of a sample (e.g. the six
  // cameras) and calls Process once with every part (ProcessContext::InputParts); the
  // outputs are whole-sample packets. If any part failed, the sample's failure is
  // forwarded instead and Process is not called.
  NodeContract& GatherParts() {
    gathers_parts_ = true;
    return *this;
  }

  // The node moves the model tensors of input `tag` to the run's device itself, so in a GPU run
  // they may arrive on the host (the backbone's decoded images); every other input's model
  // tensors must already be on the device (core/input_tensor.h, CheckInputTensors).
  NodeContract& UploadsInput(std::string tag) {
    uploaded_inputs_.push_back(std::move(tag));
    return *this;
  }

  const std::string& doc() const { return doc_; }
  const std::vector<PortSpec>& inputs() const { return inputs_; }
  const std::vector<PortSpec>& outputs() const { return outputs_; }
  const google::protobuf::Message* options_prototype() const { return options_prototype_; }
  std::string options_type() const {
    return options_prototype_ ? options_prototype_->GetDescriptor()->full_name() : "";
  }
  int max_concurrency() const { return max_concurrency_; }
  bool ordered() const { return ordered_; }
  bool gathers_parts() const { return gathers_parts_; }
  bool uploads_input(const std::string& tag) const {
    for (const std::string& t : uploaded_inputs_) {
      if (t == tag) return true;
    }
    return false;
  }
  // A node with no inputs is a source: the runtime calls its Process until it stops.
  bool is_source() const { return inputs_.empty(); }
  bool is_sink() const { return outputs_.empty(); }

  // The binding for `options` (empty without a Binding).
  ContractBinding Bind(const google::protobuf::Message* options) const {
    return binding_ ? binding_(options) : ContractBinding{};
  }
  // The tensor text of a port for these bindings: the binding's replacement, else the declared.
  const std::string& PortText(const PortSpec& port, const ContractBinding& binding) const {
    auto it = binding.ports.find(port.tag);
    return it != binding.ports.end() ? it->second : port.tensors;
  }

  // Port index of `tag`, or -1.
  int InputIndex(const std::string& tag) const;
  int OutputIndex(const std::string& tag) const;

  // "serial", "unlimited" or "at most N".
  std::string ConcurrencyText() const;

 private:
  std::string doc_;
  std::vector<PortSpec> inputs_;
  std::vector<PortSpec> outputs_;
  const google::protobuf::Message* options_prototype_ = nullptr;
  int max_concurrency_ = kSerial;
  bool ordered_ = false;
  bool gathers_parts_ = false;
  std::vector<std::string> uploaded_inputs_;
  ContractBindingFn binding_;
};

}  // namespace tbp
