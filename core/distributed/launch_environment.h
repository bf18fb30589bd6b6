// Where this process sits in a distributed job, read from the environment torchrun (or any
// launcher that follows PyTorch's convention: Slurm wrappers, Kubernetes operators) sets.
// Torch-free, so that a command can decide whether it is distributed before LibTorch's
// collectives are involved.
//
//   RANK, WORLD_SIZE          this process and the job's size; both or neither (single process)
//   LOCAL_RANK, LOCAL_WORLD_SIZE   position on this machine (default RANK / WORLD_SIZE)
//   MASTER_ADDR, MASTER_PORT  the TCPStore every rank meets at (required when WORLD_SIZE > 1)
//   TORCHELASTIC_USE_AGENT_STORE=True   torchrun's agent already hosts the store there: every
//                             rank connects as a client, and keys carry the attempt prefix
//                             /worker/attempt_<TORCHELASTIC_RESTART_COUNT>, as PyTorch's do
//   TBP_DIST_TIMEOUT_S        seconds any collective may wait before it fails (default 300)
#pragma once

#include <functional>
#include <optional>
#include <string>

#include "core/status.h"

namespace tbp::dist {

inline constexpr double kDefaultTimeoutSeconds = 300.0;

struct LaunchEnvironment {
  int rank = 0;
  int world_size = 1;
  int local_rank = 0;
  int local_world_size = 1;
  std::string master_addr;
  int master_port = 0;
  bool agent_hosts_store = false;  // torchrun's agent store: connect as a client
  int restart_count = 0;           // torchrun's attempt number, part of the key prefix
  double timeout_seconds = kDefaultTimeoutSeconds;

  bool distributed() const { return world_size > 1; }
  // "rank 1 of 2 (local 1), store 127.0.0.1:29500"
  std::string Describe() const;
};

// Looks a variable up; std::nullopt when it is not set. Tests pass a map instead of getenv.
using EnvLookup = std::function<std::optional<std::string>(const std::string&)>;
EnvLookup ProcessEnvironment();

// A malformed or inconsistent variable is an error naming it and its value (RANK=2 with
// WORLD_SIZE=2, MASTER_PORT=http, RANK without WORLD_SIZE, ...).
StatusOr<LaunchEnvironment> ReadLaunchEnvironment(const EnvLookup& env);

// `--shard I/N` without a launcher: shard I (0-based) of N.
struct ShardSpec {
  int index = 0;
  int count = 1;
};
StatusOr<ShardSpec> ParseShard(const std::string& text);

}  // namespace tbp::dist
