#include "model/model_part.h"

#include <google/protobuf/message.h>

#include <algorithm>
#include <iostream>
#include <mutex>

#include "core/device.h"
#include "model/checkpoint.h"

namespace tbp::model {
namespace {

// FNV-1a: a stable hash (std::hash may differ between builds), so seeds are reproducible.
uint64_t StableHash(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

std::mutex& SeedMutex() {
  static std::mutex m;
  return m;
}

}  // namespace

ModelPartRegistry& ModelPartRegistry::Global() {
  static ModelPartRegistry registry;
  return registry;
}

Status ModelPartRegistry::Register(ModelPartInfo info) {
  TBP_RET_CHECK(!info.part.empty() && info.part.find('.') == std::string::npos,
                "node type " << info.node_type << ": model part name '" << info.part
                             << "' must be non-empty and hold no '.' (it prefixes the part's tensor names)");
  TBP_RET_CHECK(info.build != nullptr,
                "node type " << info.node_type << ": model part '" << info.part << "' has no builder");
  std::lock_guard<std::mutex> lock(mutex_);
  for (const ModelPartInfo& p : parts_) {
    TBP_RET_CHECK(p.node_type != info.node_type, "node type " << info.node_type << " already owns model part '"
                                                              << p.part << "'; it cannot also own '" << info.part
                                                              << "'");
  }
  parts_.push_back(std::move(info));
  return OkStatus();
}

bool ModelPartRegistry::RegisterAtStartup(ModelPartInfo info) {
  const Status s = Register(std::move(info));
  if (!s.ok()) std::cerr << "tbp: " << s.message() << "\n";
  return s.ok();
}

const ModelPartInfo* ModelPartRegistry::Find(const std::string& node_type) const {
  std::lock_guard<std::mutex> lock(mutex_);
  for (const ModelPartInfo& p : parts_) {
    if (p.node_type == node_type) return &p;
  }
  return nullptr;
}

std::vector<std::string> ModelPartRegistry::PartNames() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::string> names;
  for (const ModelPartInfo& p : parts_) names.push_back(p.part);
  std::sort(names.begin(), names.end());
  names.erase(std::unique(names.begin(), names.end()), names.end());
  return names;
}

Status RunSeeded(const std::string& part, int64_t seed, const std::function<Status()>& build) {
  // The generator is process-wide: hold it for the whole build so two nodes opening at once
  // cannot interleave their draws.
  std::lock_guard<std::mutex> lock(SeedMutex());
  torch::manual_seed(static_cast<uint64_t>(seed) ^ StableHash(part));
  return build();
}

StatusOr<ModulePtr> BuildSeededPart(const ModelPartInfo& info, const google::protobuf::Message& options, int64_t seed) {
  ModulePtr module;
  TBP_RETURN_IF_ERROR(RunSeeded(info.part, seed, [&]() -> Status {
    TBP_ASSIGN_OR_RETURN(module, info.build(options));
    return OkStatus();
  }));
  TBP_RET_CHECK(module != nullptr, "model part '" << info.part << "' of " << info.node_type << " built no module");
  return module;
}

Status LoadPartOrKeepSeeded(const OpenContext& ctx, torch::nn::Module& module, const std::string& part, int64_t seed) {
  const std::string checkpoint = ctx.params().Get("checkpoint");
  if (checkpoint.empty()) {
    std::cerr << "tbp: node '" << ctx.node_name() << "': no --checkpoint, " << part << " weights are seeded (seed "
              << seed << ")\n";
  } else {
    Status loaded = LoadCheckpointPart(module, checkpoint, part);
    if (!loaded.ok()) {
      return Status(loaded.code(), StrCat() << "node '" << ctx.node_name() << "': " << loaded.message());
    }
  }
  module.eval();
  // Loaded on the host, then moved: a checkpoint holds host tensors whichever device wrote it.
  if (const c10::Device device = RunDevice(ctx.params()); !device.is_cpu()) module.to(device);
  return OkStatus();
}

StatusOr<ModulePtr> PrepareModelPart(const OpenContext& ctx, const std::string& node_type,
                                     const google::protobuf::Message& options, int64_t seed) {
  const ModelPartInfo* info = ModelPartRegistry::Global().Find(node_type);
  TBP_RET_CHECK(info != nullptr, "node type " << node_type << " registered no model part");
  TBP_ASSIGN_OR_RETURN(ModulePtr module, BuildSeededPart(*info, options, seed));
  TBP_RETURN_IF_ERROR(LoadPartOrKeepSeeded(ctx, *module, info->part, seed));
  return module;
}

}  // namespace tbp::model
