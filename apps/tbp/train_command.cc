// `tbp train --graph G [--overlay O]... [--set k=v]... [--config TRAIN.pbtxt] [--train-set f=v]...
//  --dataroot D --version V --split S --out DIR [--resume] [--init-checkpoint C] [--no-eval]`:
// trains the model G describes (train/trainer.h) and writes DIR/checkpoint.pt (loads
// into `tbp run/eval --checkpoint`), train_state.pt, train_log.jsonl, val_log.jsonl and, with a
// validation split, DIR/val/epoch_<e>/ (tbp eval's folder) and the latest DIR/metrics.json.
// Exit codes: 0 trained; 1 training failed (message names the sample or step); 2 bad
// command line or config; 130/143 SIGINT/SIGTERM: the step under way finishes, checkpoint.pt
// and train_state.pt are saved at it, and --resume goes on from there.
// Data-parallel under torchrun (`torchrun --no_python --nproc_per_node=K tbp train ...`):
// --config's batch_size is per rank; see train/trainer.h for what the ranks share. On GPUs
// (`--device cuda`, the CUDA configuration) each rank trains on its own, cuda:LOCAL_RANK, and
// the ranks' device collectives go through NCCL: K must not exceed the machine's visible GPUs
// (core/distributed/rank_device.h says why, and what `--device cuda:N` means there).
#include <iostream>

#include "apps/tbp/commands.h"
#include "apps/tbp/graph_flags.h"
#include "apps/tbp/training_job.h"
#include "core/graph_config.h"

namespace tbp::app {
namespace {

struct TrainArgs {
  GraphSources sources;
  std::string config;
  std::vector<std::string> train_sets;
  TrainingJob job;
  bool no_eval = false;
  RankArgs rank_args;
};

int TrainMain(TrainArgs args) {
  auto config = ResolveGraph(WithDefaultPluginDirs(args.sources));
  if (!config.ok()) {
    std::cerr << "tbp train: " << config.status().message() << "\n";
    return 2;
  }
  auto options = LoadTrainOptions(args.config, args.train_sets);
  if (!options.ok()) {
    std::cerr << "tbp train: " << options.status().message() << "\n";
    return 2;
  }
  args.job.graph = *config;
  args.job.graph_path = args.sources.graph_path;
  args.job.options = *options;
  args.job.evaluate = !args.no_eval;
  StatusOr<Ranks> ranks = ConnectRanks(args.rank_args);
  if (!ranks.ok()) {
    std::cerr << "tbp train: " << ranks.status().message() << "\n";
    return 2;
  }
  return RunTrainingJob(Who("tbp train", *ranks), args.job, &*ranks);
}

}  // namespace

void AddTrainCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("train", "Train a TBP-Former graph's model (losses, AdamW, checkpoints, validation)");
  static TrainArgs args;
  GraphFlagTexts texts;
  texts.graph = "TBP-Former graph config (.pbtxt)";
  texts.set = "Override one graph field: node.field=value";
  AddGraphFlags(cmd, &args.sources, texts);
  cmd->add_option("--config", args.config,
                  "Training options (tbp.TrainOptions text, e.g. configs/train/tiny_synthetic.pbtxt)");
  cmd->add_option("--train-set", args.train_sets,
                  "Override one training option: field.sub=value (e.g. optimizer.learning_rate=1e-3)");
  cmd->add_option("--dataroot", args.job.dataroot, "nuScenes root")->required();
  cmd->add_option("--version", args.job.version, "nuScenes version folder")->capture_default_str();
  cmd->add_option("--split", args.job.split, "Training split")->required();
  cmd->add_option("--out", args.job.out, "Output folder")->required();
  cmd->add_flag("--resume", args.job.resume, "Continue the run in --out from its train_state.pt");
  cmd->add_option("--init-checkpoint", args.job.init_checkpoint,
                  "Start from this model checkpoint instead of seeded weights");
  AddRankOptions(cmd, &args.rank_args, /*with_shard=*/false);
  cmd->add_flag("--no-eval", args.no_eval,
                "Skip the metrics (tbp eval) at epoch ends; the validation loss is still computed");
  cmd->callback([exit_code] { *exit_code = TrainMain(args); });
}

}  // namespace tbp::app
