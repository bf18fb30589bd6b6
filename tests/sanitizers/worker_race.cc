// A deliberate data race between oneTBB workers: scripts/sanitize.sh thread builds and runs it
// first and requires TSan to report it, so that a clean run of the engine's tests under the
// same options and suppressions means something (a suppression naming libtbb.so used to hide
// every race on a worker thread, this one included).
#include <oneapi/tbb/parallel_for.h>

#include <cstdio>

int unguarded_counter = 0;

int main() {
  tbb::parallel_for(0, 10000, [](int) { ++unguarded_counter; });
  std::printf("%d\n", unguarded_counter);
  return 0;
}
