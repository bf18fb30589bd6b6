// One rank of a test job for tests/distributed/collectives_test.cc: connects through the
// launcher variables the test sets (RANK, WORLD_SIZE, MASTER_ADDR, MASTER_PORT,
// TBP_DIST_TIMEOUT_S), runs one scenario and writes what it saw to OUT for the test to check.
//   collectives  all-reduce, broadcast, bytes broadcast, all-gather, barrier (text lines)
//   sync_bn      SyncableBatchNorm2d/3d forward and backward on this rank's half of a seeded
//                batch (a torch archive)
//   lose_peer    rank 1 kills itself after connecting; rank 0's all-reduce must fail
//   stall_peer   rank 1 sleeps past the timeout; rank 0's all-reduce must time out
//   abort_peer   rank 1 aborts with a message; rank 0's all-reduce must report it
//   uneven_wait  rank 1 reaches WaitForEveryRank 2x the timeout late; both must pass it
//   lost_in_wait rank 1 dies before WaitForEveryRank; rank 0's wait must name it
//   peer_stop    rank 1 requests a stop (SIGTERM); rank 0 sees it by polling PeerStop, and
//                neither sees its own request as a peer's
// Usage: tbp_collective_worker SCENARIO OUT
#include <torch/torch.h>

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <iostream>
#include <optional>
#include <thread>

#include "core/distributed/distributed.h"
#include "core/distributed/sync_batch_norm.h"

namespace {

using tbp::dist::Distributed;

int Collectives(Distributed& d, std::ofstream& out) {
  at::Tensor sum = at::full({3}, d.rank() + 1.0, at::kFloat);
  if (!d.AllReduceSum(sum, "test all-reduce").ok()) return 1;
  out << "sum " << sum[0].item<float>() << " " << sum[2].item<float>() << "\n";
  std::vector<at::Tensor> from_one{at::full({2}, 10.0 * (d.rank() + 1), at::kDouble)};
  if (!d.Broadcast(from_one, 1, "test broadcast").ok()) return 1;
  out << "broadcast " << from_one[0][1].item<double>() << "\n";
  std::string bytes = d.rank() == 0 ? std::string("hello\0world", 11) : "";
  if (!d.BroadcastBytes(&bytes, 0, "test bytes").ok()) return 1;
  out << "bytes " << bytes.size() << " " << (bytes == std::string("hello\0world", 11)) << "\n";
  auto all = d.AllGather("names", "rank-" + std::to_string(d.rank()));
  if (!all.ok()) return 1;
  out << "gather";
  for (const std::string& s : *all) out << " " << s;
  out << "\n";
  if (!d.Barrier("test barrier").ok()) return 1;
  out << "barrier ok\n";
  return 0;
}

// Rank 0 makes a counted AllGather that rank 1 never joins (it times out), so the ranks'
// counts of rounds differ; after an undeadlined wait, a named round still meets.
int NamedGather(Distributed& d, std::ofstream& out) {
  if (d.rank() == 0) out << "lost round " << (d.AllGather("rank 0 alone", "x").ok() ? "met" : "failed") << "\n";
  if (!d.WaitForEveryRank("test wait").ok()) return 1;
  auto named = d.AllGatherNamed("named round", "n" + std::to_string(d.rank()));
  if (!named.ok()) return 1;
  out << "named";
  for (const std::string& s : *named) out << " " << s;
  out << "\n";
  return 0;
}

// Rank r's half of a seeded batch through one syncable batch norm; returns its outputs.
template <typename Norm>
void SyncBn(Distributed& d, Norm bn, std::vector<int64_t> shape, const std::string& prefix,
            torch::serialize::OutputArchive& archive) {
  torch::manual_seed(7);
  const torch::Tensor x = torch::randn(shape) * 2 + 0.5, dy = torch::randn(shape);
  const int64_t half = shape[0] / 2;
  torch::Tensor mine = x.slice(0, d.rank() * half, (d.rank() + 1) * half).clone().requires_grad_(true);
  {
    torch::NoGradGuard no_grad;
    bn->weight.copy_(1 + 0.1 * torch::arange(shape[1]));
    bn->bias.copy_(0.05 * torch::arange(shape[1]));
  }
  bn->train();
  tbp::dist::BatchNormSyncScope scope(std::shared_ptr<Distributed>(&d, [](Distributed*) {}));
  const torch::Tensor y = bn(mine);
  (y * dy.slice(0, d.rank() * half, (d.rank() + 1) * half)).sum().backward();
  archive.write(prefix + "y", y.detach());
  archive.write(prefix + "dx", mine.grad());
  archive.write(prefix + "dw", bn->weight.grad());
  archive.write(prefix + "db", bn->bias.grad());
  archive.write(prefix + "running_mean", bn->running_mean);
  archive.write(prefix + "running_var", bn->running_var);
}

// One all-reduce, its duration and outcome written to `out`; 3 when it failed.
int TimedAllReduce(Distributed& d, std::ofstream& out) {
  at::Tensor t = at::ones({4});
  const auto start = std::chrono::steady_clock::now();
  const tbp::Status s = d.AllReduceSum(t, "test all-reduce");
  out << "seconds " << std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() << "\n";
  out << "status " << (s.ok() ? "ok" : s.message()) << "\n";
  return s.ok() ? 0 : 3;
}

int LosePeer(Distributed& d, std::ofstream& out) {
  if (d.rank() == 1) {
    out << "killing myself\n";
    out.flush();
    ::kill(::getpid(), SIGKILL);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  return TimedAllReduce(d, out);
}

// Rank 1 gives up on its own and says why; rank 0's next collective must report that.
int AbortPeer(Distributed& d, std::ofstream& out) {
  if (d.rank() == 1) {
    d.Abort("disk full writing /out/x on rank 1");
    return 1;
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  return TimedAllReduce(d, out);
}

// Shards that finish far apart: rank 1 arrives 2x the timeout late, and the wait still holds
// (it has no deadline while heartbeats go on); with `kill` rank 1 dies instead of arriving.
int UnevenWait(Distributed& d, std::ofstream& out, bool kill) {
  if (d.rank() == 1) {
    std::this_thread::sleep_for(std::chrono::milliseconds(kill ? 300 : 4500));
    if (kill) ::kill(::getpid(), SIGKILL);
  }
  const auto start = std::chrono::steady_clock::now();
  const tbp::Status s = d.WaitForEveryRank("test wait");
  out << "seconds " << std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() << "\n";
  out << "status " << (s.ok() ? "ok" : s.message()) << "\n";
  return s.ok() ? 0 : 3;
}

int StallPeer(Distributed& d, std::ofstream& out) {
  if (d.rank() == 1) {
    std::this_thread::sleep_for(std::chrono::seconds(8));
    return 0;
  }
  return TimedAllReduce(d, out);
}

// Rank 0 polls PeerStop (at most 10 s) until rank 1's RequestStop shows; each rank writes
// what PeerStop says (rank 1's own request is not a peer's).
int PeerStop(Distributed& d, std::ofstream& out) {
  if (d.rank() == 0) {
    out << "before " << (d.PeerStop() ? "stop" : "none") << "\n";
    if (!d.Barrier("test barrier").ok()) return 1;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    std::optional<Distributed::StopRequest> stop;
    while (!(stop = d.PeerStop()) && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    if (stop) out << "stop from rank " << stop->rank << " signal " << stop->signal << "\n";
  } else {
    if (!d.Barrier("test barrier").ok()) return 1;
    d.RequestStop(SIGTERM);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    out << "own " << (d.PeerStop() ? "stop" : "none") << "\n";
  }
  return d.WaitForEveryRank("test wait").ok() ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr
        << "usage: tbp_collective_worker "
           "collectives|named_gather|peer_stop|sync_bn|lose_peer|stall_peer|abort_peer|uneven_wait|lost_in_wait OUT\n";
    return 2;
  }
  const std::string scenario = argv[1];
  auto d = Distributed::FromProcessEnvironment();
  if (!d.ok()) {
    std::cerr << "connect: " << d.status().message() << "\n";
    return 2;
  }
  std::ofstream out(argv[2]);
  if (scenario == "collectives") return Collectives(**d, out);
  if (scenario == "named_gather") return NamedGather(**d, out);
  if (scenario == "peer_stop") return PeerStop(**d, out);
  if (scenario == "lose_peer") {
    const int code = LosePeer(**d, out);
    out.close();
    std::_Exit(code);  // the peer is gone: leave without the process group's teardown
  }
  if (scenario == "abort_peer" || scenario == "uneven_wait" || scenario == "lost_in_wait") {
    const int code = scenario == "abort_peer" ? AbortPeer(**d, out) : UnevenWait(**d, out, scenario == "lost_in_wait");
    out.close();
    std::_Exit(code);
  }
  if (scenario == "stall_peer") {
    const int code = StallPeer(**d, out);
    out.close();
    std::_Exit(code);
  }
  if (scenario == "sync_bn") {
    try {
      torch::serialize::OutputArchive archive;
      SyncBn(**d, tbp::dist::SyncableBatchNorm2d(3), {4, 3, 5, 6}, "bn2d.", archive);
      SyncBn(**d, tbp::dist::SyncableBatchNorm3d(2), {2, 2, 3, 4, 5}, "bn3d.", archive);
      out.close();
      archive.save_to(argv[2]);
    } catch (const std::exception& e) {
      std::cerr << "sync_bn: " << e.what() << "\n";
      return 1;
    }
    return (*d)->Barrier("end").ok() ? 0 : 1;
  }
  std::cerr << "unknown scenario " << scenario << "\n";
  return 2;
}
