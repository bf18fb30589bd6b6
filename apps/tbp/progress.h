// Progress of a long run: a bar with rate and ETA on a terminal, plain log lines (every
// 10% or 10 s) elsewhere, so CI logs stay readable.
#pragma once

#include <cstdint>
#include <mutex>
#include <string>

namespace tbp::app {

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
  int64_t start_ns_ = 0, last_print_ns_ = 0, last_logged_decile_ = -1;
  std::mutex mutex_;
};

}  // namespace tbp::app
