#include "apps/tbp/evaluation_graph.h"

#include "core/graph_config.h"
#include "core/node_lookup.h"
#include "stages/common/common_options.pb.h"
#include "stages/postprocess/postprocess_options.pb.h"
#include "stages/temporal_model/temporal_model_options.pb.h"

namespace tbp::app {
namespace {

// The stream behind "TAG:stream" of `node` for `tag`, or "".
std::string StreamOf(const google::protobuf::RepeatedPtrField<std::string>& entries, const std::string& tag) {
  for (const std::string& e : entries) {
    const size_t colon = e.find(':');
    if (colon != std::string::npos && e.substr(0, colon) == tag) return e.substr(colon + 1);
  }
  return "";
}

NodeConfig* AddNode(GraphConfig* config, const std::string& name, const std::string& type) {
  NodeConfig* n = config->add_node();
  n->set_name(name);
  n->set_type(type);
  return n;
}

}  // namespace

Status AddEvaluationNodes(GraphConfig* config, EvaluationSettings* settings) {
  for (const NodeConfig& n : config->node()) {
    TBP_RET_CHECK(n.name().rfind("eval_", 0) != 0,
                  "node name '" << n.name() << "' is reserved for the nodes tbp eval adds (eval_*)");
  }
  TBP_ASSIGN_OR_RETURN(const NodeConfig* source, TheNodeOfType(*config, "NuScenesSourceNode", "tbp eval"));
  TBP_ASSIGN_OR_RETURN(const NodeConfig* heads, TheNodeOfType(*config, "HeadsNode", "tbp eval"));
  TBP_ASSIGN_OR_RETURN(const NodeConfig* temporal, TheNodeOfType(*config, "TemporalModelNode", "tbp eval"));
  const std::string sample = StreamOf(source->output_stream(), "SAMPLE");
  const std::string outputs = StreamOf(heads->output_stream(), "OUTPUTS");
  TBP_RET_CHECK(!sample.empty() && !outputs.empty(),
                "the source's SAMPLE or the heads' OUTPUTS stream is not connected");
  TBP_ASSIGN_OR_RETURN(std::unique_ptr<google::protobuf::Message> temporal_options, UnpackNodeOptions(*temporal));
  const auto* t = dynamic_cast<const TemporalModelOptions*>(temporal_options.get());
  TBP_RET_CHECK(t != nullptr, "node '" << temporal->name() << "' has no TemporalModelOptions");
  const BevGridOptions grid = t->grid();
  settings->resolution = grid.resolution();

  NodeConfig* post = AddNode(config, "eval_postprocess", "PostprocessNode");
  post->add_input_stream("OUTPUTS:" + outputs);
  post->add_output_stream("INSTANCES:eval_instances");
  PostprocessOptions post_options;
  post_options.set_future_instances(settings->future_instances);
  post->mutable_options()->PackFrom(post_options);

  NodeConfig* write = AddNode(config, "eval_write_instances", "TensorDumpNode");
  write->add_input_stream("TENSORS:eval_instances");
  TensorDumpOptions dump;
  dump.set_subdir("instances");
  dump.add_tensor("instance");
  dump.add_file_name("instance");
  dump.add_tensor("segmentation_argmax");
  dump.add_file_name("segmentation");
  write->mutable_options()->PackFrom(dump);

  NodeConfig* labels = AddNode(config, "eval_labels", "LabelsNode");
  labels->add_input_stream("SAMPLE:" + sample);
  labels->add_output_stream("LABELS:eval_labels");
  LabelsNodeOptions label_options;
  *label_options.mutable_grid() = grid;
  label_options.set_warp(settings->warp);
  label_options.set_future_frames(t->future_frames());
  labels->mutable_options()->PackFrom(label_options);

  NodeConfig* write_labels = AddNode(config, "eval_write_labels", "TensorDumpNode");
  write_labels->add_input_stream("TENSORS:eval_labels");
  TensorDumpOptions label_dump;
  label_dump.set_subdir("labels");
  label_dump.set_skip_empty(true);
  for (const auto& [tensor, file] : {std::pair<std::string, std::string>{"gt_instance", "instance"},
                                     {"gt_segmentation", "segmentation"},
                                     {"gt_hdmap", "hdmap"}}) {
    label_dump.add_tensor(tensor);
    label_dump.add_file_name(file);
  }
  write_labels->mutable_options()->PackFrom(label_dump);

  NodeConfig* metrics = AddNode(config, "eval_metrics", "MetricsNode");
  metrics->add_input_stream("PRED:eval_instances");
  metrics->add_input_stream("GT:eval_labels");
  MetricsNodeOptions metric_options;
  metric_options.set_resolution(grid.resolution());
  metric_options.set_short_range_m(settings->short_range_m);
  metrics->mutable_options()->PackFrom(metric_options);
  return OkStatus();
}

}  // namespace tbp::app
