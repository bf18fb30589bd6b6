#include "apps/tbp/progress.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>

namespace tbp::app {
namespace {

// Torch-free and engine-free: the progress line is compiled into the torch-free `tbp check`
// stand-in too.
int64_t SteadyNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace

std::string FormatDuration(double seconds) {
  const int64_t s = static_cast<int64_t>(std::llround(std::max(0.0, seconds)));
  char out[32];
  if (s < 60) {
    std::snprintf(out, sizeof(out), "%llds", static_cast<long long>(s));
  } else if (s < 3600) {
    std::snprintf(out, sizeof(out), "%lldm%02llds", static_cast<long long>(s / 60), static_cast<long long>(s % 60));
  } else {
    std::snprintf(out, sizeof(out), "%lldh%02lldm", static_cast<long long>(s / 3600),
                  static_cast<long long>(s / 60 % 60));
  }
  return out;
}

std::string FormatRate(int64_t done, int64_t expected, double elapsed, double first, const std::string& unit) {
  // After the first sample: (done - 1) samples in (elapsed - first) seconds. With only one done,
  // its own time is all there is.
  const double seconds_each = done >= 2 && elapsed > first ? (elapsed - first) / (done - 1) : done == 1 ? first : 0;
  if (seconds_each <= 0) return "";
  char rate[48];
  if (seconds_each > 1) {
    // "samples" -> "s/sample"; a unit that is not a plural stays as it is.
    const std::string one = !unit.empty() && unit.back() == 's' ? unit.substr(0, unit.size() - 1) : unit;
    std::snprintf(rate, sizeof(rate), " %.1f s/%s", seconds_each, one.c_str());
  } else {
    std::snprintf(rate, sizeof(rate), " %.2f/s", 1 / seconds_each);
  }
  std::string out = rate;
  if (expected > 0 && done < expected) out += " ETA " + FormatDuration((expected - done) * seconds_each);
  return out;
}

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
  if (done_ == 1) first_done_ns_ = now;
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
  const double first = done_ > 0 ? (first_done_ns_ - start_ns_) / 1e9 : 0;
  const std::string rate = FormatRate(done_, expected_, elapsed, first, unit_);
  char bar[24] = "";
  if (expected_ > 0) {
    const int filled = static_cast<int>(20.0 * done_ / expected_);
    for (int k = 0; k < 20; ++k) bar[k] = k < filled ? '#' : '.';
    bar[20] = '\0';
  }
  const std::string total = expected_ >= 0 ? "/" + std::to_string(expected_) : "";
  std::fprintf(stderr, "%s%s [%s] %lld%s %s (%lld failed)%s%s", tty_ ? "\r" : "", label_.c_str(), bar,
               static_cast<long long>(done_), total.c_str(), unit_.c_str(), static_cast<long long>(failed_),
               rate.c_str(), tty_ ? (final_line ? "\033[K\n" : "\033[K") : "\n");
  std::fflush(stderr);
}

}  // namespace tbp::app
