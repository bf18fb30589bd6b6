#include "core/blas_threads.h"

#include <dlfcn.h>

#include <cstdlib>

namespace tbp {

namespace {

// Looked up at run time: libblas.so.3 is whichever BLAS the Debian alternatives point at, so
// OpenBLAS's extensions may or may not be there.
template <typename Fn>
Fn LookUp(const char* name) {
  return reinterpret_cast<Fn>(dlsym(RTLD_DEFAULT, name));
}

}  // namespace

bool SetBlasThreads(int threads) {
  auto set = LookUp<void (*)(int)>("openblas_set_num_threads");
  if (set == nullptr || threads < 1) return false;
  set(threads);
  return true;
}

int BlasThreads() {
  auto get = LookUp<int (*)()>("openblas_get_num_threads");
  return get == nullptr ? 0 : get();
}

void ApplyDefaultBlasThreads() {
  if (std::getenv("OPENBLAS_NUM_THREADS") == nullptr) SetBlasThreads(1);
}

}  // namespace tbp
