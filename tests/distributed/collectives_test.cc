// The Distributed handle and synchronised batch norm across real processes: two
// tbp_collective_worker ranks on 127.0.0.1 per case, launched the way torchrun launches
// workers (RANK, WORLD_SIZE, MASTER_ADDR, MASTER_PORT in the environment).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <netinet/in.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "core/distributed/sync_batch_norm.h"

extern char** environ;

namespace {

namespace fs = std::filesystem;

int FreePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
  socklen_t len = sizeof(addr);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  ::close(fd);
  return ntohs(addr.sin_port);
}

struct Job {
  std::vector<int> exit_codes;  // -signal for a rank killed by a signal
  std::vector<std::string> outputs;
  double seconds = 0;
};

// Runs `scenario` on `world` ranks and waits for all of them (at most `limit` seconds).
Job RunRanks(const std::string& scenario, int world, double timeout_seconds = 20, double limit = 60) {
  const fs::path dir = fs::temp_directory_path() / ("tbp_collectives_" + scenario + "_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const int port = FreePort();
  std::vector<pid_t> pids;
  std::vector<std::string> outs;
  const auto start = std::chrono::steady_clock::now();
  for (int rank = 0; rank < world; ++rank) {
    std::vector<std::string> env_strings;
    for (char** e = environ; *e; ++e) env_strings.emplace_back(*e);
    for (const std::string& kv :
         {"RANK=" + std::to_string(rank), "WORLD_SIZE=" + std::to_string(world), std::string("MASTER_ADDR=127.0.0.1"),
          "MASTER_PORT=" + std::to_string(port), "TBP_DIST_TIMEOUT_S=" + std::to_string(timeout_seconds)}) {
      env_strings.push_back(kv);
    }
    std::vector<char*> envp;
    for (std::string& s : env_strings) envp.push_back(s.data());
    envp.push_back(nullptr);
    outs.push_back((dir / ("rank" + std::to_string(rank))).string());
    std::vector<std::string> args = {TBP_COLLECTIVE_WORKER, scenario, outs.back()};
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    EXPECT_EQ(::posix_spawn(&pid, TBP_COLLECTIVE_WORKER, nullptr, nullptr, argv.data(), envp.data()), 0);
    pids.push_back(pid);
  }
  Job job;
  job.exit_codes.assign(world, 999);
  for (int rank = 0; rank < world; ++rank) {
    int status = 0;
    while (::waitpid(pids[rank], &status, WNOHANG) == 0) {
      if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > limit) {
        ADD_FAILURE() << "rank " << rank << " of '" << scenario << "' still runs after " << limit << " s: a hang";
        ::kill(pids[rank], SIGKILL);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    job.exit_codes[rank] = WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
  }
  job.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  for (const std::string& path : outs) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    job.outputs.push_back(text.str());
  }
  return job;
}

TEST(CollectivesTest, SumBroadcastBytesGatherAndBarrierAgreeOnEveryRank) {
  const Job job = RunRanks("collectives", 2);
  ASSERT_EQ(job.exit_codes, (std::vector<int>{0, 0}));
  for (const std::string& out : job.outputs) {
    EXPECT_NE(out.find("sum 3 3\n"), std::string::npos) << out;       // 1 + 2
    EXPECT_NE(out.find("broadcast 20\n"), std::string::npos) << out;  // rank 1's value
    EXPECT_NE(out.find("bytes 11 1\n"), std::string::npos) << out;    // embedded NUL survives
    EXPECT_NE(out.find("gather rank-0 rank-1\n"), std::string::npos) << out;
    EXPECT_NE(out.find("barrier ok\n"), std::string::npos) << out;
  }
}

TEST(CollectivesTest, ANamedGatherMeetsAfterTheRanksCountsOfRoundsDiverged) {
  const Job job = RunRanks("named_gather", 2, /*timeout_seconds=*/2);
  ASSERT_EQ(job.exit_codes, (std::vector<int>{0, 0})) << job.outputs[0] << job.outputs[1];
  EXPECT_NE(job.outputs[0].find("lost round failed\n"), std::string::npos) << job.outputs[0];
  for (const std::string& out : job.outputs) EXPECT_NE(out.find("named n0 n1\n"), std::string::npos) << out;
}

TEST(CollectivesTest, AStopOneRankRequestsReachesTheOthersThroughTheStore) {
  const Job job = RunRanks("peer_stop", 2, /*timeout_seconds=*/20);
  ASSERT_EQ(job.exit_codes, (std::vector<int>{0, 0})) << job.outputs[0] << job.outputs[1];
  EXPECT_EQ(job.outputs[0], "before none\nstop from rank 1 signal " + std::to_string(SIGTERM) + "\n");
  EXPECT_EQ(job.outputs[1], "own none\n");
}

TEST(CollectivesTest, AKilledPeerIsNamedWithinSecondsNotAfterTheTimeout) {
  const Job job = RunRanks("lose_peer", 2, /*timeout_seconds=*/30);
  EXPECT_EQ(job.exit_codes[1], -SIGKILL);
  EXPECT_EQ(job.exit_codes[0], 3) << job.outputs[0];
  EXPECT_NE(job.outputs[0].find("test all-reduce failed on rank 0 of 2: rank 1 stopped responding"), std::string::npos)
      << job.outputs[0];
  EXPECT_LT(job.seconds, 20.0) << "a lost peer must not wait for the 30 s timeout";
}

TEST(CollectivesTest, APeerThatNeverJoinsTheCollectiveTimesOut) {
  const Job job = RunRanks("stall_peer", 2, /*timeout_seconds=*/2);
  EXPECT_EQ(job.exit_codes[0], 3) << job.outputs[0];
  EXPECT_NE(job.outputs[0].find("test all-reduce failed on rank 0 of 2: every rank is still alive"), std::string::npos)
      << job.outputs[0];
  std::istringstream in(job.outputs[0]);
  std::string word;
  double seconds = 0;
  in >> word >> seconds;
  EXPECT_EQ(word, "seconds");
  EXPECT_GE(seconds, 1.9);
  EXPECT_LT(seconds, 7.0) << "the 2 s timeout (plus the liveness probe) bounds the wait";
}

TEST(CollectivesTest, ARankThatAbortsIsNamedWithItsReason) {
  const Job job = RunRanks("abort_peer", 2, /*timeout_seconds=*/30);
  EXPECT_EQ(job.exit_codes[1], 1);
  EXPECT_EQ(job.exit_codes[0], 3) << job.outputs[0];
  EXPECT_NE(
      job.outputs[0].find("test all-reduce failed on rank 0 of 2: rank 1 failed: disk full writing /out/x on rank 1"),
      std::string::npos)
      << job.outputs[0];
  EXPECT_LT(job.seconds, 20.0) << "an abort must not wait for the 30 s timeout";
}

TEST(CollectivesTest, TheEndOfRunWaitOutlastsTheTimeoutWhileRanksAreAlive) {
  const Job job = RunRanks("uneven_wait", 2, /*timeout_seconds=*/2);
  EXPECT_EQ(job.exit_codes, (std::vector<int>{0, 0})) << job.outputs[0];
  EXPECT_NE(job.outputs[0].find("status ok"), std::string::npos) << job.outputs[0];
  std::istringstream in(job.outputs[0]);
  std::string word;
  double seconds = 0;
  in >> word >> seconds;
  EXPECT_GT(seconds, 4.0) << "rank 0 waited for rank 1, longer than the 2 s timeout";
}

TEST(CollectivesTest, TheEndOfRunWaitNamesARankThatDiedBeforeIt) {
  const Job job = RunRanks("lost_in_wait", 2, /*timeout_seconds=*/30);
  EXPECT_EQ(job.exit_codes[1], -SIGKILL);
  EXPECT_EQ(job.exit_codes[0], 3) << job.outputs[0];
  EXPECT_NE(job.outputs[0].find("test wait failed on rank 0 of 2: rank 1 stopped responding"), std::string::npos)
      << job.outputs[0];
  EXPECT_LT(job.seconds, 20.0);
}

// Single-process batch norm over the whole batch: what two ranks with half each must equal.
template <typename Norm>
void ExpectMatchesWholeBatch(Norm bn, std::vector<int64_t> shape, const std::string& prefix,
                             std::vector<torch::serialize::InputArchive>& ranks) {
  torch::manual_seed(7);
  const torch::Tensor x = (torch::randn(shape) * 2 + 0.5).requires_grad_(true), dy = torch::randn(shape);
  {
    torch::NoGradGuard no_grad;
    bn->weight.copy_(1 + 0.1 * torch::arange(shape[1]));
    bn->bias.copy_(0.05 * torch::arange(shape[1]));
  }
  bn->train();
  const torch::Tensor y = bn(x);
  (y * dy).sum().backward();
  auto read = [&](int rank, const std::string& key) {
    torch::Tensor t;
    ranks[rank].read(prefix + key, t);
    return t;
  };
  const double tol = 1e-5;
  EXPECT_TRUE(torch::allclose(torch::cat({read(0, "y"), read(1, "y")}), y, tol, tol)) << prefix << "y";
  EXPECT_TRUE(torch::allclose(torch::cat({read(0, "dx"), read(1, "dx")}), x.grad(), tol, tol)) << prefix << "dx";
  // Each rank holds its share of the weight gradient; the trainer's all-reduce sums them.
  EXPECT_TRUE(torch::allclose(read(0, "dw") + read(1, "dw"), bn->weight.grad(), tol, tol)) << prefix << "dw";
  EXPECT_TRUE(torch::allclose(read(0, "db") + read(1, "db"), bn->bias.grad(), tol, tol)) << prefix << "db";
  for (int rank = 0; rank < 2; ++rank) {
    EXPECT_TRUE(torch::allclose(read(rank, "running_mean"), bn->running_mean, tol, tol)) << prefix << rank;
    EXPECT_TRUE(torch::allclose(read(rank, "running_var"), bn->running_var, tol, tol)) << prefix << rank;
  }
  // The halves alone would normalise differently: the check above is not vacuous.
  const torch::Tensor half_alone = torch::nn::functional::batch_norm(
      x.slice(0, 0, shape[0] / 2).detach(), torch::Tensor(), torch::Tensor(),
      torch::nn::functional::BatchNormFuncOptions().weight(bn->weight.detach()).bias(bn->bias.detach()).training(true));
  EXPECT_FALSE(torch::allclose(half_alone, read(0, "y"), 1e-3, 1e-3)) << prefix;
}

TEST(SyncBatchNormTest, TwoRanksWithHalfTheBatchEqualOneProcessWithAllOfIt) {
  const Job job = RunRanks("sync_bn", 2);
  ASSERT_EQ(job.exit_codes, (std::vector<int>{0, 0}));
  std::vector<torch::serialize::InputArchive> ranks(2);
  for (int rank = 0; rank < 2; ++rank) {
    ranks[rank].load_from(job.outputs[rank].data(), job.outputs[rank].size());
  }
  ExpectMatchesWholeBatch(torch::nn::BatchNorm2d(3), {4, 3, 5, 6}, "bn2d.", ranks);
  ExpectMatchesWholeBatch(torch::nn::BatchNorm3d(2), {2, 2, 3, 4, 5}, "bn3d.", ranks);
}

TEST(SyncBatchNormTest, WithoutAScopeItIsTheStockModule) {
  torch::manual_seed(3);
  const torch::Tensor x = torch::randn({2, 3, 4, 4});
  tbp::dist::SyncableBatchNorm2d synced(3);
  torch::nn::BatchNorm2d stock(3);
  EXPECT_TRUE(torch::equal(synced(x), stock(x)));
  EXPECT_TRUE(torch::equal(synced->running_var, stock->running_var));
  EXPECT_EQ(synced->named_buffers().keys(), stock->named_buffers().keys()) << "checkpoints keep their names";
  EXPECT_EQ(synced->named_parameters().keys(), stock->named_parameters().keys());
  EXPECT_TRUE(torch::equal(synced(x * 2), stock(x * 2))) << "and a second batch (num_batches_tracked, momentum)";
  synced->eval();
  stock->eval();
  EXPECT_TRUE(torch::equal(synced(x), stock(x))) << "eval mode uses the same running statistics";
}

}  // namespace
