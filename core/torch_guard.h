// What every node body runs inside: thread-local LibTorch settings and exception
// conversion (docs/engine.md).
//
// c10::InferenceMode and OpenMP's thread count are per thread, and TBB runs bodies on
// whatever worker is free, so the scope is entered inside each task body, never in main.
#pragma once

#include <functional>
#include <string>

#include "core/status.h"

namespace tbp {

// Sets the calling thread's LibTorch intra-op thread count (no-op when already equal).
void SetIntraOpThreads(int threads);

// Runs `fn` with InferenceMode set as asked and `intra_op_threads` LibTorch threads on this
// thread; anything thrown (c10::Error, cv::Exception, std::exception, other) becomes an
// INTERNAL status whose message starts with `what` (e.g. "node 'bev' Process").
Status RunGuarded(const std::string& what, bool inference_mode, int intra_op_threads,
                  const std::function<Status()>& fn);

}  // namespace tbp
