// The one handle every command uses for torch.distributed: c10d's TCPStore and a Gloo
// process group (with NCCL's on a GPU: "Devices" below), built from the launcher's
// environment (launch_environment.h). With no launcher it is the single-process handle, whose
// collectives are the identity, so callers never branch on "distributed or not" for
// correctness, only for who writes files.
//
//   Store      rank 0 hosts the TCPStore on MASTER_ADDR:MASTER_PORT, the others connect;
//              under torchrun (TORCHELASTIC_USE_AGENT_STORE) the agent hosts it and every
//              rank connects, with keys under /worker/attempt_<restart>/.
//   Timeouts   every collective and store wait fails after timeout_seconds with a Status
//              naming the collective, never a hang.
//   Lost peers every rank bumps a heartbeat counter in the store from its own thread (and
//              its own connection). When a collective fails, the counters that stopped
//              moving name the rank that is gone ("rank 1 stopped responding"); a store that
//              cannot be reached names its host.
//   Threads    collectives are called from one thread at a time (the trainer's step, the
//              autograd engine inside it); the heartbeat thread uses its own connection.
//   Devices    host tensors go through Gloo. A rank bound to a GPU (BindDevice) also has
//              NCCL's group on it (core/distributed/nccl_group.h, the CUDA configuration),
//              and a collective on that GPU's tensors goes through NCCL, with the same
//              timeouts and the same named errors; a collective's tensors are either on the
//              host or on the rank's GPU, where they stay.
#pragma once

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/distributed/launch_environment.h"
#include "core/status.h"

namespace c10d {
class Work;
}

namespace tbp::dist {

class Distributed {
 public:
  // One process: rank 0 of 1.
  static std::shared_ptr<Distributed> Single();
  // Connects to the job `env` describes (Single() when env is not distributed). Fails with
  // a Status naming the store address when the rendezvous does not complete in time.
  static StatusOr<std::shared_ptr<Distributed>> Connect(const LaunchEnvironment& env);
  // Connect(ReadLaunchEnvironment(ProcessEnvironment())).
  static StatusOr<std::shared_ptr<Distributed>> FromProcessEnvironment();

  ~Distributed();
  Distributed(const Distributed&) = delete;
  Distributed& operator=(const Distributed&) = delete;

  int rank() const { return env_.rank; }
  int world_size() const { return env_.world_size; }
  bool distributed() const { return env_.world_size > 1; }
  bool is_main() const { return env_.rank == 0; }  // the rank that writes shared files
  const LaunchEnvironment& environment() const { return env_; }

  // The device this rank computes on (core/distributed/rank_device.h chose it): with a GPU and
  // several ranks, NCCL's group forms on it, every rank at once (a collective: each rank calls
  // it at the same point, after a barrier that names a rank that is not there). Nothing else
  // on the CPU or on one process. Errors: a second, different device; NCCL's set-up (named).
  Status BindDevice(c10::Device device);
  c10::Device device() const { return device_; }

  // In-place sum across ranks of same-shaped tensors (float, double or integer), each on the
  // host or on the device BindDevice gave (contiguous). `what` names the collective in errors
  // ("gradient all-reduce").
  Status AllReduceSum(std::vector<at::Tensor>& tensors, const std::string& what);
  Status AllReduceSum(at::Tensor& tensor, const std::string& what);
  // Overwrites every rank's tensors with `root`'s.
  Status Broadcast(std::vector<at::Tensor>& tensors, int root, const std::string& what);
  // Root's bytes on every rank (any size: the length travels first).
  Status BroadcastBytes(std::string* bytes, int root, const std::string& what);
  Status Barrier(const std::string& what);
  // A barrier without a deadline, for ranks whose work takes unequal time (the shards of a
  // batch run): it waits for every rank as long as their heartbeats go on and fails only when
  // one falls silent or aborts. Rank 0 returns last, so the store it hosts outlives the wait.
  Status WaitForEveryRank(const std::string& what);
  // Every rank's `value`, in rank order, exchanged through the store (each call is a new
  // round; `key` names it in errors).
  StatusOr<std::vector<std::string>> AllGather(const std::string& key, const std::string& value);
  // The same for a round that `key` alone names, without the per-call count: ranks that made
  // different numbers of other exchanges (one failed before the trainer's) still meet. The
  // caller keeps the key unique within the job.
  StatusOr<std::vector<std::string>> AllGatherNamed(const std::string& key, const std::string& value);
  // A stop that one rank was asked for (a signal reaching that worker alone), made known to
  // the others: for batch runs whose ranks meet only at the end (a sharded eval), where no
  // collective would carry it. RequestStop records `signal` in the store; PeerStop returns the
  // lowest-numbered other rank that recorded one, with its signal. Both are safe from any
  // thread (they use the heartbeat's connection). PeerStop reads the store at most once per
  // 100 ms and answers from the last read in between, unless `fresh`. A recorded stop stays
  // for the whole job: a command that goes on to another run after a stop must not ask again.
  struct StopRequest {
    int rank = -1;
    int signal = 0;
  };
  void RequestStop(int signal);
  std::optional<StopRequest> PeerStop(bool fresh = false);
  // This rank failed on its own (a bad sample, a full disk): tells the others why, so their
  // next collective reports "rank 1 failed: <message>", and closes the process group so that
  // they stop waiting now. The handle's collectives fail afterwards.
  void Abort(const std::string& message);

 private:
  struct Connection;
  explicit Distributed(LaunchEnvironment env);
  // The Status for a collective that threw: a peer's abort message, else the ranks whose
  // heartbeat stopped, else "every rank is still alive" (a timeout).
  Status Failure(const std::string& what, const std::string& error);
  std::vector<int> SilentRanks(const std::vector<int>& candidates);  // takes kLostAfter
  // Runs one collective per tensor (`start` begins it on a one-tensor list, through NCCL when
  // `on_device`, else Gloo) and waits for it within the timeout; `op` names it in the
  // precondition errors.
  using StartCollective = std::function<c10::intrusive_ptr<c10d::Work>(std::vector<at::Tensor>& one, bool on_device)>;
  Status EachTensor(std::vector<at::Tensor>& tensors, const std::string& what, const char* op,
                    const StartCollective& start);
  Status CheckCollectiveTensor(const at::Tensor& t, const std::string& what, const char* op) const;
  std::string AbortMessages();  // "" when none
  // AllGather's exchange under the store prefix `base`; `key` names it in errors.
  StatusOr<std::vector<std::string>> GatherUnder(const std::string& base, const std::string& key,
                                                 const std::string& value);

  LaunchEnvironment env_;
  c10::Device device_{c10::DeviceType::CPU};
  bool device_bound_ = false;
  std::unique_ptr<Connection> connection_;  // null for Single()
  int64_t waits_ = 0, gathers_ = 0;         // rounds, the same on every rank
};

// Throws std::runtime_error with the Status message: for code that runs inside LibTorch's
// autograd engine, where a Status cannot be returned (the trainer catches it at the step).
void ThrowIfError(const Status& status);

}  // namespace tbp::dist
