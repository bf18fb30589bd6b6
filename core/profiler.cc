#include "core/profiler.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>

namespace tbp {

int64_t SteadyNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

namespace {
std::atomic<int> next_thread_id{0};
thread_local int thread_id = -1;
thread_local std::string thread_name;
}  // namespace

int CurrentThreadTraceId() {
  if (thread_id < 0) {
    thread_id = next_thread_id++;
    thread_name = "worker-" + std::to_string(thread_id);
  }
  return thread_id;
}

const char* CurrentThreadTraceName() {
  CurrentThreadTraceId();
  return thread_name.c_str();
}

DurationStats ComputeStats(std::vector<double> v) {
  DurationStats s;
  s.set_count(static_cast<int64_t>(v.size()));
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  // Nearest-rank percentile: the smallest value with at least p% of values <= it.
  auto pct = [&](double p) {
    size_t rank = static_cast<size_t>(std::ceil(p / 100.0 * v.size()));
    return v[std::min(v.size() - 1, rank == 0 ? 0 : rank - 1)];
  };
  const double total = std::accumulate(v.begin(), v.end(), 0.0);
  s.set_total_us(total);
  s.set_mean_us(total / v.size());
  s.set_p50_us(pct(50));
  s.set_p90_us(pct(90));
  s.set_p99_us(pct(99));
  s.set_max_us(v.back());
  return s;
}

Profiler::Profiler(bool enabled, bool trace, std::vector<std::string> node_names, std::vector<std::string> node_types)
    : enabled_(enabled),
      trace_(enabled && trace),
      names_(std::move(node_names)),
      types_(std::move(node_types)),
      nodes_(names_.size()) {}

void Profiler::RecordProcess(int node, int64_t start_ns, int64_t end_ns, int64_t ready_ns, int64_t sequence,
                             const std::string& sample_token) {
  if (!enabled_) return;
  const int tid = CurrentThreadTraceId();
  std::lock_guard<std::mutex> lock(mutex_);
  nodes_[node].service_us.push_back((end_ns - start_ns) / 1e3);
  nodes_[node].wait_us.push_back(std::max<int64_t>(0, start_ns - ready_ns) / 1e3);
  if (trace_) {
    if (static_cast<int>(thread_names_.size()) <= tid) thread_names_.resize(tid + 1);
    if (thread_names_[tid].empty()) thread_names_[tid] = CurrentThreadTraceName();
    events_.push_back({node, tid, start_ns, end_ns, sequence, sample_token});
  }
}

void Profiler::RecordOpen(int node, int64_t duration_ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  nodes_[node].open_us = duration_ns / 1e3;
}

void Profiler::RecordClose(int node, int64_t duration_ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  nodes_[node].close_us = duration_ns / 1e3;
}

void Profiler::RecordSampleLatency(int64_t latency_ns) {
  if (!enabled_) return;
  std::lock_guard<std::mutex> lock(mutex_);
  e2e_us_.push_back(latency_ns / 1e3);
}

GraphProfile Profiler::Summarize() const {
  std::lock_guard<std::mutex> lock(mutex_);
  GraphProfile profile;
  const double wall_us = (run_end_ns_ - run_start_ns_) / 1e3;
  profile.set_wall_us(wall_us);
  *profile.mutable_end_to_end() = ComputeStats(e2e_us_);
  for (size_t i = 0; i < nodes_.size(); ++i) {
    NodeProfile* n = profile.add_node();
    n->set_name(names_[i]);
    n->set_node_type(types_[i]);
    *n->mutable_service() = ComputeStats(nodes_[i].service_us);
    *n->mutable_queue_wait() = ComputeStats(nodes_[i].wait_us);
    n->set_share_of_wall(wall_us > 0 ? n->service().total_us() / wall_us : 0.0);
    n->set_open_us(nodes_[i].open_us);
    n->set_close_us(nodes_[i].close_us);
  }
  return profile;
}

std::string Profiler::TraceJson() const {
  std::lock_guard<std::mutex> lock(mutex_);
  nlohmann::json events = nlohmann::json::array();
  for (size_t tid = 0; tid < thread_names_.size(); ++tid) {
    if (thread_names_[tid].empty()) continue;
    events.push_back(
        {{"name", "thread_name"}, {"ph", "M"}, {"pid", 1}, {"tid", tid}, {"args", {{"name", thread_names_[tid]}}}});
  }
  events.push_back({{"name", "process_name"}, {"ph", "M"}, {"pid", 1}, {"tid", 0}, {"args", {{"name", "tbp"}}}});
  for (const Event& e : events_) {
    events.push_back({{"name", names_[e.node]},
                      {"cat", types_[e.node]},
                      {"ph", "X"},
                      {"pid", 1},
                      {"tid", e.tid},
                      {"ts", (e.start_ns - run_start_ns_) / 1e3},
                      {"dur", (e.end_ns - e.start_ns) / 1e3},
                      {"args", {{"sequence", e.sequence}, {"sample", e.sample_token}}}});
  }
  nlohmann::json trace = {{"traceEvents", events}, {"displayTimeUnit", "ms"}};
  return trace.dump();
}

std::string Profiler::FormatTable(const GraphProfile& p) {
  std::string out;
  char line[512];
  std::snprintf(line, sizeof(line), "%-20s %-24s %7s %10s %10s %10s %10s %10s %10s %7s\n", "node", "type", "count",
                "mean ms", "p50 ms", "p90 ms", "p99 ms", "wait ms", "wait p99", "%wall");
  out += line;
  for (const NodeProfile& n : p.node()) {
    std::snprintf(line, sizeof(line), "%-20s %-24s %7lld %10.3f %10.3f %10.3f %10.3f %10.3f %10.3f %6.1f%%\n",
                  n.name().c_str(), n.node_type().c_str(), static_cast<long long>(n.service().count()),
                  n.service().mean_us() / 1e3, n.service().p50_us() / 1e3, n.service().p90_us() / 1e3,
                  n.service().p99_us() / 1e3, n.queue_wait().mean_us() / 1e3, n.queue_wait().p99_us() / 1e3,
                  100.0 * n.share_of_wall());
    out += line;
  }
  const DurationStats& e = p.end_to_end();
  std::snprintf(line, sizeof(line),
                "end-to-end per sample: count %lld  mean %.3f ms  p50 %.3f  p90 %.3f  p99 %.3f"
                "  | wall %.3f s, %lld done, %lld failed\n",
                static_cast<long long>(e.count()), e.mean_us() / 1e3, e.p50_us() / 1e3, e.p90_us() / 1e3,
                e.p99_us() / 1e3, p.wall_us() / 1e6, static_cast<long long>(p.samples_done()),
                static_cast<long long>(p.samples_failed()));
  out += line;
  out += "(%wall = time inside the node / wall time; above 100% the node ran concurrently)\n";
  return out;
}

}  // namespace tbp
