// Loads plugin shared libraries (dlopen) and lets them register their node types and
// implementations. Each library is loaded at most once per process and never unloaded
// (registered factories point into it).
#pragma once

#include <string>
#include <vector>

#include "core/status.h"

namespace tbp {

struct LoadedPlugin {
  std::string path;                     // resolved absolute path
  std::vector<std::string> registered;  // "node X", "TemporalModel Y", "model part z of X"
};

// Resolves `path`: absolute as given; relative against each of `search_dirs` in order,
// then the working directory. Errors name the library: file not found (with the places
// searched), dlopen failure (with dlerror), missing entry symbols, ABI mismatch, or a
// failed registration.
StatusOr<LoadedPlugin> LoadPlugin(const std::string& path, const std::vector<std::string>& search_dirs = {});

}  // namespace tbp
