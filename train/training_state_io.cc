// Writing and reading the trainer's checkpoint.pt and train_state.pt (train/training_state_io.h).
#include "train/training_state_io.h"

#include <c10/util/Exception.h>

#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <utility>

#include "model/checkpoint.h"
#include "train/host_archive.h"

namespace tbp::train {
namespace {

namespace fs = std::filesystem;

Status WriteAtomically(const std::string& path, const std::function<void(const std::string&)>& write) {
  const std::string tmp = path + ".tmp";
  try {
    write(tmp);
  } catch (const std::exception& e) {
    return InternalError(StrCat() << "cannot write " << path << ": " << e.what());
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) return InternalError(StrCat() << "cannot rename " << tmp << " to " << path << ": " << ec.message());
  return OkStatus();
}

void WriteStateArchive(const std::string& tmp, const TrainingState& state, const RunShape& shape, int64_t step) {
  torch::serialize::OutputArchive archive;
  // Host tensors whichever device trained (train/host_archive.h): the file resumes anywhere.
  for (const auto& [part, module] : state.model->Parts()) {
    torch::serialize::OutputArchive sub;
    SaveModuleOnHost(*module, sub);
    archive.write("model." + part, sub);
  }
  torch::serialize::OutputArchive weights, optimizer;
  SaveModuleOnHost(**state.weighting, weights);
  SaveOptimizerOnHost(*state.optimizer, optimizer);
  archive.write("loss_weighting", weights);
  archive.write("optimizer", optimizer);
  archive.write("step", torch::tensor(step, torch::kLong));
  archive.write("batch_size", torch::tensor(shape.global_batch, torch::kLong));  // the global batch
  archive.write("seed", torch::tensor(shape.seed, torch::kLong));
  archive.write("samples", torch::tensor(shape.samples, torch::kLong));
  archive.save_to(tmp);
}

// On rank 0: '+' and the file's bytes, or '-' and why it cannot be read.
std::string ReadStateFile(const std::string& path, const fs::path& out) {
  if (!fs::exists(path)) {
    return StrCat() << "-"
                    << "--resume: " << path << " does not exist (no earlier run in " << out.string() << ")";
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return StrCat() << "-"
                    << "--resume: cannot read " << path;
  }
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return "+" + bytes.str();
}

int64_t ReadInt(torch::serialize::InputArchive& archive, const char* key) {
  torch::Tensor t;
  archive.read(key, t);
  return t.item<int64_t>();
}

Status CheckShape(torch::serialize::InputArchive& archive, const std::string& path, const RunShape& shape) {
  for (auto [key, expected] : {std::pair{"batch_size", shape.global_batch}, std::pair{"seed", shape.seed},
                               std::pair{"samples", shape.samples}}) {
    const int64_t saved = ReadInt(archive, key);
    const std::string what = std::string(key) == "batch_size" ? "global batch (batch_size x ranks)" : key;
    TBP_RET_CHECK(saved == expected, "--resume: " << path << " was written with " << what << " " << saved
                                                  << ", this run has " << expected
                                                  << "; a resumed run must use the same options");
  }
  return OkStatus();
}

void LoadState(torch::serialize::InputArchive& archive, const TrainingState& state) {
  for (const auto& [part, module] : state.model->Parts()) {
    torch::serialize::InputArchive sub;
    archive.read("model." + part, sub);
    const_cast<torch::nn::Module*>(module)->load(sub);
  }
  torch::serialize::InputArchive weights, optimizer;
  archive.read("loss_weighting", weights);
  (*state.weighting)->load(weights);
  archive.read("optimizer", optimizer);
  state.optimizer->load(optimizer);
}

}  // namespace

Status SaveTrainingState(const fs::path& out, const TrainingState& state, const RunShape& shape, int64_t step) {
  TBP_RETURN_IF_ERROR(model::WriteCheckpoint((out / "checkpoint.pt").string(), state.model->Parts()));
  return WriteAtomically((out / "train_state.pt").string(),
                         [&](const std::string& tmp) { WriteStateArchive(tmp, state, shape, step); });
}

StatusOr<int64_t> ResumeTrainingState(dist::Distributed& ranks, const fs::path& out, const TrainingState& state,
                                      const RunShape& shape) {
  const std::string path = (out / "train_state.pt").string();
  std::string bytes;
  if (ranks.is_main()) bytes = ReadStateFile(path, out);
  TBP_RETURN_IF_ERROR(ranks.BroadcastBytes(&bytes, 0, "broadcast of rank 0's train_state.pt"));
  TBP_RET_CHECK(!bytes.empty() && bytes[0] == '+',
                (bytes.empty() ? std::string("--resume: rank 0 sent no state") : bytes.substr(1)));
  try {
    torch::serialize::InputArchive archive;
    // Onto the model's device, where the loss weighting and so the optimiser's state live too.
    LoadArchiveOnto(archive, bytes.data() + 1, bytes.size() - 1, state.model->device());
    TBP_RETURN_IF_ERROR(CheckShape(archive, path, shape));
    LoadState(archive, state);
    return ReadInt(archive, "step");
  } catch (const c10::Error& e) {
    return DataLossError(StrCat() << "--resume: cannot read " << path << ": " << e.what_without_backtrace());
  }
}

}  // namespace tbp::train
