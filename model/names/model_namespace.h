// tbp::model: the model's LibTorch modules, model/ except kernels/ (tbp::kernels) and layers/
// (tbp::layers). Every header in tbp::model includes this one (a folder of its own, so that
// model/'s subfolders include it without a folder cycle).
//
// Until plugin ABI 4 these names were in tbp::stages, beside the nodes that wrap them, and the
// first SDK's plugins spell them so (tbp::stages::RegisterTemporalModel, stages::ModulePtr).
// That spelling still works for one release through the using-directive below; the tree itself
// writes model::. It goes in the release after.
#pragma once

namespace tbp::model {}

// The tree builds with TBP_WITHOUT_OLD_STAGES_NAMES (the top CMakeLists.txt), so nothing in it
// leans on the old spelling; a plugin built against the installed package gets it.
#ifndef TBP_WITHOUT_OLD_STAGES_NAMES
namespace tbp::stages {
using namespace ::tbp::model;  // NOLINT(google-build-using-namespace): the old spelling, for one release
}  // namespace tbp::stages
#endif
