#include "apps/tbp/ranks.h"

namespace tbp::app {

void AddRankOptions(CLI::App* command, RankArgs* args, bool with_shard) {
  if (with_shard) {
    command->add_option("--shard", args->shard,
                        "Process shard I of N (whole scenes, balanced by samples): for N separate jobs into one --out; "
                        "under torchrun the rank decides");
  }
  command->add_option(
      "--dist-timeout", args->timeout_seconds,
      "Seconds any collective may wait under torchrun before the run fails (default TBP_DIST_TIMEOUT_S or 300)");
}

StatusOr<Ranks> ConnectRanks(const RankArgs& args) {
  TBP_ASSIGN_OR_RETURN(dist::LaunchEnvironment env, dist::ReadLaunchEnvironment(dist::ProcessEnvironment()));
  TBP_RET_CHECK(args.timeout_seconds >= 0 && args.timeout_seconds <= 1e7,
                "--dist-timeout must be in (0, 1e7] seconds, got " << args.timeout_seconds);
  if (args.timeout_seconds > 0) env.timeout_seconds = args.timeout_seconds;
  Ranks ranks;
  if (!args.shard.empty()) {
    TBP_RET_CHECK(!env.distributed(), "--shard " << args.shard << " under a launcher (" << env.Describe()
                                                 << "): the rank already picks the shard; drop --shard");
    TBP_ASSIGN_OR_RETURN(const dist::ShardSpec spec, dist::ParseShard(args.shard));
    ranks.shard = ShardId{spec.index, spec.count};
  }
  TBP_ASSIGN_OR_RETURN(ranks.group, dist::Distributed::Connect(env));
  if (ranks.launched()) ranks.shard = ShardId{ranks.group->rank(), ranks.group->world_size()};
  return ranks;
}

std::string Who(const std::string& command, const Ranks& ranks) {
  if (!ranks.launched()) return command;
  return StrCat() << command << " [rank " << ranks.group->rank() << "/" << ranks.group->world_size() << "]";
}

}  // namespace tbp::app
