#include "apps/tbp/interrupt.h"

#include <atomic>
#include <csignal>

namespace tbp {
namespace {

std::atomic<int> g_signal{0};
static_assert(std::atomic<int>::is_always_lock_free, "the handler may only touch lock-free atomics");

extern "C" void OnInterrupt(int signo) {
  if (g_signal.exchange(signo) != 0) {  // the second one: stop now
    std::signal(signo, SIG_DFL);
    std::raise(signo);
  }
}

}  // namespace

void InstallInterruptHandlers() {
  struct sigaction action = {};
  action.sa_handler = OnInterrupt;
  // Restarted, not failed with EINTR: reads, writes and the collectives' socket calls go on,
  // and the run stops where it asks InterruptSignal().
  action.sa_flags = SA_RESTART;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

int InterruptSignal() { return g_signal.load(); }

const char* InterruptSignalName() { return InterruptSignal() == SIGTERM ? "SIGTERM" : "SIGINT"; }

}  // namespace tbp
