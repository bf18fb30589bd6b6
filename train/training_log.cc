// The trainer's train_log.jsonl and val_log.jsonl (train/training_log.h).
#include "train/training_log.h"

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "train/trainer.h"

namespace tbp::train {
namespace {

namespace fs = std::filesystem;

nlohmann::json LossJson(const LossValues& l) {
  return {{"loss", l.total},
          {"segmentation", l.segmentation},
          {"centerness", l.centerness},
          {"offset", l.offset},
          {"flow", l.flow},
          {"hdmap", l.hdmap}};
}

}  // namespace

Status StepLog::Open(const fs::path& out, bool resume) {
  file_.open(out / "train_log.jsonl", resume ? std::ios::app : std::ios::trunc);
  TBP_RET_CHECK(file_.good(), "cannot write " << (out / "train_log.jsonl").string());
  return OkStatus();
}

void StepLog::Append(const StepRecord& r, bool distributed) {
  nlohmann::json j = LossJson(r.loss);
  j["step"] = r.step;
  j["epoch"] = r.epoch;
  j["lr"] = r.learning_rate;
  j["grad_norm"] = r.grad_norm;
  j["step_s"] = r.step_seconds;
  j["data_wait_s"] = r.data_wait_seconds;
  if (distributed) j["allreduce_s"] = r.allreduce_seconds;
  j["samples_per_s"] = r.samples_per_second;
  file_ << j.dump() << "\n";
  file_.flush();
}

void AppendValidationLog(const fs::path& out, int epoch, int64_t step, const LossValues& validation) {
  nlohmann::json j = LossJson(validation);
  j["epoch"] = epoch;
  j["step"] = step;
  j["samples"] = validation.samples;
  std::ofstream(out / "val_log.jsonl", std::ios::app) << j.dump() << "\n";
}

void DropLoggedStepsAfter(const fs::path& out, int64_t step) {
  const fs::path log_path = out / "train_log.jsonl";
  std::vector<std::string> kept;
  if (std::ifstream in(log_path); in) {
    for (std::string line; std::getline(in, line);) {
      if (line.empty()) continue;
      const auto j = nlohmann::json::parse(line, nullptr, false);
      if (!j.is_discarded() && j.value("step", int64_t{0}) <= step) kept.push_back(line);
    }
  }
  std::ofstream rewrite(log_path, std::ios::trunc);
  for (const std::string& line : kept) rewrite << line << "\n";
}

}  // namespace tbp::train
