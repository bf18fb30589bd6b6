// libtbp_demo.so: the demo nodes (stages/demo/demo_registration.h) as a plugin, so that
// `tbp run --graph configs/demo.pbtxt` works from the tree although tbp does not link them.
#include "core/plugin_api.h"
#include "stages/demo/demo_registration.h"

TBP_PLUGIN_ENTRY(registrar) { tbp::stages::RegisterDemoNodes(registrar); }
