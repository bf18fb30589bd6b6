// How a `tbp` command finds its place in a distributed job: the launcher's environment
// (torchrun) or `--shard I/N`, turned into the Distributed handle and the shard the command
// works on. Commands print through Who() so every line says which rank it came from.
#pragma once

#include <CLI/CLI.hpp>

#include <memory>
#include <string>

#include "core/distributed/distributed.h"
#include "core/shard_outputs.h"

namespace tbp::app {

// The command-line half: --shard and --dist-timeout.
struct RankArgs {
  std::string shard;           // "I/N": this process is shard I of N separate jobs
  double timeout_seconds = 0;  // 0 = TBP_DIST_TIMEOUT_S or its default
};
void AddRankOptions(CLI::App* command, RankArgs* args, bool with_shard);

struct Ranks {
  std::shared_ptr<dist::Distributed> group;  // never null; single-process without a launcher
  ShardId shard;                             // {rank, world} under a launcher, --shard, or {0, 1}
  bool launched() const { return group->distributed(); }
  bool prints() const { return group->is_main(); }  // rank 0 alone logs and shows progress
};

// Reads the environment and connects; with --shard under a launcher it refuses (one or the
// other decides the shard). Errors name the variable or the store.
StatusOr<Ranks> ConnectRanks(const RankArgs& args);

// "tbp run" on one process, "tbp run [rank 1/4]" in a job of several.
std::string Who(const std::string& command, const Ranks& ranks);

}  // namespace tbp::app
