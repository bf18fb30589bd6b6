#include "apps/tbp/training_job.h"

#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>

#include <csignal>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "apps/tbp/commands.h"
#include "apps/tbp/interrupt.h"
#include "apps/tbp/progress.h"
#include "core/run_outputs.h"
#include "train/trainer.h"

namespace tbp::app {
namespace {

namespace fs = std::filesystem;

// "a.b.c=v" -> "a { b { c: v } }" for TextFormat.
std::string NestedText(const std::string& path, const std::string& value) {
  const size_t dot = path.find('.');
  if (dot == std::string::npos) return path + ": " + value;
  return path.substr(0, dot) + " { " + NestedText(path.substr(dot + 1), value) + " }";
}

class SilentErrors : public google::protobuf::io::ErrorCollector {
 public:
  void AddError(int, int, const std::string& message) override { last = message; }
  std::string last;
};

// Strings need no quotes on the command line: a value that does not parse is tried quoted.
bool ParseOverride(const std::string& field, const std::string& value, TrainOptions* patch, std::string* error) {
  for (const std::string& v : {value, "\"" + value + "\""}) {
    SilentErrors errors;
    google::protobuf::TextFormat::Parser parser;
    parser.RecordErrorsTo(&errors);
    patch->Clear();
    if (parser.ParseFromString(NestedText(field, v), patch)) return true;
    if (error->empty()) *error = errors.last;
  }
  return false;
}

std::string Format(double v) {
  std::ostringstream s;
  s.precision(4);
  s << v;
  return s.str();
}

// What the job's steps share.
struct JobContext {
  const std::string& who;
  const TrainingJob& job;
  const Ranks* ranks;
  bool prints;  // this process writes the folder and prints: rank 0, or the only process
};

// out/'s resolved graph and train_options.pbtxt, so the folder says what trained it.
Status WriteJobConfig(const TrainingJob& job) {
  TBP_RETURN_IF_ERROR(WriteResolvedConfig(job.out, job.graph));
  std::string text;
  google::protobuf::TextFormat::PrintToString(job.options, &text);
  return WriteFileAtomically((fs::path(job.out) / "train_options.pbtxt").string(), text);
}

train::TrainSettings TrainSettingsOf(const TrainingJob& job, const Ranks* ranks) {
  train::TrainSettings settings;
  settings.graph = job.graph;
  settings.options = job.options;
  settings.dataroot = job.dataroot;
  settings.version = job.version;
  settings.split = job.split;
  settings.out = job.out;
  settings.resume = job.resume;
  settings.init_checkpoint = job.init_checkpoint;
  if (ranks) settings.distributed = ranks->group;
  return settings;
}

// The graph the epoch-end eval runs: the trained one, on the GPU this rank trained on (under
// torchrun "cuda" is each rank's own, cuda:LOCAL_RANK, not the first one every rank would take).
GraphConfig EvalGraph(const GraphConfig& trained, const train::EpochRecord& r) {
  GraphConfig graph = trained;
  if (!r.device.empty() && r.device != "cpu") graph.mutable_executor()->set_device(r.device);
  return graph;
}

// At each epoch's end: its line, then tbp eval of its checkpoint on the validation split
// (out/val/epoch_<e>/), whose metrics.json and metrics.md are copied to out/.
Status EvaluateEpoch(const JobContext& c, const train::EpochRecord& r) {
  const TrainingJob& job = c.job;
  if (c.prints) {
    std::cout << c.who << ": epoch " << r.epoch + 1 << " done at step " << r.step << ", checkpoint " << r.checkpoint;
    if (r.has_validation) std::cout << ", validation loss " << Format(r.validation.total);
    std::cout << "\n";
  }
  if (!job.evaluate || job.options.val_split().empty()) return OkStatus();
  const fs::path dir = fs::path(job.out) / "val" / ("epoch_" + std::to_string(r.epoch + 1));
  EvalOptions eval;
  eval.print_table = false;
  const int code = ExecuteEval(c.who, EvalGraph(job.graph, r), job.graph_path, dir.string(),
                               {"dataroot=" + job.dataroot, "version=" + job.version,
                                "split=" + job.options.val_split(), "checkpoint=" + r.checkpoint},
                               eval, c.ranks);
  // An interrupted validation wrote no metrics; training stops after this step, saved. (A
  // rank whose eval another rank's signal stopped exits 128 + that signal; the trainer's
  // stop agreement, right after this epoch's end, then stops every rank.)
  if (InterruptSignal() != 0 || code >= 128) return OkStatus();
  if (code != 0) return InternalError(StrCat() << "validation eval of epoch " << r.epoch + 1 << " exited " << code);
  if (!c.prints) return OkStatus();
  std::error_code ec;
  for (const char* name : {"metrics.json", "metrics.md"}) {
    fs::copy_file(dir / name, fs::path(job.out) / name, fs::copy_options::overwrite_existing, ec);
    if (ec) return InternalError(StrCat() << "cannot copy " << (dir / name).string() << ": " << ec.message());
  }
  return OkStatus();
}

// The exit code of a finished training, after its last message.
int ReportOutcome(const JobContext& c, const StatusOr<train::TrainSummary>& summary) {
  if (!summary.ok()) {
    std::cerr << c.who << ": " << c.job.graph_path << ": " << summary.status().message() << "\n";
    // The other ranks learn why at their next collective, instead of at its timeout.
    if (c.ranks && c.ranks->launched()) c.ranks->group->Abort(summary.status().message());
    return summary.status().code() == StatusCode::kInvalidArgument ? 2 : 1;
  }
  if (summary->interrupted) {
    if (c.prints) {
      std::cerr << c.who << ": interrupted by " << InterruptSignalName() << " after step " << summary->steps << ": "
                << summary->checkpoint << " and train_state.pt hold that step; --resume goes on from it\n";
    }
    // Another rank's signal stops this one too (the trainer agrees on the step): SIGINT's code.
    return 128 + (InterruptSignal() != 0 ? InterruptSignal() : SIGINT);
  }
  if (!c.prints) return 0;
  std::cout << c.who << ": " << summary->steps << " steps";
  if (summary->resumed_from > 0) std::cout << " (resumed at step " << summary->resumed_from << ")";
  std::cout << " on " << summary->train_samples << " samples; model " << summary->checkpoint << "; log "
            << (fs::path(c.job.out) / "train_log.jsonl").string() << "\n";
  return 0;
}

}  // namespace

StatusOr<TrainOptions> LoadTrainOptions(const std::string& path, const std::vector<std::string>& sets) {
  TrainOptions options;
  if (!path.empty()) {
    std::ifstream in(path);
    TBP_RET_CHECK(in.good(), "train config " << path << " cannot be read");
    std::stringstream text;
    text << in.rdbuf();
    TBP_RET_CHECK(google::protobuf::TextFormat::ParseFromString(text.str(), &options),
                  "train config " << path << " is not a valid tbp.TrainOptions text (see train/train_options.proto)");
  }
  for (const std::string& set : sets) {
    const size_t eq = set.find('=');
    TBP_RET_CHECK(eq != std::string::npos && eq > 0, "--train-set '" << set << "': expected field=value");
    TrainOptions patch;
    std::string error;
    TBP_RET_CHECK(ParseOverride(set.substr(0, eq), set.substr(eq + 1), &patch, &error),
                  "--train-set '" << set << "': " << error << " (fields: train/train_options.proto)");
    options.MergeFrom(patch);
  }
  return options;
}

int RunTrainingJob(const std::string& who, const TrainingJob& job, const Ranks* ranks) {
  const JobContext c{who, job, ranks, !ranks || ranks->prints()};
  std::error_code ec;
  fs::create_directories(job.out, ec);
  if (c.prints) {
    if (Status s = WriteJobConfig(job); !s.ok()) {
      std::cerr << who << ": " << s.message() << "\n";
      return 2;
    }
  }
  Progress progress(who + " " + fs::path(job.out).filename().string(), "steps");
  bool started = false;
  train::TrainSettings settings = TrainSettingsOf(job, ranks);
  settings.on_start = [&](int64_t start_step, int64_t total_steps) {
    progress.Start(total_steps - start_step);
    started = true;
  };
  settings.on_step = [&](const train::StepRecord&) { progress.Tick(false); };
  InstallInterruptHandlers();
  settings.stop_requested = [] { return InterruptSignal() != 0; };
  settings.on_epoch_end = [&c](const train::EpochRecord& r) { return EvaluateEpoch(c, r); };
  const StatusOr<train::TrainSummary> summary = train::Train(settings);
  if (started) progress.Finish();
  return ReportOutcome(c, summary);
}

}  // namespace tbp::app
