#include "core/registry.h"

#include <google/protobuf/any.pb.h>

namespace tbp {

NodeRegistry& NodeRegistry::Global() {
  static NodeRegistry* registry = new NodeRegistry();  // never destroyed: plugins outlive main
  return *registry;
}

Status NodeRegistry::Register(NodeTypeInfo info) {
  if (info.name.empty()) return InvalidArgumentError("node type registered with an empty name");
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = types_.find(info.name);
  if (it != types_.end()) {
    return AlreadyExistsError(StrCat() << "node type '" << info.name << "' is registered twice (" << it->second->origin
                                       << " and " << info.origin << ")");
  }
  const std::string name = info.name;
  types_[name] = std::make_unique<NodeTypeInfo>(std::move(info));
  return OkStatus();
}

bool NodeRegistry::RegisterAtStartup(NodeTypeInfo info) {
  Status status = Register(std::move(info));
  if (!status.ok()) {
    std::lock_guard<std::mutex> lock(mutex_);
    startup_errors_.push_back(status.message());
  }
  return status.ok();
}

Status NodeRegistry::StartupStatus() const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (startup_errors_.empty()) return OkStatus();
  std::string all;
  for (const auto& e : startup_errors_) all += (all.empty() ? "" : "; ") + e;
  return AlreadyExistsError(all);
}

const NodeTypeInfo* NodeRegistry::Find(const std::string& name) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = types_.find(name);
  return it == types_.end() ? nullptr : it->second.get();
}

std::vector<std::string> NodeRegistry::Names() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::string> names;
  for (const auto& [name, info] : types_) names.push_back(name);
  return names;
}

ImplementationRegistry& ImplementationRegistry::Global() {
  static ImplementationRegistry* registry = new ImplementationRegistry();
  return *registry;
}

Status ImplementationRegistry::Register(ImplementationInfo info) {
  if (info.interface.empty() || info.name.empty()) {
    return InvalidArgumentError("implementation registered without an interface or a name");
  }
  std::lock_guard<std::mutex> lock(mutex_);
  auto key = std::make_pair(info.interface, info.name);
  auto it = impls_.find(key);
  if (it != impls_.end()) {
    return AlreadyExistsError(StrCat() << info.interface << " implementation '" << info.name
                                       << "' is registered twice (" << it->second->origin << " and " << info.origin
                                       << ")");
  }
  impls_[key] = std::make_unique<ImplementationInfo>(std::move(info));
  return OkStatus();
}

const ImplementationInfo* ImplementationRegistry::Find(const std::string& interface, const std::string& name) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = impls_.find({interface, name});
  return it == impls_.end() ? nullptr : it->second.get();
}

StatusOr<const ImplementationInfo*> ImplementationRegistry::Lookup(const std::string& interface,
                                                                   const std::string& name) const {
  if (const ImplementationInfo* info = Find(interface, name)) return info;
  std::string known;
  for (const ImplementationInfo* info : List(interface)) {
    known += (known.empty() ? "" : ", ") + info->name;
  }
  return NotFoundError(StrCat() << "no " << interface << " implementation named '" << name
                                << "' is registered (registered: " << (known.empty() ? "none" : known)
                                << "); is its plugin listed in the graph's `plugin` entries?");
}

std::vector<const ImplementationInfo*> ImplementationRegistry::List(const std::string& interface) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<const ImplementationInfo*> out;
  for (const auto& [key, info] : impls_) {
    if (interface.empty() || key.first == interface) out.push_back(info.get());
  }
  return out;
}

StatusOr<std::unique_ptr<Implementation>> CreateImplementation(const std::string& interface, const std::string& name,
                                                               const google::protobuf::Any* options) {
  TBP_ASSIGN_OR_RETURN(const ImplementationInfo* info, ImplementationRegistry::Global().Lookup(interface, name));
  std::unique_ptr<google::protobuf::Message> typed;
  if (info->options_prototype != nullptr) typed.reset(info->options_prototype->New());
  if (options != nullptr && !options->type_url().empty()) {
    const std::string& url = options->type_url();
    const std::string got = url.substr(url.rfind('/') + 1);
    if (!typed) {
      return InvalidArgumentError(StrCat()
                                  << interface << " implementation '" << name << "' takes no options, got " << got);
    }
    const std::string expected = typed->GetDescriptor()->full_name();
    if (got != expected) {
      return InvalidArgumentError(StrCat() << interface << " implementation '" << name << "' takes options " << expected
                                           << ", got " << got);
    }
    if (!options->UnpackTo(typed.get())) {
      return InvalidArgumentError(StrCat() << interface << " implementation '" << name << "': options " << expected
                                           << " do not parse");
    }
  }
  std::unique_ptr<Implementation> impl = info->factory();
  if (typed) {
    TBP_RETURN_IF_ERROR(
        impl->Configure(*typed).WithPrefix(StrCat() << interface << " implementation '" << name << "'"));
  }
  return impl;
}

}  // namespace tbp
