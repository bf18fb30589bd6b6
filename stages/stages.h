// The host links every stage in libtbp_stages; this function is what it calls so the
// linker keeps the library (and its registrations) even with --as-needed.
#pragma once

namespace tbp::stages {

// Returns the number of built-in node types registered by this library.
int LinkBuiltinStages();

}  // namespace tbp::stages
