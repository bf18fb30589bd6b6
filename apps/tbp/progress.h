// Progress of a long run: a bar with rate and ETA on a terminal, plain log lines (every
// 10% or 10 s) elsewhere, so CI logs stay readable.
//
// The rate is counted from the first finished sample on: the first one carries model loading
// and warm-up (tens of seconds at the paper size), which would otherwise inflate the ETA of the
// whole run. Slow runs show seconds per sample instead of a fraction per second, and ETAs
// above a minute read as minutes and hours.
#pragma once

#include <cstdint>
#include <mutex>
#include <string>

namespace tbp::app {

// "45s", "12m05s", "3h07m".
std::string FormatDuration(double seconds);

// Samples per second (or seconds per sample when below one per second) and the ETA, from
// `done` samples finished `elapsed` seconds into a run and the first of them `first` seconds in.
std::string FormatRate(int64_t done, int64_t expected, double elapsed, double first, const std::string& unit);

class Progress {
 public:
  explicit Progress(std::string label, std::string unit = "samples");
  void Start(int64_t expected);  // -1 = unknown
  void Tick(bool failed);
  void Finish();

 private:
  void Print(bool final_line);

  std::string label_, unit_;
  bool tty_;
  int64_t expected_ = -1, done_ = 0, failed_ = 0, printed_done_ = -1;
  int64_t start_ns_ = 0, first_done_ns_ = 0, last_print_ns_ = 0, last_logged_decile_ = -1;
  std::mutex mutex_;
};

}  // namespace tbp::app
