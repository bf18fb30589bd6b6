// `tbp bench [--only NAME]... [--list] [--out DIR] [--bin-dir DIR] [--device D] [--precision P]`:
// runs the benchmark programs one after another and collects what they report. With a device
// other than the CPU, or BF16, only the programs that can run there are run (the paper graph);
// naming another with --only is an error.
//
// Each program (bench/, Google Benchmark where it times) measures speed
// or memory within its own run and prints what it found; those with targets (graph,
// training_hotspots, paper, memory) state them as ratios or bounds and exit non-zero when they
// miss one, the other two report numbers only. `tbp bench` runs them in sequence, never two at once, so
// they do not take each other's cores; writes DIR/<name>.log (everything the program printed),
// DIR/<name>.json (Google Benchmark's raw timings, where the program is one) and
// DIR/summary.md / summary.json (per program: verdict, exit code, wall time, report lines).
// The report lines are the program's lines that state a ratio, a target or an extrapolation,
// or a verdict in capitals (PASS, FAIL), outside Google Benchmark's own table.
//
// Programs are looked up next to the tbp executable (the build's bin/) unless --bin-dir says
// otherwise. Exit codes: 0 every program exited 0; 1 at least one missed a target or crashed;
// 2 bad command line, unknown name or a program that is not built (nothing is run then), or
// an output folder that cannot be created or written.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "apps/tbp/commands.h"
#include "core/device.h"

namespace tbp::app {
namespace {

namespace fs = std::filesystem;

struct Benchmark {
  const char* name;
  const char* program;
  const char* what;
  bool google_benchmark;      // takes --benchmark_out=
  bool takes_device = false;  // takes --device and --precision (the graph on another device)
};

const std::vector<Benchmark>& Benchmarks() {
  static const std::vector<Benchmark> all = {
      {"graph", "tbp_bench_graph",
       "per-packet cost of a 5-node pass-through graph, 4 KB vs 400 MB tensors (target ratio < 2)", true},
      {"nuscenes_load", "tbp_bench_nuscenes_load",
       "nuScenes reader load time and peak memory on 100 generated scenes, extrapolated to trainval", false},
      {"training_hotspots", "tbp_bench_training_hotspots",
       "tiny PoseSync cross-attention rebatched vs dense; tiny STPT with OpenBLAS on 1 vs 2 threads (targets >= 1.2x)",
       true},
      {"deform_attn", "tbp_bench_deform_attn",
       "multi-scale deformable attention, fused kernel vs grid_sample reference, 1-4 levels (ratios)", true},
      {"paper", "tbp_bench_paper",
       "the paper-size TBP-Former: machine rates, the paper graph per stage (GMAC, GFLOP/s), seconds per sample, "
       "peak RSS, deformable attention and backbone ratios (targets: <= 16 s per sample, PoseSync >= 50% of the "
       "matmul rate, <= 3 GB, >= 10x, >= 1.3x); with --device cuda the graph on the GPU: seconds per sample, "
       "per stage, peak GPU memory (numbers only)",
       false, true},
      {"memory", "tbp_bench_memory",
       "the tiny graph over 1000 generated samples, RSS every 100 (target: the last <= 105% of the one at 200)", false},
      {"scaling", "tbp_bench_scaling",
       "data-parallel training: gradient bytes per step, Gloo all-reduce between 2 local ranks, tiny training "
       "1 process x 2 threads vs 2 ranks x 1 thread, the paper model extrapolated to N machines (numbers only)",
       false},
  };
  return all;
}

struct BenchArgs {
  std::vector<std::string> only;
  std::string device = "cpu";
  std::string precision = "fp32";
  std::string out = "out/bench";
  std::string bin_dir;
  bool list = false;
};

struct Outcome {
  const Benchmark* bench = nullptr;
  int exit_code = 0;
  double wall_s = 0;
  std::vector<std::string> report;
  bool has_json = false;
};

fs::path OwnDirectory() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::current_path() : exe.parent_path();
}

// Runs `argv` with stdout and stderr into `log`; returns the exit code (128 + signal when
// killed by one, 127 when it could not be started). Everything the child needs is built
// before fork(), so that the child only calls async-signal-safe functions before execv.
int RunProgram(const std::vector<std::string>& argv, const fs::path& log) {
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  const std::string log_path = log.string();
  const std::string cannot_start = "tbp bench: cannot start " + argv[0] + "\n";
  const pid_t pid = fork();
  if (pid < 0) return 127;
  if (pid == 0) {
    const int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd < 0) _exit(127);
    dup2(fd, STDOUT_FILENO);
    dup2(fd, STDERR_FILENO);
    if (fd > STDERR_FILENO) close(fd);
    execv(args[0], args.data());
    (void)!write(STDERR_FILENO, cannot_start.data(), cannot_start.size());
    _exit(127);
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return 127;
  }
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return 127;
}

bool IsReportLine(const std::string& line) {
  if (line.find("PASS") != std::string::npos || line.find("FAIL") != std::string::npos) return true;
  std::string lower = line;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const char* word : {"ratio", "target", "extrapolated"}) {
    if (lower.find(word) != std::string::npos) return true;
  }
  return false;
}

// A report line as a Markdown table cell: '|' would end the cell.
std::string TableCell(const std::string& text) {
  std::string out;
  for (char c : text) out += c == '|' ? std::string("\\|") : std::string(1, c);
  return out;
}

std::vector<std::string> ReportLines(const fs::path& log) {
  std::vector<std::string> lines;
  std::ifstream in(log);
  std::string line;
  bool table = false;  // inside Google Benchmark's table (its rows name "BM_...", not verdicts)
  while (std::getline(in, line)) {
    if (line.rfind("Benchmark ", 0) == 0) table = true;
    if (table && line.empty()) table = false;
    if (!table && IsReportLine(line)) lines.push_back(line);
  }
  return lines;
}

std::string Verdict(const Outcome& o) {
  if (o.exit_code == 0) return "pass";
  if (o.exit_code == 127) return "could not start";
  if (o.exit_code > 128) return "crashed (signal " + std::to_string(o.exit_code - 128) + ")";
  return "fail (exit " + std::to_string(o.exit_code) + ")";
}

bool WriteSummaries(const fs::path& out, const std::vector<Outcome>& outcomes) {
  nlohmann::json items = nlohmann::json::array();
  std::ofstream md(out / "summary.md");
  md << "| benchmark | measures | verdict | wall s | report |\n|---|---|---|---|---|\n";
  for (const auto& o : outcomes) {
    std::ostringstream report;
    for (size_t i = 0; i < o.report.size(); ++i) report << (i ? "<br>" : "") << TableCell(o.report[i]);
    md << "| " << o.bench->name << " | " << o.bench->what << " | " << Verdict(o) << " | " << std::fixed
       << std::setprecision(1) << o.wall_s << " | " << report.str() << " |\n";
    items.push_back(
        {{"name", o.bench->name},
         {"program", o.bench->program},
         {"measures", o.bench->what},
         {"passed", o.exit_code == 0},
         {"verdict", Verdict(o)},
         {"exit_code", o.exit_code},
         {"wall_s", o.wall_s},
         {"report", o.report},
         {"log", std::string(o.bench->name) + ".log"},
         {"timings", o.has_json ? nlohmann::json(std::string(o.bench->name) + ".json") : nlohmann::json()}});
  }
  std::ofstream json(out / "summary.json");
  json << nlohmann::json{{"benchmarks", items}}.dump(2) << "\n";
  return md.good() && json.good();
}

// --device and --precision: checked before anything runs, and only for programs that take them.
bool CheckDeviceSelection(const BenchArgs& args, const std::vector<const Benchmark*>& selected) {
  if (args.precision != "fp32" && args.precision != "bf16") {
    std::cerr << "tbp bench: --precision '" << args.precision << "': expected fp32 or bf16\n";
    return false;
  }
  if (args.device == "cpu" && args.precision == "fp32") return true;
  const StatusOr<c10::Device> device = ResolveDevice(args.device);
  if (!device.ok()) {
    std::cerr << "tbp bench: --device: " << device.status().message() << "\n";
    return false;
  }
  for (const Benchmark* b : selected) {
    if (!b->takes_device) {
      std::cerr << "tbp bench: " << b->name << " measures the CPU only; --device and --precision apply to:";
      for (const auto& d : Benchmarks()) {
        if (d.takes_device) std::cerr << " " << d.name;
      }
      std::cerr << "\n";
      return false;
    }
  }
  if (args.precision == "bf16" && !device->is_cuda()) {
    std::cerr << "tbp bench: --precision bf16 is CUDA autocast: it needs a CUDA --device, not " << args.device << "\n";
    return false;
  }
  return true;
}

int BenchMain(const BenchArgs& args) {
  if (args.list) {
    for (const auto& b : Benchmarks()) std::cout << std::left << std::setw(18) << b.name << " " << b.what << "\n";
    return 0;
  }
  std::vector<const Benchmark*> selected;
  for (const auto& name : args.only) {
    auto it =
        std::find_if(Benchmarks().begin(), Benchmarks().end(), [&](const Benchmark& b) { return name == b.name; });
    if (it == Benchmarks().end()) {
      std::cerr << "tbp bench: unknown benchmark '" << name << "' (known:";
      for (const auto& b : Benchmarks()) std::cerr << " " << b.name;
      std::cerr << ")\n";
      return 2;
    }
    if (std::find(selected.begin(), selected.end(), &*it) == selected.end()) selected.push_back(&*it);
  }
  const bool on_device = args.device != "cpu" || args.precision != "fp32";
  if (selected.empty()) {
    for (const auto& b : Benchmarks()) {
      if (!on_device || b.takes_device) selected.push_back(&b);
    }
  }
  if (!CheckDeviceSelection(args, selected)) return 2;
  const fs::path bin = args.bin_dir.empty() ? OwnDirectory() : fs::path(args.bin_dir);
  for (const Benchmark* b : selected) {
    if (!fs::is_regular_file(bin / b->program)) {
      std::cerr << "tbp bench: " << b->name << ": " << (bin / b->program).string() << " is not built (ninja -C build "
                << b->program << ")\n";
      return 2;
    }
  }
  const fs::path out(args.out);
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) {
    std::cerr << "tbp bench: cannot create " << out.string() << ": " << ec.message() << "\n";
    return 2;
  }
  std::vector<Outcome> outcomes;
  for (size_t i = 0; i < selected.size(); ++i) {
    const Benchmark* b = selected[i];
    std::cout << "tbp bench: " << (i + 1) << "/" << selected.size() << " " << b->name << " (" << b->program << ") ..."
              << std::endl;
    std::vector<std::string> argv = {(bin / b->program).string()};
    const fs::path log = out / (std::string(b->name) + ".log");
    const fs::path json = out / (std::string(b->name) + ".json");
    fs::remove(json, ec);
    if (b->google_benchmark) {
      argv.push_back("--benchmark_out=" + json.string());
      argv.push_back("--benchmark_out_format=json");
    }
    if (b->takes_device && on_device) argv.insert(argv.end(), {"--device", args.device, "--precision", args.precision});
    Outcome o;
    o.bench = b;
    const auto start = std::chrono::steady_clock::now();
    o.exit_code = RunProgram(argv, log);
    o.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    o.report = ReportLines(log);
    o.has_json = fs::is_regular_file(json);
    for (const auto& line : o.report) std::cout << "  " << line << "\n";
    std::cout << "  " << Verdict(o) << ", " << std::fixed << std::setprecision(1) << o.wall_s << " s" << std::endl;
    outcomes.push_back(o);
  }
  if (!WriteSummaries(out, outcomes)) {
    std::cerr << "tbp bench: cannot write " << (out / "summary.md").string() << "\n";
    return 2;
  }
  const auto failed =
      std::count_if(outcomes.begin(), outcomes.end(), [](const Outcome& o) { return o.exit_code != 0; });
  std::cout << "tbp bench: " << outcomes.size() << " programs, " << (outcomes.size() - failed) << " met their targets, "
            << failed << " did not; " << (out / "summary.md").string() << std::endl;
  return failed == 0 ? 0 : 1;
}

}  // namespace

void AddBenchCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("bench",
                                 "Run the benchmark programs (speed and memory targets as ratios) and "
                                 "collect their verdicts");
  static BenchArgs args;
  cmd->add_option("--only", args.only, "Run only these benchmarks (names as --list prints them)");
  cmd->add_flag("--list", args.list, "List the benchmarks and what each measures");
  cmd->add_option("--out", args.out, "Output folder (logs, raw timings, summary.md, summary.json)")
      ->capture_default_str();
  cmd->add_option("--bin-dir", args.bin_dir, "Where the programs are (default: next to tbp)");
  cmd->add_option("--device", args.device,
                  "Run the benchmarks that can on this device: cpu, cuda or cuda:N (the others measure the CPU)")
      ->capture_default_str();
  cmd->add_option("--precision", args.precision, "fp32, or bf16 (CUDA autocast: with a CUDA --device)")
      ->capture_default_str();
  cmd->callback([exit_code] { *exit_code = BenchMain(args); });
}

}  // namespace tbp::app
