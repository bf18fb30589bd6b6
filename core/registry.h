// Registries of node types and of swappable implementations (e.g. temporal models).
//
// Built-in stages register at static-initialization time with TBP_REGISTER_NODE; plugins
// register from their entry point (core/plugin_api.h). A duplicate name is an error: at
// static init it is recorded and reported by StartupStatus(), from a plugin it is returned.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/contract.h"
#include "core/status.h"

namespace google::protobuf {
class Any;
class Message;
}  // namespace google::protobuf

namespace tbp {

class Node;

using NodeFactory = std::function<std::unique_ptr<Node>()>;
using ContractFn = std::function<NodeContract()>;

struct NodeTypeInfo {
  std::string name;
  ContractFn contract;
  NodeFactory factory;
  std::string origin;  // "built-in" or "plugin <path>"
};

// Base of everything an ImplementationRegistry holds; the interface that a family of
// implementations shares derives from it (e.g. stages' TemporalModel).
class Implementation {
 public:
  virtual ~Implementation() = default;
  // Receives the implementation's options (its declared type; defaults when the config
  // sets none), once, before use.
  virtual Status Configure(const google::protobuf::Message& options) { return OkStatus(); }
};

struct ImplementationInfo {
  std::string interface;  // e.g. "TemporalModel"
  std::string name;       // e.g. "StptTemporalModel", what configs write in `impl:`
  std::string doc;
  // Type of the implementation's options (configs' `impl_options`); may be null.
  const google::protobuf::Message* options_prototype = nullptr;
  std::function<std::unique_ptr<Implementation>()> factory;
  std::string origin;
};

class NodeRegistry {
 public:
  static NodeRegistry& Global();

  Status Register(NodeTypeInfo info);
  const NodeTypeInfo* Find(const std::string& name) const;
  std::vector<std::string> Names() const;  // sorted

  // Used by TBP_REGISTER_NODE: registers, remembering a failure for StartupStatus().
  bool RegisterAtStartup(NodeTypeInfo info);
  // Errors recorded at static initialization, e.g. two stages with one name.
  Status StartupStatus() const;

 private:
  mutable std::mutex mutex_;
  std::map<std::string, std::unique_ptr<NodeTypeInfo>> types_;
  std::vector<std::string> startup_errors_;
};

class ImplementationRegistry {
 public:
  static ImplementationRegistry& Global();

  Status Register(ImplementationInfo info);
  // Null when absent; see Lookup for an error that lists what exists.
  const ImplementationInfo* Find(const std::string& interface, const std::string& name) const;
  StatusOr<const ImplementationInfo*> Lookup(const std::string& interface, const std::string& name) const;
  std::vector<const ImplementationInfo*> List(const std::string& interface = "") const;

 private:
  mutable std::mutex mutex_;
  std::map<std::pair<std::string, std::string>, std::unique_ptr<ImplementationInfo>> impls_;
};

// Looks up implementation `name` of `interface`, checks that `options` (the config's
// `impl_options`, may be null) has the type the implementation declares, creates it and
// calls Configure. Errors name the interface, the implementation and the options type.
StatusOr<std::unique_ptr<Implementation>> CreateImplementation(const std::string& interface, const std::string& name,
                                                               const google::protobuf::Any* options);

// The same, cast to the interface type T.
template <typename T>
StatusOr<std::unique_ptr<T>> CreateImplementationAs(const std::string& interface, const std::string& name,
                                                    const google::protobuf::Any* options) {
  TBP_ASSIGN_OR_RETURN(std::unique_ptr<Implementation> impl, CreateImplementation(interface, name, options));
  T* typed = dynamic_cast<T*>(impl.get());
  if (typed == nullptr) {
    return InternalError(StrCat() << interface << " implementation '" << name
                                  << "' does not derive from the interface type");
  }
  impl.release();
  return std::unique_ptr<T>(typed);
}

}  // namespace tbp

// Registers node class `Class` under its class name. The class must define
// `static tbp::NodeContract Contract()` and be default-constructible.
#define TBP_REGISTER_NODE(Class)                                                                               \
  static_assert(std::is_same_v<decltype(Class::Contract()), ::tbp::NodeContract>,                              \
                #Class " must define static tbp::NodeContract Contract()");                                    \
  [[maybe_unused]] static const bool tbp_registered_##Class = ::tbp::NodeRegistry::Global().RegisterAtStartup( \
      ::tbp::NodeTypeInfo{#Class, &Class::Contract, [] { return std::make_unique<Class>(); }, "built-in"})
