// Worker code that must never let an exception escape: a tbb::parallel_for body, a command's
// per-sample work. An exception that leaves a TBB task ends the process in std::terminate
// (exit 134, no manifest); caught here, it becomes the sample's failure, with its reason.
#pragma once

#include <exception>
#include <string>
#include <utility>

#include "core/status.h"

namespace tbp {

// Runs `fn` (returning Status), turning anything it throws into an Internal error that reads
// "<what>: <exception text>".
template <typename Fn>
Status CatchExceptions(Fn&& fn, const std::string& what) {
  try {
    return std::forward<Fn>(fn)();
  } catch (const std::bad_alloc&) {
    return InternalError(what + ": out of memory");
  } catch (const std::exception& e) {
    return InternalError(what + ": " + e.what());
  } catch (...) {
    return InternalError(what + ": unknown exception");
  }
}

}  // namespace tbp
