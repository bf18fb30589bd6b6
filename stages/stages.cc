#include "stages/stages.h"

#include "core/registry.h"

namespace tbp::stages {

int LinkBuiltinStages() {
  int builtin = 0;
  for (const auto& name : NodeRegistry::Global().Names()) {
    if (NodeRegistry::Global().Find(name)->origin == "built-in") ++builtin;
  }
  return builtin;
}

}  // namespace tbp::stages
