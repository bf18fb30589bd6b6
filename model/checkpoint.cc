#include "model/checkpoint.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <mutex>
#include <set>

#include "model/model_part.h"

namespace tbp::model {
namespace {

struct CachedFile {
  std::filesystem::file_time_type mtime;
  std::shared_ptr<const NamedTensors> tensors;
};

std::mutex& CacheMutex() {
  static std::mutex m;
  return m;
}
std::map<std::string, CachedFile>& Cache() {
  static std::map<std::string, CachedFile> cache;
  return cache;
}

std::string PartOf(const std::string& key) { return key.substr(0, key.find('.')); }

std::string Listed(const std::vector<std::string>& names) {
  std::string list;
  for (const std::string& n : names) list += (list.empty() ? "" : ", ") + n;
  return list;
}

}  // namespace

Status WriteCheckpoint(const std::string& path, const CheckpointParts& parts) {
  NamedTensors all;
  const std::vector<std::string> known = ModelPartRegistry::Global().PartNames();
  for (const auto& [part, module] : parts) {
    TBP_RET_CHECK(std::find(known.begin(), known.end(), part) != known.end(),
                  "checkpoint part '" << part << "' is not one of " << Listed(known));
    for (auto& [name, tensor] : ModuleStateDict(*module)) all.emplace_back(part + "." + name, tensor);
  }
  const std::string tmp = path + ".tmp";
  TBP_RETURN_IF_ERROR(WriteStateDictFile(tmp, all));
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return InternalError(StrCat() << path << ": cannot rename " << tmp << ": " << ec.message());
  return OkStatus();
}

StatusOr<std::shared_ptr<const NamedTensors>> ReadCheckpoint(const std::string& path) {
  std::error_code ec;
  const auto mtime = std::filesystem::last_write_time(path, ec);
  if (ec) return NotFoundError(StrCat() << path << ": checkpoint not found (" << ec.message() << ")");
  {
    std::lock_guard<std::mutex> lock(CacheMutex());
    auto it = Cache().find(path);
    if (it != Cache().end() && it->second.mtime == mtime) return it->second.tensors;
  }
  StatusOr<NamedTensors> read = ReadStateDictFile(path);
  if (!read.ok()) {
    return Status(read.status().code(), StrCat() << path << ": " << read.status().message());
  }
  auto tensors = std::make_shared<const NamedTensors>(std::move(read).value());
  std::lock_guard<std::mutex> lock(CacheMutex());
  Cache()[path] = CachedFile{mtime, tensors};
  return std::shared_ptr<const NamedTensors>(tensors);
}

Status LoadCheckpointPart(torch::nn::Module& module, const std::string& path, const std::string& part) {
  TBP_ASSIGN_OR_RETURN(std::shared_ptr<const NamedTensors> tensors, ReadCheckpoint(path));
  const std::vector<std::string> known = ModelPartRegistry::Global().PartNames();
  std::set<std::string> strangers;
  for (const auto& [name, tensor] : *tensors) {
    if (std::find(known.begin(), known.end(), PartOf(name)) == known.end()) strangers.insert(name);
  }
  if (!strangers.empty()) {
    return InvalidArgumentError(StrCat() << path << ": tensors outside every model part (" << Listed(known)
                                         << "): " << Listed({strangers.begin(), strangers.end()})
                                         << "; a part a plugin's node owns is known once the graph loads the "
                                         << "plugin (the overlay that adds the node)");
  }
  LoadStateDictOptions options;
  options.prefix = part + ".";
  Status loaded = LoadStateDict(module, *tensors, options);
  if (!loaded.ok()) {
    return Status(loaded.code(), StrCat() << path << ": part '" << part << "': " << loaded.message());
  }
  return OkStatus();
}

}  // namespace tbp::model
