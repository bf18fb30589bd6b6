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
  auto parallel = LookUp<int (*)()>("openblas_get_parallel");  // 0 sequential, 1 pthreads, 2 OpenMP
  constexpr int kOpenMpBuild = 2;
  if (set == nullptr || threads < 1 || (parallel != nullptr && parallel() == kOpenMpBuild)) return false;
  set(threads);
  return true;
}

int BlasThreads() {
  auto get = LookUp<int (*)()>("openblas_get_num_threads");
  return get == nullptr ? 0 : get();
}

void ApplyDefaultBlasThreads() {
  if (std::getenv("OPENBLAS_NUM_THREADS") == nullptr && std::getenv("GOTO_NUM_THREADS") == nullptr) SetBlasThreads(1);
}

}  // namespace tbp
