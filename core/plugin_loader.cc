#include "core/plugin_loader.h"

#include <dlfcn.h>

#include <filesystem>
#include <map>
#include <mutex>

#include "core/plugin_api.h"

namespace tbp {
namespace fs = std::filesystem;

void PluginRegistrar::AddNode(NodeTypeInfo info) {
  info.origin = "plugin " + origin_;
  const std::string name = info.name;
  Record("node " + name, NodeRegistry::Global().Register(std::move(info)));
}

void PluginRegistrar::AddImplementation(ImplementationInfo info) {
  info.origin = "plugin " + origin_;
  const std::string label = info.interface + " " + info.name;
  Record(label, ImplementationRegistry::Global().Register(std::move(info)));
}

void PluginRegistrar::Record(std::string what, Status registered) {
  if (registered.ok())
    registered_.push_back(std::move(what));
  else if (status_.ok())
    status_ = std::move(registered);
}

namespace {

std::mutex& LoaderMutex() {
  static std::mutex m;
  return m;
}

std::map<std::string, LoadedPlugin>& Loaded() {
  static auto* loaded = new std::map<std::string, LoadedPlugin>();
  return *loaded;
}

StatusOr<std::string> Resolve(const std::string& path, const std::vector<std::string>& dirs) {
  std::vector<fs::path> candidates;
  const fs::path p(path);
  if (p.is_absolute()) {
    candidates.push_back(p);
  } else {
    for (const auto& d : dirs) candidates.push_back(fs::path(d) / p);
    candidates.push_back(fs::current_path() / p);
  }
  std::string searched;
  for (const auto& c : candidates) {
    std::error_code ec;
    if (fs::is_regular_file(c, ec)) return fs::canonical(c).string();
    searched += (searched.empty() ? "" : ", ") + c.string();
  }
  return NotFoundError(StrCat() << "plugin library '" << path << "' not found (searched: " << searched << ")");
}

}  // namespace

StatusOr<LoadedPlugin> LoadPlugin(const std::string& path, const std::vector<std::string>& search_dirs) {
  TBP_ASSIGN_OR_RETURN(const std::string resolved, Resolve(path, search_dirs));
  std::lock_guard<std::mutex> lock(LoaderMutex());
  if (auto it = Loaded().find(resolved); it != Loaded().end()) return it->second;

  void* handle = dlopen(resolved.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) {
    return FailedPreconditionError(StrCat() << "plugin library '" << resolved << "' cannot be loaded: " << dlerror());
  }
  using AbiFn = int (*)();
  using RegisterFn = void (*)(PluginRegistrar*);
  auto abi = reinterpret_cast<AbiFn>(dlsym(handle, "tbp_plugin_abi_version"));
  auto reg = reinterpret_cast<RegisterFn>(dlsym(handle, "tbp_plugin_register"));
  if (abi == nullptr || reg == nullptr) {
    dlclose(handle);
    return FailedPreconditionError(StrCat()
                                   << "plugin library '" << resolved << "' is not a tbp plugin: missing symbol "
                                   << (abi == nullptr ? "tbp_plugin_abi_version" : "tbp_plugin_register")
                                   << " (define it with TBP_PLUGIN_ENTRY)");
  }
  const int version = abi();
  if (version != kPluginAbiVersion) {
    dlclose(handle);
    return FailedPreconditionError(StrCat() << "plugin library '" << resolved << "' was built for plugin ABI "
                                            << version << ", this tbp has ABI " << kPluginAbiVersion
                                            << ": rebuild the plugin against this tbp");
  }
  PluginRegistrar registrar(resolved);
  reg(&registrar);
  // Keep the library loaded even on failure: some of its factories may be registered.
  if (!registrar.status().ok()) {
    return registrar.status().WithPrefix("plugin library '" + resolved + "'");
  }
  LoadedPlugin loaded{resolved, registrar.registered()};
  Loaded()[resolved] = loaded;
  return loaded;
}

}  // namespace tbp
