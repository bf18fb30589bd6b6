// The trainer's logs under out/ (trainer.h "Files"): train_log.jsonl, one object per step,
// val_log.jsonl, one per epoch, and the cut of train_log.jsonl back to the saved step when a
// run resumes. Its own unit so that the logs' field names, which their readers depend on, are
// in one place.
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>

#include "core/status.h"
#include "train/batch_losses.h"

namespace tbp::train {

struct StepRecord;  // train/trainer.h

// out/train_log.jsonl, written line by line as the steps finish.
class StepLog {
 public:
  // Truncates the file, or appends to it on a resumed run.
  Status Open(const std::filesystem::path& out, bool resume);
  // One line, flushed; `distributed` adds the all-reduce time.
  void Append(const StepRecord& r, bool distributed);

 private:
  std::ofstream file_;
};

// Appends epoch `epoch`'s validation losses to out/val_log.jsonl.
void AppendValidationLog(const std::filesystem::path& out, int epoch, int64_t step, const LossValues& validation);

// Drops the lines of out/train_log.jsonl after step `step`: a resumed run replays those steps.
void DropLoggedStepsAfter(const std::filesystem::path& out, int64_t step);

}  // namespace tbp::train
