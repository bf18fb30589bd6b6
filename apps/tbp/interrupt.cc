#include "apps/tbp/interrupt.h"

#include <atomic>
#include <csignal>
#include <cstdint>
#include <ctime>

namespace tbp {
namespace {

std::atomic<int> g_signal{0};
std::atomic<int64_t> g_first_ns{0};  // CLOCK_MONOTONIC of the first signal
static_assert(std::atomic<int>::is_always_lock_free && std::atomic<int64_t>::is_always_lock_free,
              "the handler may only touch lock-free atomics");

// A Ctrl-C in a terminal reaches the whole process group, so a torchrun worker gets it twice:
// from the terminal and forwarded by torchrun. A second signal this soon after the first is
// that echo, not a user insisting.
constexpr int64_t kEchoWindowNs = 2'000'000'000;

int64_t MonotonicNs() {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);  // async-signal-safe
  return static_cast<int64_t>(now.tv_sec) * 1'000'000'000 + now.tv_nsec;
}

extern "C" void OnInterrupt(int signo) {
  const int64_t now = MonotonicNs();
  if (g_signal.load() == 0) {
    g_first_ns.store(now);
    g_signal.store(signo);
    return;
  }
  if (now - g_first_ns.load() < kEchoWindowNs) return;
  std::signal(signo, SIG_DFL);  // a later one: stop now
  std::raise(signo);
}

}  // namespace

void InstallInterruptHandlers() {
  struct sigaction action = {};
  action.sa_handler = OnInterrupt;
  // Restarted, not failed with EINTR: reads, writes and the collectives' socket calls go on,
  // and the run stops where it asks InterruptSignal().
  action.sa_flags = SA_RESTART;
  sigemptyset(&action.sa_mask);
  // Within a thread neither handler interrupts the other. Handlers on two threads at once may
  // both see no earlier signal and both act as the first; they store the same kind of state,
  // so the stop is still one orderly stop.
  sigaddset(&action.sa_mask, SIGINT);
  sigaddset(&action.sa_mask, SIGTERM);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

int InterruptSignal() { return g_signal.load(); }

const char* SignalName(int signal) { return signal == SIGTERM ? "SIGTERM" : "SIGINT"; }

const char* InterruptSignalName() { return SignalName(InterruptSignal()); }

}  // namespace tbp
