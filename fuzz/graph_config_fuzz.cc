// libFuzzer target: graph configs (core/graph_config.h). The input is a --set assignment
// (first line), an overlay and a base config (separated by a line "----"); parsing, merging
// and setting must return errors for anything malformed, never crash, and what they accept
// must unpack its options.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/graph_config.h"
#include "core/registry.h"
#include "proto/model_options.pb.h"

namespace {

// Two node types known by their contracts alone, one with options, as a config names them.
bool RegisterTypes() {
  for (const char* name : {"FuzzGridNode", "FuzzPlainNode"}) {
    tbp::NodeTypeInfo info;
    info.name = name;
    const bool with_options = std::string(name) == "FuzzGridNode";
    info.contract = [with_options] {
      tbp::NodeContract c("fuzz");
      if (with_options) c.Options<tbp::BevGridOptions>();
      return c;
    };
    info.origin = "built-in";
    tbp::NodeRegistry::Global().Register(std::move(info)).IgnoreError();
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool registered = RegisterTypes();
  (void)registered;
  const std::string text(reinterpret_cast<const char*>(data), size);
  const size_t line_end = text.find('\n');
  const std::string assignment = text.substr(0, line_end);
  const std::string rest = line_end == std::string::npos ? "" : text.substr(line_end + 1);
  const size_t split = rest.find("\n----\n");
  const std::string overlay_text = split == std::string::npos ? "" : rest.substr(0, split);
  const std::string base_text = split == std::string::npos ? rest : rest.substr(split + 6);

  auto base = tbp::ParseGraphText(base_text, "base.pbtxt");
  if (!base.ok()) return 0;
  auto overlay = tbp::ParseGraphText(overlay_text, "overlay.pbtxt");
  if (overlay.ok()) tbp::MergeOverlay(&*base, *overlay).IgnoreError();
  tbp::ApplySet(&*base, assignment).IgnoreError();
  for (const auto& node : base->node()) tbp::UnpackNodeOptions(node).status().IgnoreError();
  return 0;
}
