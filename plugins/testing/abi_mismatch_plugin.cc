// A deliberately broken plugin: it reports a plugin ABI the host does not have, as a
// plugin built against another tbp would. The loader must refuse it before calling it.
#include "core/plugin_api.h"

extern "C" __attribute__((visibility("default"))) int tbp_plugin_abi_version() { return TBP_PLUGIN_ABI_VERSION + 100; }

extern "C" __attribute__((visibility("default"))) void tbp_plugin_register(tbp::PluginRegistrar*) {
  // Never reached when the loader works: registering here would corrupt the registry.
  std::abort();
}
