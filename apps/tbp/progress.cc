#include "apps/tbp/progress.h"

#include <unistd.h>

#include <cstdio>

#include "core/profiler.h"

namespace tbp::app {

Progress::Progress(std::string label, std::string unit)
    : label_(std::move(label)), unit_(std::move(unit)), tty_(isatty(STDERR_FILENO)) {}

void Progress::Start(int64_t expected) {
  std::lock_guard<std::mutex> lock(mutex_);
  expected_ = expected;
  start_ns_ = SteadyNowNs();
}

void Progress::Tick(bool failed) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++done_;
  if (failed) ++failed_;
  const int64_t now = SteadyNowNs();
  if (tty_) {
    if (now - last_print_ns_ > 100'000'000) Print(false);
    return;
  }
  const int64_t decile = expected_ > 0 ? done_ * 10 / expected_ : -1;
  if (decile != last_logged_decile_ || now - last_print_ns_ > 10'000'000'000) {
    last_logged_decile_ = decile;
    Print(false);
  }
}

void Progress::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (printed_done_ != done_ || tty_) Print(true);
}

void Progress::Print(bool final_line) {
  last_print_ns_ = SteadyNowNs();
  printed_done_ = done_;
  const double elapsed = (last_print_ns_ - start_ns_) / 1e9;
  const double rate = elapsed > 0 ? done_ / elapsed : 0;
  char eta[32] = "";
  if (expected_ > 0 && rate > 0 && done_ < expected_) {
    std::snprintf(eta, sizeof(eta), " ETA %.0fs", (expected_ - done_) / rate);
  }
  char bar[24] = "";
  if (expected_ > 0) {
    const int filled = static_cast<int>(20.0 * done_ / expected_);
    for (int k = 0; k < 20; ++k) bar[k] = k < filled ? '#' : '.';
    bar[20] = '\0';
  }
  const std::string total = expected_ >= 0 ? "/" + std::to_string(expected_) : "";
  std::fprintf(stderr, "%s%s [%s] %lld%s %s (%lld failed) %.2f/s%s%s", tty_ ? "\r" : "",
               label_.c_str(), bar, static_cast<long long>(done_), total.c_str(), unit_.c_str(),
               static_cast<long long>(failed_), rate, eta, (tty_ && !final_line) ? "" : "\n");
  std::fflush(stderr);
}

}  // namespace tbp::app
