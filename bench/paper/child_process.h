// Runs a program as a child process, its output into a log file, and reports what the kernel
// measured of it: wall time and peak resident memory (wait4's rusage).
#pragma once

#include <string>
#include <vector>

#include "core/status.h"

namespace tbp::bench {

struct ChildResult {
  int exit_code = -1;  // -1: killed by a signal
  double wall_s = 0;
  int64_t peak_rss_kb = 0;  // ru_maxrss of the child
};

// Errors: the program cannot be started or the log not written.
StatusOr<ChildResult> RunChild(const std::string& program, const std::vector<std::string>& args,
                               const std::string& log_path);

}  // namespace tbp::bench
