// tbp_bench_scaling: what data-parallel training costs on this machine and what it would cost
// on many (tbp bench --only scaling; numbers only, no targets).
//
//   1. Gradient bytes per step of the tiny and the paper model (their trainable parameters,
//      float32): what every step all-reduces.
//   2. Gloo all-reduce of those sizes between 2 ranks on 127.0.0.1, in the trainer's 25 MB
//      buckets: seconds per step and the bus bandwidth (2 (N-1)/N x bytes / time).
//   3. Tiny-graph training at equal global batch 2: 1 process x 2 threads x batch 2 against
//      2 ranks x 1 thread x batch 1 (the ranks launched as torchrun would), samples per second
//      and the all-reduce's share of a step, from the runs' train_log.jsonl.
//   4. The paper model on N machines: steps per second from the compute per step (estimated,
//      or --paper-step-seconds) and a ring all-reduce over a given network
//      (--network-gbps, default 10 and 25 GbE), and where it stops scaling.
// The all-reduce ranks are this program started again with TBP_SCALING_RANK set.
#include <torch/torch.h>

#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/distributed/distributed.h"
#include "core/graph_config.h"
#include "train/trainable_model.h"

extern char** environ;

namespace tbp::bench {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

fs::path OwnDirectory() { return fs::canonical("/proc/self/exe").parent_path(); }

std::string Fixed(double v, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

// A port the kernel just handed out and released: free unless someone races for it.
int FreePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof(addr);
  const bool ok = ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0 &&
                  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) == 0;
  ::close(fd);
  return ok ? ntohs(addr.sin_port) : 29500;
}

// Spawns `argv` with extra environment variables; returns the pid (or -1).
pid_t Spawn(const std::vector<std::string>& argv, const std::vector<std::string>& extra_env, const std::string& log) {
  std::vector<std::string> env;
  for (char** e = environ; *e; ++e) env.emplace_back(*e);
  env.insert(env.end(), extra_env.begin(), extra_env.end());
  std::vector<char*> envp, args;
  for (std::string& s : env) envp.push_back(s.data());
  envp.push_back(nullptr);
  std::vector<std::string> argv_copy = argv;
  for (std::string& a : argv_copy) args.push_back(a.data());
  args.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (!log.empty()) {
    posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
  }
  pid_t pid = -1;
  if (posix_spawn(&pid, argv[0].c_str(), &actions, nullptr, args.data(), envp.data()) != 0) pid = -1;
  posix_spawn_file_actions_destroy(&actions);
  return pid;
}

int Wait(pid_t pid) {
  int status = 0;
  if (pid <= 0 || ::waitpid(pid, &status, 0) < 0) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::vector<std::string> RankEnv(int rank, int world, int port) {
  return {"RANK=" + std::to_string(rank), "WORLD_SIZE=" + std::to_string(world), "LOCAL_RANK=" + std::to_string(rank),
          "MASTER_ADDR=127.0.0.1",        "MASTER_PORT=" + std::to_string(port), "TBP_DIST_TIMEOUT_S=300"};
}

// --- 1. gradient bytes ------------------------------------------------------------------

StatusOr<int64_t> TrainableElements(const fs::path& graph) {
  GraphSources sources;
  sources.graph_path = graph.string();
  sources.plugin_dirs = DefaultPluginDirs();
  TBP_ASSIGN_OR_RETURN(GraphConfig config, ResolveGraph(sources));
  TBP_ASSIGN_OR_RETURN(std::unique_ptr<train::TrainableModel> model, train::TrainableModel::Create(config));
  int64_t n = 0;
  for (const auto& group : {model->BackboneParameters(), model->OtherParameters()}) {
    for (const torch::Tensor& p : group) n += p.requires_grad() ? p.numel() : 0;
  }
  return n;
}

// --- 2. all-reduce ranks ----------------------------------------------------------------

// A rank: all-reduces `elements` floats in 25 MB buckets `repeats` times; rank 0 writes the
// median seconds to `out`.
int AllReduceRank(const std::vector<int64_t>& sizes, const std::string& out) {
  auto group = dist::Distributed::FromProcessEnvironment();
  if (!group.ok()) {
    std::cerr << "rank: " << group.status().message() << "\n";
    return 2;
  }
  std::ofstream file;
  if ((*group)->is_main()) file.open(out);
  constexpr int64_t kBucket = 25 * (1 << 20) / 4;
  for (int64_t elements : sizes) {
    std::vector<at::Tensor> buckets;
    for (int64_t left = elements; left > 0; left -= kBucket) buckets.push_back(at::ones({std::min(left, kBucket)}));
    std::vector<double> seconds;
    for (int repeat = 0; repeat < 6; ++repeat) {
      const auto start = Clock::now();
      for (at::Tensor& b : buckets) {
        if (!(*group)->AllReduceSum(b, "bench all-reduce").ok()) return 1;
      }
      seconds.push_back(std::chrono::duration<double>(Clock::now() - start).count());
    }
    std::sort(seconds.begin() + 1, seconds.end());  // the first is the warm-up
    if (file.is_open()) file << elements << " " << seconds[1 + (seconds.size() - 1) / 2] << "\n";
  }
  return (*group)->Barrier("bench end").ok() ? 0 : 1;
}

StatusOr<std::vector<double>> MeasureAllReduce(const std::vector<int64_t>& sizes, const fs::path& work) {
  const int port = FreePort();
  const std::string out = (work / "allreduce.txt").string();
  std::vector<std::string> argv = {(OwnDirectory() / "tbp_bench_scaling").string(), "--rank-out", out, "--sizes"};
  for (int64_t s : sizes) argv.push_back(std::to_string(s));
  std::vector<pid_t> pids;
  for (int rank = 0; rank < 2; ++rank) {
    std::vector<std::string> env = RankEnv(rank, 2, port);
    env.push_back("TBP_SCALING_RANK=1");
    pids.push_back(Spawn(argv, env, (work / ("allreduce_rank" + std::to_string(rank) + ".log")).string()));
  }
  for (pid_t pid : pids)
    TBP_RET_CHECK(Wait(pid) == 0, "an all-reduce rank failed; see " << work.string() << "/allreduce_rank*.log");
  std::ifstream in(out);
  std::vector<double> seconds;
  int64_t elements = 0;
  double s = 0;
  while (in >> elements >> s) seconds.push_back(s);
  TBP_RET_CHECK(seconds.size() == sizes.size(), "rank 0 wrote " << seconds.size() << " timings to " << out);
  return seconds;
}

// --- 3. tiny training -------------------------------------------------------------------

struct TrainRate {
  double samples_per_s = 0, step_s = 0, allreduce_s = 0;
};

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

StatusOr<TrainRate> ReadRate(const fs::path& log, int skip) {
  std::ifstream in(log);
  TBP_RET_CHECK(in.good(), log.string() << " cannot be read");
  std::vector<double> rate, step, reduce;
  int line_number = 0;
  for (std::string line; std::getline(in, line);) {
    if (++line_number <= skip) continue;
    const auto j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded()) continue;
    rate.push_back(j.value("samples_per_s", 0.0));
    step.push_back(j.value("step_s", 0.0));
    reduce.push_back(j.value("allreduce_s", 0.0));
  }
  TBP_RET_CHECK(!rate.empty(), log.string() << " has no steps after the first " << skip);
  return TrainRate{Median(rate), Median(step), Median(reduce)};
}

struct Args {
  fs::path work = "/tmp/tbp_bench_scaling";
  int steps = 14;
  double paper_step_seconds = 0;  // 0: measure one paper training step
  std::vector<double> network_gbps = {10, 25};
};

// 1. The trainable parameters of the tiny and the paper model, and the MB their float32
// gradients take.
struct GradientSizes {
  int64_t tiny = 0, paper = 0;
  double tiny_mb = 0, paper_mb = 0;
};

// Where the tiny trainings find their program, configs and world, and how long they run.
struct TinyTraining {
  fs::path tbp, source, world;
  int steps = 0;
};

// 1. Counts both models' gradients and prints them; false (after saying why) when a graph fails.
bool CountGradients(const fs::path& source, GradientSizes* sizes) {
  StatusOr<int64_t> tiny = TrainableElements(source / "configs/tbp_former_tiny.pbtxt");
  StatusOr<int64_t> paper = TrainableElements(source / "configs/tbp_former_paper.pbtxt");
  if (!tiny.ok() || !paper.ok()) {
    std::cerr << "tbp_bench_scaling: " << (tiny.ok() ? paper.status() : tiny.status()).message() << "\n";
    return false;
  }
  sizes->tiny = *tiny;
  sizes->paper = *paper;
  sizes->tiny_mb = *tiny * 4.0 / 1e6;
  sizes->paper_mb = *paper * 4.0 / 1e6;
  std::cout << "gradient per step: tiny " << Fixed(*tiny / 1e6, 2) << " M parameters = " << Fixed(sizes->tiny_mb, 1)
            << " MB; paper " << Fixed(*paper / 1e6, 1) << " M parameters = " << Fixed(sizes->paper_mb, 1) << " MB\n";
  return true;
}

// 2. Times the all-reduce of both gradients between 2 local ranks and prints it; false (after
// saying why) when the ranks fail.
bool ReportAllReduce(const GradientSizes& sizes, const fs::path& work) {
  StatusOr<std::vector<double>> reduce = MeasureAllReduce({sizes.tiny, sizes.paper}, work);
  if (!reduce.ok()) {
    std::cerr << "tbp_bench_scaling: " << reduce.status().message() << "\n";
    return false;
  }
  // Bus bandwidth of a ring all-reduce over N ranks: 2 (N-1)/N x bytes per rank per second.
  auto bus_gbps = [](double mb, double s) { return 2.0 * 0.5 * mb * 8 / 1e3 / s; };
  std::cout << "Gloo all-reduce, 2 ranks on 127.0.0.1, 25 MB buckets: tiny " << Fixed((*reduce)[0] * 1e3, 1) << " ms ("
            << Fixed(bus_gbps(sizes.tiny_mb, (*reduce)[0]), 1) << " Gbit/s bus), paper " << Fixed((*reduce)[1] * 1e3, 0)
            << " ms (" << Fixed(bus_gbps(sizes.paper_mb, (*reduce)[1]), 1) << " Gbit/s bus)\n";
  return true;
}

// The `tbp train` command line of one tiny training into `out`.
std::vector<std::string> TrainCommand(const TinyTraining& t, const fs::path& out, int batch, int threads) {
  return {t.tbp.string(),
          "train",
          "--graph",
          (t.source / "configs/tbp_former_tiny.pbtxt").string(),
          "--config",
          (t.source / "configs/train/tiny_synthetic.pbtxt").string(),
          "--dataroot",
          t.world.string(),
          "--version",
          "v1.0-mini",
          "--split",
          "train",
          "--no-eval",
          "--train-set",
          "val_split=",
          "--train-set",
          "max_steps=" + std::to_string(t.steps),
          "--train-set",
          "epochs=10",
          "--train-set",
          "batch_size=" + std::to_string(batch),
          "--train-set",
          "threads=" + std::to_string(threads),
          "--out",
          out.string()};
}

// 3. The tiny world, then its training as 1 process x 2 threads and as 2 ranks x 1 thread;
// false (after saying why) when one of them fails.
bool RunTinyTrainings(const TinyTraining& t, const fs::path& work) {
  if (Wait(Spawn({t.tbp.string(), "generate", "--out", t.world.string(), "--scenes", "4", "--samples-per-scene", "10",
                  "--image-size", "256x144", "--seed", "4"},
                 {}, (work / "generate.log").string())) != 0) {
    std::cerr << "tbp_bench_scaling: tbp generate failed; see " << (work / "generate.log").string() << "\n";
    return false;
  }
  if (Wait(Spawn(TrainCommand(t, work / "one_process", 2, 2), {}, (work / "one_process.log").string())) != 0) {
    std::cerr << "tbp_bench_scaling: the one-process run failed; see " << (work / "one_process.log").string() << "\n";
    return false;
  }
  const int port = FreePort();
  std::vector<pid_t> ranks;
  for (int rank = 0; rank < 2; ++rank) {
    ranks.push_back(Spawn(TrainCommand(t, work / "two_ranks", 1, 1), RankEnv(rank, 2, port),
                          (work / ("two_ranks_rank" + std::to_string(rank) + ".log")).string()));
  }
  bool ranks_ok = true;
  for (pid_t pid : ranks) ranks_ok = Wait(pid) == 0 && ranks_ok;
  if (!ranks_ok) {
    std::cerr << "tbp_bench_scaling: the 2-rank run failed; see " << (work / "two_ranks_rank0.log").string() << "\n";
    return false;
  }
  return true;
}

// 3. Both trainings' rates from their train_log.jsonl, side by side; false (after saying why)
// when a log cannot be read.
bool ReportTrainRates(const Args& args) {
  StatusOr<TrainRate> one = ReadRate(args.work / "one_process/train_log.jsonl", 2);
  StatusOr<TrainRate> two = ReadRate(args.work / "two_ranks/train_log.jsonl", 2);
  if (!one.ok() || !two.ok()) {
    std::cerr << "tbp_bench_scaling: " << (one.ok() ? two.status() : one.status()).message() << "\n";
    return false;
  }
  std::cout << "tiny training, global batch 2, median of steps 3-" << args.steps << ": 1 process x 2 threads "
            << Fixed(one->samples_per_s, 2) << " samples/s (step " << Fixed(one->step_s, 2)
            << " s); 2 ranks x 1 thread " << Fixed(two->samples_per_s, 2) << " samples/s (step "
            << Fixed(two->step_s, 2) << " s, all-reduce " << Fixed(two->allreduce_s * 1e3, 1)
            << " ms = " << Fixed(100 * two->allreduce_s / two->step_s, 1) << "% of it); ratio 2 ranks / 1 process "
            << Fixed(two->samples_per_s / one->samples_per_s, 2) << "x\n";
  return true;
}

// 4. The paper model on N machines: the table of steps and samples per second over each
// network, and where it stops scaling.
void ReportPaperScaling(const Args& args, double paper_mb) {
  double step = args.paper_step_seconds;
  std::string step_source = "given";
  if (step <= 0) {
    // Training runs the modules' autograd paths, not the fused inference kernels: their
    // forward took 75 s per paper sample on this machine (docs/performance.md, before the
    // fused paths), and a backward costs about twice a forward.
    step = 3.0 * 75.0;
    step_source = "estimated: 3 x the 75 s forward of the autograd path per sample; --paper-step-seconds to give one";
  }
  std::cout << "\npaper model, batch 1 per machine, " << Fixed(step, 1) << " s of compute per step (" << step_source
            << "), ring all-reduce of " << Fixed(paper_mb, 0) << " MB, no overlap with backward:\n";
  std::cout << "| machines | network | all-reduce s | steps/s | samples/s | efficiency | epoch of 28130 samples |\n"
            << "| ---: | --- | ---: | ---: | ---: | ---: | ---: |\n";
  for (double gbps : args.network_gbps) {
    for (int n : {1, 2, 4, 8, 16, 32, 64}) {
      const double reduce_s = n == 1 ? 0.0 : 2.0 * (n - 1) / n * paper_mb * 8 / 1e3 / gbps + 2.0 * (n - 1) * 50e-6;
      const double steps_per_s = 1.0 / (step + reduce_s);
      std::cout << "| " << n << " | " << Fixed(gbps, 0) << " Gbit/s | " << Fixed(reduce_s, 2) << " | "
                << Fixed(steps_per_s, 4) << " | " << Fixed(n * steps_per_s, 3) << " | "
                << Fixed(100 * step / (step + reduce_s), 1) << "% | " << Fixed(28130.0 / (n * steps_per_s) / 3600, 1)
                << " h |\n";
    }
  }
  // Where it stops: a ring all-reduce's time tends to 2 x bytes / bandwidth whatever N, so with
  // batch 1 per machine the compute per step bounds the efficiency, not the machine count.
  for (double gbps : args.network_gbps) {
    const double limit = 2.0 * paper_mb * 8 / 1e3 / gbps;
    std::cout << "at " << Fixed(gbps, 0) << " Gbit/s the all-reduce tends to " << Fixed(limit, 2)
              << " s for any N: efficiency stays >= " << Fixed(100 * step / (step + limit), 1)
              << "% at this step time; it would drop to 50% for a step of " << Fixed(limit, 2)
              << " s (then overlap the all-reduce with backward)\n";
  }
  std::cout << "what stops it first is the batch: N machines x batch 1 is a global batch of N (FIERY and TBP-Former "
               "train with 8-16), and an epoch is 28130 / N steps\n";
}

int Main(const Args& args) {
  std::cout << "tbp_bench_scaling: data-parallel training on this machine and on many\n\n";
  fs::create_directories(args.work);
  const fs::path source = TBP_SOURCE_DIR, tbp = OwnDirectory() / "tbp";
  GradientSizes sizes;
  if (!CountGradients(source, &sizes)) return 2;
  if (!ReportAllReduce(sizes, args.work)) return 1;
  if (!RunTinyTrainings({tbp, source, args.work / "world", args.steps}, args.work)) return 1;
  if (!ReportTrainRates(args)) return 1;
  ReportPaperScaling(args, sizes.paper_mb);
  return 0;
}

}  // namespace
}  // namespace tbp::bench

int main(int argc, char** argv) {
  tbp::bench::Args args;
  std::string rank_out;
  std::vector<int64_t> sizes;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "tbp_bench_scaling: " << a << " needs a value\n";
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--rank-out") {
      rank_out = next();
    } else if (a == "--sizes") {
      while (i + 1 < argc && argv[i + 1][0] != '-') sizes.push_back(std::stoll(argv[++i]));
    } else if (a == "--work") {
      args.work = next();
    } else if (a == "--steps") {
      args.steps = std::stoi(next());
    } else if (a == "--paper-step-seconds") {
      args.paper_step_seconds = std::stod(next());
    } else if (a == "--network-gbps") {
      args.network_gbps = {std::stod(next())};
    } else {
      std::cerr << "usage: tbp_bench_scaling [--work DIR] [--steps N] [--paper-step-seconds S] [--network-gbps G]\n";
      return 2;
    }
  }
  if (std::getenv("TBP_SCALING_RANK") != nullptr) return tbp::bench::AllReduceRank(sizes, rank_out);
  return tbp::bench::Main(args);
}
