// What a plugin shared library implements, and the registrar it registers through.
//
//   // plugins/temporal_gru/plugin.cc
//   TBP_PLUGIN_ENTRY(registrar) {
//     registrar.AddImplementation({"TemporalModel", "GruTemporalModel", "FIERY's GRU",
//                                  &GruOptions::default_instance(),
//                                  [] { return std::make_unique<GruTemporalModel>(); }});
//   }
//
// The macro defines the two extern "C" symbols the loader looks up:
//   int  tbp_plugin_abi_version()   -> TBP_PLUGIN_ABI_VERSION the plugin was built with
//   void tbp_plugin_register(tbp::PluginRegistrar*)
// The loader checks the ABI version before calling register, so a plugin built against
// another version of core/ is refused with a message instead of crashing.
#pragma once

#include <string>
#include <vector>

#include "core/registry.h"
#include "core/status.h"
#include "tbp_build_config.h"

namespace tbp {

inline constexpr int kPluginAbiVersion = TBP_PLUGIN_ABI_VERSION;

// Handed to a plugin's entry point; registrations carry the plugin's path as origin and
// the first failure is reported by the loader with the library's name.
class PluginRegistrar {
 public:
  explicit PluginRegistrar(std::string origin) : origin_(std::move(origin)) {}

  void AddNode(NodeTypeInfo info);
  void AddImplementation(ImplementationInfo info);
  // A registration the plugin made in a registry of a library above core/ (a node's model
  // part, model/model_part.h): listed as `what` when `registered` is OK, else kept as the
  // plugin's failure like the two above.
  void Record(std::string what, Status registered);

  const std::vector<std::string>& registered() const { return registered_; }
  const Status& status() const { return status_; }

 private:
  std::string origin_;
  std::vector<std::string> registered_;
  Status status_;
};

}  // namespace tbp

#define TBP_PLUGIN_ENTRY(registrar_name)                                                                            \
  static void tbp_plugin_register_impl(::tbp::PluginRegistrar& registrar_name);                                     \
  extern "C" __attribute__((visibility("default"))) int tbp_plugin_abi_version() { return TBP_PLUGIN_ABI_VERSION; } \
  extern "C" __attribute__((visibility("default"))) void tbp_plugin_register(::tbp::PluginRegistrar* registrar) {   \
    tbp_plugin_register_impl(*registrar);                                                                           \
  }                                                                                                                 \
  static void tbp_plugin_register_impl(::tbp::PluginRegistrar& registrar_name)
