#include "train/trainable_model.h"

#include <google/protobuf/message.h>

#include <algorithm>
#include <map>
#include <set>

#include "core/device.h"
#include "core/graph_builder.h"
#include "core/input_tensor.h"
#include "core/node_lookup.h"
#include "core/port_type_check.h"
#include "core/torch_guard.h"
#include "data/images/image_ops.h"
#include "geometry/bev_grid_options.h"
#include "model/batched_node.h"
#include "stages/image_decode/image_decode_options.pb.h"
#include "stages/stages.h"
#include "stages/temporal_buffer/temporal_buffer_options.pb.h"
#include "stages/temporal_model/temporal_model_options.pb.h"

namespace tbp::train {

struct TrainableModel::PathNode {
  std::string name, type;
  std::shared_ptr<const google::protobuf::Message> options;  // outlives the node's Open
  std::unique_ptr<Node> node;
  model::BatchedNode* batched = nullptr;
  std::vector<std::string> input_streams, output_streams;
  NodeContract contract;
  std::vector<PortTensors> input_types;  // checked on each batch, as the runtime checks packets
};

namespace {

int NodeWithOptions(const ValidatedGraph& graph, const google::protobuf::Message* options) {
  for (size_t i = 0; i < graph.nodes.size(); ++i) {
    if (graph.nodes[i].options.get() == options) return static_cast<int>(i);
  }
  return -1;
}

// The nodes downstream of `from` that are, or feed, a node owning a model part: the model
// path, in topological order. Errors: no part downstream, a part the decoder does not reach.
StatusOr<std::vector<int>> ModelPath(const ValidatedGraph& graph, int from) {
  const std::vector<int> downstream = DownstreamNodes(graph, from);
  const std::set<int> reached(downstream.begin(), downstream.end());
  std::vector<bool> on_path(graph.nodes.size(), false);
  std::vector<int> stack;
  for (size_t i = 0; i < graph.nodes.size(); ++i) {
    if (model::ModelPartRegistry::Global().Find(graph.nodes[i].type) == nullptr) continue;
    TBP_RET_CHECK(reached.count(static_cast<int>(i)) > 0,
                  "node '" << graph.nodes[i].name << "' owns a model part but no stream from the image decoder '"
                           << graph.nodes[from].name << "' reaches it");
    on_path[i] = true;
    stack.push_back(static_cast<int>(i));
  }
  TBP_RET_CHECK(!stack.empty(), "graph '" << graph.config.name() << "' has no node owning a model part");
  while (!stack.empty()) {  // upstream of the parts, up to the decoder
    const int at = stack.back();
    stack.pop_back();
    for (const PortRef& source : graph.nodes[at].sources) {
      if (source.node == from || on_path[source.node] || reached.count(source.node) == 0) continue;
      on_path[source.node] = true;
      stack.push_back(source.node);
    }
  }
  std::vector<int> path;
  for (size_t i = 0; i < graph.nodes.size(); ++i) {
    if (on_path[i]) path.push_back(static_cast<int>(i));
  }
  return path;
}

}  // namespace

TrainableModel::~TrainableModel() = default;

StatusOr<std::unique_ptr<TrainableModel>> TrainableModel::Create(const GraphConfig& config,
                                                                 const std::string& checkpoint,
                                                                 std::optional<c10::Device> device) {
  std::unique_ptr<TrainableModel> model(new TrainableModel());
  TBP_RETURN_IF_ERROR(model->OpenPath(config, checkpoint, device));
  model->Train(true);
  return model;
}

Status TrainableModel::OpenPath(const GraphConfig& config, const std::string& checkpoint,
                                std::optional<c10::Device> device) {
  stages::LinkBuiltinStages();  // a graph of built-in nodes builds whoever calls (no set-up needed)
  TBP_ASSIGN_OR_RETURN(const ValidatedGraph graph, BuildGraph(config));
  if (device) {
    device_ = *device;
  } else {
    TBP_ASSIGN_OR_RETURN(device_, ResolveDevice(config.executor().device()));  // BuildGraph checked it
  }
  params_.values[kRunDeviceParam] = device_.str();
  autocast_ = device_.is_cuda() && config.executor().precision() == BF16;  // BuildGraph refuses it elsewhere
  TBP_ASSIGN_OR_RETURN(const ImageDecodeOptions* decode,
                       TheNodeWithOptions<ImageDecodeOptions>(graph, "image decoder", "training"));
  spec_.image_height = decode->height();
  spec_.image_width = decode->width();
  for (int c = 0; c < 3; ++c) {
    spec_.mean[c] = decode->mean_size() == 3 ? decode->mean(c) : images::kImageNetMean[c];
    spec_.std[c] = decode->std_size() == 3 ? decode->std(c) : images::kImageNetStd[c];
  }
  TBP_ASSIGN_OR_RETURN(const TemporalBufferOptions* buffer,
                       TheNodeWithOptions<TemporalBufferOptions>(graph, "temporal buffer", "training"));
  spec_.frames = buffer->frames();
  spec_.warp = buffer->mode() == TemporalBufferOptions::WARP;
  TBP_ASSIGN_OR_RETURN(const TemporalModelOptions* temporal,
                       TheNodeWithOptions<TemporalModelOptions>(graph, "temporal model", "training"));
  spec_.future_frames = temporal->future_frames();
  spec_.grid = geometry::BevGridFrom(temporal->grid());

  const int decoder = NodeWithOptions(graph, decode);
  TBP_RET_CHECK(graph.nodes[decoder].output_streams.size() == 1,
                "image decoder '" << graph.nodes[decoder].name << "' must have one output stream");
  input_stream_ = graph.nodes[decoder].output_streams[0];
  if (!checkpoint.empty()) params_.values["checkpoint"] = checkpoint;

  TBP_ASSIGN_OR_RETURN(const std::vector<int> path, ModelPath(graph, decoder));
  std::set<std::string> available = {input_stream_};
  std::map<std::string, std::string> owner_of_part;
  for (const int index : path) {
    const BuiltNode& built = graph.nodes[index];
    for (size_t port = 0; port < built.input_streams.size(); ++port) {
      TBP_RET_CHECK(available.count(built.input_streams[port]) > 0,
                    "node '" << built.name << "' on the model path reads stream '" << built.input_streams[port]
                             << "' from node '" << graph.nodes[built.sources[port].node].name
                             << "', which is not on the path from the image decoder; training has no batch for it");
    }
    available.insert(built.output_streams.begin(), built.output_streams.end());
    PathNode p{built.name,          built.type,           built.options,  built.factory(),  nullptr,
               built.input_streams, built.output_streams, built.contract, built.input_types};
    p.batched = dynamic_cast<model::BatchedNode*>(p.node.get());
    TBP_RET_CHECK(p.batched != nullptr, "node '" << built.name << "' (" << built.type
                                                 << ") is on the model path from the decoder to the heads but has "
                                                 << "no batched forward (model/batched_node.h); training cannot "
                                                 << "run through it");
    OpenContext ctx(built.name, built.options.get(), &params_);
    Status opened = p.node->Open(ctx);
    if (!opened.ok()) {
      return Status(opened.code(), StrCat() << "node '" << built.name << "': " << opened.message());
    }
    if (const model::ModelPartInfo* info = model::ModelPartRegistry::Global().Find(built.type)) {
      auto [it, fresh] = owner_of_part.emplace(info->part, built.name);
      TBP_RET_CHECK(
          fresh, "nodes '" << it->second << "' and '" << built.name << "' both own model part '" << info->part << "'");
      model::ModulePtr module = p.batched->PartModule();
      TBP_RET_CHECK(module != nullptr, "node '" << built.name << "' owns model part '" << info->part
                                                << "' but holds no module after Open");
      parts_.emplace_back(info->part, std::move(module));
    }
    path_.push_back(std::move(p));
  }
  return OkStatus();
}

void TrainableModel::Train(bool on) {
  for (auto& [name, module] : parts_) module->train(on);
}

std::vector<torch::Tensor> TrainableModel::BackboneParameters() const {
  std::vector<torch::Tensor> out;
  for (const auto& [name, module] : parts_) {
    if (name == "backbone") out = module->parameters();
  }
  return out;
}

std::vector<torch::Tensor> TrainableModel::OtherParameters() const {
  std::vector<torch::Tensor> out;
  for (const auto& [name, module] : parts_) {
    if (name == "backbone") continue;
    for (const torch::Tensor& p : module->parameters()) out.push_back(p);
  }
  return out;
}

model::CheckpointParts TrainableModel::Parts() const {
  model::CheckpointParts out;
  for (const auto& [name, module] : parts_) out.emplace_back(name, module.get());
  return out;
}

Status TrainableModel::Load(const std::string& checkpoint) {
  for (auto& [name, module] : parts_) TBP_RETURN_IF_ERROR(model::LoadCheckpointPart(*module, checkpoint, name));
  return OkStatus();
}

namespace {

// One node's batched forward, under autocast in BF16 (executor.precision) with what it returns
// back in float32, as the graph's runtime runs a node's Process: the losses see float32.
StatusOr<std::vector<model::TensorBatch>> ForwardNode(model::BatchedNode& node,
                                                      const std::vector<model::TensorBatch>& inputs,
                                                      const model::BatchContext& context, bool autocast) {
  if (!autocast) return node.ForwardBatch(inputs, context);
  StatusOr<std::vector<model::TensorBatch>> outputs = [&] {
    const Bf16AutocastScope bf16(true);
    return node.ForwardBatch(inputs, context);
  }();
  if (!outputs.ok()) return outputs;
  for (model::TensorBatch& batch : *outputs) {
    for (auto& [name, tensor] : batch) tensor = Float32IfReduced(tensor);
  }
  return outputs;
}

}  // namespace

ModelOutputs TrainableModel::Forward(const ModelInputs& in) {
  TORCH_CHECK(in.images.dim() == 6 && in.images.size(1) == spec_.frames, "TrainableModel: images must be [B, ",
              spec_.frames, ", N, 3, H, W], got ", in.images.sizes());
  const model::BatchContext context{in.bev_to_global};
  std::map<std::string, model::TensorBatch> streams;
  streams[input_stream_] = {{"image", in.images},
                            {"intrinsics", in.intrinsics},
                            {"sensor_to_ego", in.sensor_to_ego},
                            {"ego_to_global", in.ego_to_global}};
  model::TensorBatch produced;  // every tensor the path makes, by name
  for (PathNode& p : path_) {
    std::vector<model::TensorBatch> inputs;
    for (const std::string& stream : p.input_streams) inputs.push_back(streams.at(stream));
    const Status typed = CheckBatchTensors(p.contract, p.input_types, inputs, kExecutorComputeDtype, device_);
    TORCH_CHECK(typed.ok(), "node '", p.name, "' (", p.type, "): ", typed.message());
    StatusOr<std::vector<model::TensorBatch>> outputs = ForwardNode(*p.batched, inputs, context, autocast_);
    TORCH_CHECK(outputs.ok(), "node '", p.name, "' (", p.type, "): ", outputs.status().message());
    TORCH_CHECK(outputs->size() == p.output_streams.size(), "node '", p.name, "' returned ", outputs->size(),
                " batched outputs for its ", p.output_streams.size(), " output ports");
    for (size_t o = 0; o < outputs->size(); ++o) {
      for (const auto& [name, tensor] : (*outputs)[o]) produced[name] = tensor;
      streams[p.output_streams[o]] = std::move((*outputs)[o]);
    }
  }
  auto take = [&](const char* name) {
    auto it = produced.find(name);
    TORCH_CHECK(it != produced.end(), "TrainableModel: no node on the model path produces '", name,
                "', which the losses need");
    return it->second;
  };
  ModelOutputs out;
  out.heads.segmentation = take("segmentation_logits");
  out.heads.centerness = take("centerness_logits");
  out.heads.offset = take("offset");
  out.heads.flow = take("flow");
  out.hdmap_logits = take("hdmap_logits");
  return out;
}

}  // namespace tbp::train
