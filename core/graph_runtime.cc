#include "core/graph_runtime.h"

#include <tbb/flow_graph.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <map>
#include <mutex>
#include <thread>

#include "core/input_tensor.h"
#include "core/port_type_check.h"
#include "core/profiler.h"
#include "core/torch_guard.h"

namespace tbp {

int64_t RunResult::failed_count() const {
  return std::count_if(samples.begin(), samples.end(), [](const SampleRecord& s) { return !s.done && !s.cancelled; });
}

int64_t RunResult::cancelled_count() const {
  return std::count_if(samples.begin(), samples.end(), [](const SampleRecord& s) { return s.cancelled; });
}

namespace {
namespace flow = tbb::flow;

// What travels on a TBB edge: the shared packet and when it became available.
struct Token {
  PacketPtr packet;
  int64_t ready_ns = 0;
};
using Bundle = std::vector<Token>;  // one token per input port

struct Emission {
  std::vector<std::vector<PacketPtr>> ports;
};
using EmissionPtr = std::shared_ptr<Emission>;

struct JoinKey {
  uint64_t operator()(const Token& t) const {
    return (static_cast<uint64_t>(t.packet->meta.sequence()) << 20) | static_cast<uint32_t>(t.packet->meta.part());
  }
};

// A source that fails this many times in a row is assumed not to advance.
constexpr int kMaxConsecutiveSourceFailures = 1000;

// Tracks which sinks have seen which parts of each sample in flight.
class CompletionTracker {
 public:
  explicit CompletionTracker(int num_sinks) : num_sinks_(num_sinks) {}

  void Register(int64_t sequence, const PacketMeta& meta, int64_t ingest_ns) {
    std::lock_guard<std::mutex> lock(mutex_);
    State& s = in_flight_[sequence];
    s.record.sequence = sequence;
    s.record.sample_token = meta.sample_token();
    s.record.scene_token = meta.scene_token();
    s.ingest_ns = ingest_ns;
    s.parts_seen.assign(num_sinks_, 0);
  }

  // Returns the finished record when this arrival completes the sample.
  std::optional<SampleRecord> Arrive(int64_t sequence, int sink, int num_parts, const PacketFailure* failure) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = in_flight_.find(sequence);
    if (it == in_flight_.end()) return std::nullopt;
    State& s = it->second;
    if (failure && s.record.failed_node.empty() && s.record.reason.empty()) {
      s.record.failed_node = failure->node;
      s.record.reason = failure->reason;
    }
    if (++s.parts_seen[sink] == std::max(1, num_parts)) ++s.sinks_done;
    if (s.sinks_done < num_sinks_) return std::nullopt;
    SampleRecord record = s.record;
    record.done = record.reason.empty();
    record.latency_ms = (SteadyNowNs() - s.ingest_ns) / 1e6;
    in_flight_.erase(it);
    finished_.push_back(record);
    return record;
  }

  // Ends every sample still in flight as failed with `reason`.
  // Returns how many there were.
  int64_t AbandonInFlight(const std::string& node, const std::string& reason) {
    std::lock_guard<std::mutex> lock(mutex_);
    const int64_t count = static_cast<int64_t>(in_flight_.size());
    for (auto& [seq, s] : in_flight_) {
      SampleRecord r = s.record;
      r.done = false;
      if (r.reason.empty()) {
        r.failed_node = node;
        r.reason = reason;
      }
      finished_.push_back(r);
    }
    in_flight_.clear();
    return count;
  }

  std::vector<SampleRecord> Finished() {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<SampleRecord> out = finished_;
    std::sort(out.begin(), out.end(),
              [](const SampleRecord& a, const SampleRecord& b) { return a.sequence < b.sequence; });
    return out;
  }

 private:
  struct State {
    SampleRecord record;
    int64_t ingest_ns = 0;
    std::vector<int> parts_seen;
    int sinks_done = 0;
  };
  const int num_sinks_;
  std::mutex mutex_;
  std::map<int64_t, State> in_flight_;
  std::vector<SampleRecord> finished_;
};

// Collects the parts of each sample for a node whose contract GatherParts().
class PartCollector {
 public:
  // Returns all bundles of the sample once its last part arrived, else nothing.
  std::optional<std::vector<Bundle>> Add(const Bundle& bundle) {
    const PacketMeta& meta = bundle[0].packet->meta;
    const int n = std::max(1, meta.num_parts());
    std::lock_guard<std::mutex> lock(mutex_);
    auto& parts = pending_[meta.sequence()];
    if (parts.empty()) parts.resize(n);
    const int part = std::clamp(meta.part(), 0, n - 1);
    parts[part] = bundle;
    if (++counts_[meta.sequence()] < n) return std::nullopt;
    std::vector<Bundle> all = std::move(parts);
    pending_.erase(meta.sequence());
    counts_.erase(meta.sequence());
    return all;
  }

 private:
  std::mutex mutex_;
  std::map<int64_t, std::vector<Bundle>> pending_;
  std::map<int64_t, int> counts_;
};

class Execution {
 public:
  Execution(const ValidatedGraph& graph, const RunParams& params, const RunHooks& hooks)
      : graph_(graph),
        params_(params),
        hooks_(hooks),
        exec_(graph.config.executor()),
        tracker_(static_cast<int>(graph.sinks.size())),
        profiler_(graph.config.profiler().enabled(), graph.config.profiler().trace(), Names(graph, false),
                  Names(graph, true)),
        is_sink_(graph.nodes.size(), -1),
        collectors_(graph.nodes.size()),
        last_scene_(graph.nodes.size()) {
    for (size_t k = 0; k < graph.sinks.size(); ++k) is_sink_[graph.sinks[k]] = static_cast<int>(k);
    num_threads_ = exec_.num_threads() > 0 ? exec_.num_threads()
                                           : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    max_in_flight_ = std::max(1, exec_.max_in_flight());
    // Deterministic runs fix the split: LibTorch's reductions are then summed in the same
    // order whatever the number of samples in flight.
    const int automatic = exec_.deterministic() ? 1 : std::max(1, num_threads_ / max_in_flight_);
    intra_op_threads_ = exec_.intra_op_threads() > 0 ? exec_.intra_op_threads() : automatic;
    for (size_t i = 0; i < graph.nodes.size(); ++i) {
      if (graph.nodes[i].contract.gathers_parts()) collectors_[i] = std::make_unique<PartCollector>();
    }
  }

  RunResult Run() {
    RunResult result;
    result.num_threads = num_threads_;
    result.intra_op_threads = intra_op_threads_;
    // TBB caps workers at the core count unless told otherwise; honour what was asked.
    tbb::global_control allow(tbb::global_control::max_allowed_parallelism,
                              std::max<size_t>(num_threads_, tbb::global_control::active_value(
                                                                 tbb::global_control::max_allowed_parallelism)));
    tbb::task_arena arena(num_threads_);
    arena.execute([&] {
      result.status = OpenAll();
      if (!result.status.ok()) return;
      if (hooks_.on_start) hooks_.on_start(instances_[graph_.source]->SizeHint());
      const int64_t start = SteadyNowNs();
      {
        flow::graph g;
        try {
          BuildFlowGraph(g);
          source_->activate();
          g.wait_for_all();
        } catch (const std::exception& e) {
          Cancel(graph_.source, InternalError(StrCat() << "flow graph failed: " << e.what()));
        }
        // TBB nodes must go before the graph they belong to, also after an exception.
        source_.reset();
        limiter_.reset();
        owned_.clear();
        broadcasts_.clear();
      }
      profiler_.SetRunSpan(start, SteadyNowNs());
      Status stalled;
      if (cancelled_) {
        tracker_.AbandonInFlight(first_error_node_, "cancelled: " + first_error_.message());
      } else {
        const int64_t stuck =
            tracker_.AbandonInFlight("",
                                     "sample did not reach every sink: a join got fan-out parts on one input and "
                                     "whole samples on another");
        if (!source_exhausted_ && !interrupted_) {
          stalled = InternalError(StrCat() << "run stalled with " << stuck
                                           << " samples stuck in flight before the source ended "
                                              "(see manifest.jsonl)");
        }
      }
      if (interrupted_) never_emitted_ = instances_[graph_.source]->PendingSamples();  // before Close
      Status close = CloseAll();
      result.status = cancelled_ ? first_error_ : !stalled.ok() ? stalled : close;
    });
    result.samples = tracker_.Finished();
    result.interrupted = interrupted_;
    if (interrupted_) {
      // The samples the source never emitted, after the last one it did.
      int64_t sequence = next_sequence_;
      for (auto& [sample, scene] : never_emitted_) {
        SampleRecord r;
        r.sequence = sequence++;
        r.sample_token = std::move(sample);
        r.scene_token = std::move(scene);
        r.cancelled = true;
        r.reason = "cancelled: the run was interrupted before it started";
        result.samples.push_back(std::move(r));
      }
    }
    if (profiler_.enabled()) {
      result.profile = profiler_.Summarize();
      result.profile.set_graph_name(graph_.config.name());
      result.profile.set_samples_done(static_cast<int64_t>(result.samples.size()) - result.failed_count() -
                                      result.cancelled_count());
      result.profile.set_samples_failed(result.failed_count());
      result.profile.set_num_threads(num_threads_);
      result.profile.set_intra_op_threads(intra_op_threads_);
      result.profile.set_max_in_flight(max_in_flight_);
      if (graph_.config.profiler().trace()) result.trace_json = profiler_.TraceJson();
    }
    return result;
  }

 private:
  static std::vector<std::string> Names(const ValidatedGraph& g, bool types) {
    std::vector<std::string> out;
    for (const auto& n : g.nodes) out.push_back(types ? n.type : n.name);
    return out;
  }

  std::string Label(int i) const { return "node '" + graph_.nodes[i].name + "' (" + graph_.nodes[i].type + ")"; }

  Status OpenAll() {
    for (size_t i = 0; i < graph_.nodes.size(); ++i) {
      const BuiltNode& b = graph_.nodes[i];
      instances_.push_back(b.factory());
      OpenContext ctx(b.name, b.options.get(), &params_);
      const int64_t t0 = SteadyNowNs();
      Status s = RunGuarded(Label(i) + " Open", exec_.inference_mode(), intra_op_threads_,
                            [&] { return instances_[i]->Open(ctx); });
      profiler_.RecordOpen(static_cast<int>(i), SteadyNowNs() - t0);
      if (!s.ok()) {
        instances_.pop_back();
        CloseAll().IgnoreError();
        return s.WithPrefix(Label(i) + " failed to open");
      }
    }
    return OkStatus();
  }

  // Closes every opened node, last opened first; returns the first Close error.
  Status CloseAll() {
    Status first;
    for (int i = static_cast<int>(instances_.size()) - 1; i >= 0; --i) {
      CloseContext ctx(graph_.nodes[i].name);
      const int64_t t0 = SteadyNowNs();
      Status s = RunGuarded(Label(i) + " Close", exec_.inference_mode(), intra_op_threads_,
                            [&] { return instances_[i]->Close(ctx); });
      profiler_.RecordClose(i, SteadyNowNs() - t0);
      if (!s.ok() && first.ok()) first = s;
    }
    instances_.clear();
    return first;
  }

  // --- building the TBB graph ----------------------------------------------------------

  template <size_t... I>
  void AddJoin(flow::graph& g, std::index_sequence<I...>, std::vector<flow::receiver<Token>*>* ports,
               flow::receiver<Bundle>& next) {
    using Tuple = std::tuple<std::enable_if_t<(I >= 0), Token>...>;
    using Join = flow::join_node<Tuple, flow::key_matching<uint64_t>>;
    auto join = std::make_unique<Join>(g, ((void)I, JoinKey{})...);
    auto to_bundle = std::make_unique<flow::function_node<Tuple, Bundle, flow::lightweight>>(
        g, flow::unlimited, [](const Tuple& t) { return Bundle{std::get<I>(t)...}; });
    flow::make_edge(*join, *to_bundle);
    flow::make_edge(*to_bundle, next);
    (ports->push_back(&flow::input_port<I>(*join)), ...);
    owned_.push_back(std::move(join));
    owned_.push_back(std::move(to_bundle));
  }

  // Receivers for each input port of node `i`, feeding `next`.
  std::vector<flow::receiver<Token>*> AddInputs(flow::graph& g, int i, flow::receiver<Bundle>& next) {
    std::vector<flow::receiver<Token>*> ports;
    const size_t n = graph_.nodes[i].contract.inputs().size();
    if (n == 1) {
      auto to_bundle = std::make_unique<flow::function_node<Token, Bundle, flow::lightweight>>(
          g, flow::unlimited, [](const Token& t) { return Bundle{t}; });
      flow::make_edge(*to_bundle, next);
      ports.push_back(to_bundle.get());
      owned_.push_back(std::move(to_bundle));
      return ports;
    }
    switch (n) {
      case 2: AddJoin(g, std::make_index_sequence<2>(), &ports, next); break;
      case 3: AddJoin(g, std::make_index_sequence<3>(), &ports, next); break;
      case 4: AddJoin(g, std::make_index_sequence<4>(), &ports, next); break;
      case 5: AddJoin(g, std::make_index_sequence<5>(), &ports, next); break;
      case 6: AddJoin(g, std::make_index_sequence<6>(), &ports, next); break;
      case 7: AddJoin(g, std::make_index_sequence<7>(), &ports, next); break;
      case 8: AddJoin(g, std::make_index_sequence<8>(), &ports, next); break;
      default: throw std::logic_error(Label(i) + " has more than 8 inputs");
    }
    return ports;
  }

  void BuildFlowGraph(flow::graph& g) {
    const int n = static_cast<int>(graph_.nodes.size());
    broadcasts_.resize(n);
    std::vector<std::vector<flow::receiver<Token>*>> input_ports(n);
    for (int i = 0; i < n; ++i) {
      const BuiltNode& b = graph_.nodes[i];
      for (size_t p = 0; p < b.contract.outputs().size(); ++p) {
        broadcasts_[i].push_back(std::make_unique<flow::broadcast_node<Token>>(g));
      }
      if (i == graph_.source) continue;
      const size_t concurrency = b.max_concurrency == 0 ? flow::unlimited : b.max_concurrency;
      auto worker = std::make_unique<flow::function_node<Bundle, flow::continue_msg>>(g, concurrency,
                                                                                      [this, i](const Bundle& bundle) {
                                                                                        Body(i, bundle);
                                                                                        return flow::continue_msg();
                                                                                      });
      flow::receiver<Bundle>* entry = worker.get();
      if (b.contract.ordered()) {
        auto sequencer = std::make_unique<flow::sequencer_node<Bundle>>(
            g, [](const Bundle& bundle) { return static_cast<size_t>(bundle[0].packet->meta.sequence()); });
        flow::make_edge(*sequencer, *worker);
        // A sequencer holds one message per sequence number, so the parts of a fan-out
        // cannot pass it: part 0 becomes the sample's failure, the other parts end here.
        using Gate = flow::multifunction_node<Bundle, std::tuple<Bundle>, flow::lightweight>;
        auto gate =
            std::make_unique<Gate>(g, flow::unlimited, [this, i](const Bundle& bundle, Gate::output_ports_type& out) {
              const PacketMeta& meta = bundle[0].packet->meta;
              if (meta.num_parts() <= 1) {
                std::get<0>(out).try_put(bundle);
              } else if (meta.part() == 0) {
                std::get<0>(out).try_put(FanOutIntoOrderedNode(i, bundle));
              }
            });
        flow::make_edge(flow::output_port<0>(*gate), *sequencer);
        entry = gate.get();
        owned_.push_back(std::move(sequencer));
        owned_.push_back(std::move(gate));
      }
      input_ports[i] = AddInputs(g, i, *entry);
      owned_.push_back(std::move(worker));
    }
    for (int i = 0; i < n; ++i) {
      for (size_t p = 0; p < graph_.nodes[i].consumers.size(); ++p) {
        for (const PortRef& c : graph_.nodes[i].consumers[p]) {
          flow::make_edge(*broadcasts_[i][p], *input_ports[c.node][c.port]);
        }
      }
    }
    source_ =
        std::make_unique<flow::input_node<EmissionPtr>>(g, [this](tbb::flow_control& fc) { return SourceBody(fc); });
    limiter_ = std::make_unique<flow::limiter_node<EmissionPtr>>(g, max_in_flight_);
    auto dispatch = std::make_unique<flow::function_node<EmissionPtr, flow::continue_msg>>(
        g, flow::unlimited, [this](const EmissionPtr& e) {
          if (e) Publish(graph_.source, e->ports);
          return flow::continue_msg();
        });
    flow::make_edge(*source_, *limiter_);
    flow::make_edge(*limiter_, *dispatch);
    owned_.push_back(std::move(dispatch));
  }

  // --- bodies --------------------------------------------------------------------------

  EmissionPtr SourceBody(tbb::flow_control& fc) {
    const int i = graph_.source;
    if (cancelled_) {
      fc.stop();
      return nullptr;
    }
    if (hooks_.stop_requested && hooks_.stop_requested()) {
      interrupted_ = true;
      fc.stop();
      return nullptr;
    }
    PacketMeta meta;
    meta.set_sequence(next_sequence_);
    const int64_t start = SteadyNowNs();
    meta.set_ingest_ns(start);
    ProcessContext ctx(&graph_.nodes[i].name, &graph_.nodes[i].contract, std::vector<PacketPtr>{}, meta);
    Status s = RunGuarded(Label(i) + " Process", exec_.inference_mode(), intra_op_threads_,
                          [&] { return instances_[i]->Process(ctx); });
    const int64_t end = SteadyNowNs();
    if (IsStop(s)) {
      source_exhausted_ = true;
      fc.stop();
      return nullptr;
    }
    ++next_sequence_;
    ctx.mutable_meta().set_sequence(meta.sequence());
    ctx.mutable_meta().set_ingest_ns(start);
    ctx.mutable_meta().set_part(0);
    ctx.mutable_meta().set_num_parts(1);
    tracker_.Register(meta.sequence(), ctx.meta(), start);
    auto emission = std::make_shared<Emission>();
    if (s.ok()) s = Finalize(i, ctx.meta(), &ctx.emitted());
    if (s.ok()) {
      consecutive_source_failures_ = 0;
      emission->ports = std::move(ctx.emitted());
    } else {
      s = s.WithPrefix(SampleLabel(i, ctx.meta()));
      if (++consecutive_source_failures_ >= kMaxConsecutiveSourceFailures) {
        s = s.WithPrefix(StrCat() << "source failed " << kMaxConsecutiveSourceFailures << " times in a row; stopping");
      }
      if (exec_.on_error() == CANCEL || consecutive_source_failures_ >= kMaxConsecutiveSourceFailures) {
        Cancel(i, s);
        fc.stop();
        return nullptr;
      }
      emission->ports = FailurePackets(i, ctx.meta(), s);
    }
    profiler_.RecordProcess(i, start, end, start, meta.sequence(), ctx.meta().sample_token());
    return emission;
  }

  void Body(int i, const Bundle& bundle) {
    if (cancelled_) return;
    const BuiltNode& b = graph_.nodes[i];
    int64_t ready = 0;
    for (const Token& t : bundle) ready = std::max(ready, t.ready_ns);
    const PacketMeta& first_meta = bundle[0].packet->meta;

    std::vector<Bundle> parts;
    if (b.contract.gathers_parts()) {
      auto all = collectors_[i]->Add(bundle);
      if (!all) return;  // more parts of this sample to come
      parts = std::move(*all);
    }
    PacketMeta meta = first_meta;
    if (b.contract.gathers_parts()) {
      meta.set_part(0);
      meta.set_num_parts(1);
    }
    const PacketFailure* failure = nullptr;
    for (const Bundle& part : parts.empty() ? std::vector<Bundle>{bundle} : parts) {
      for (const Token& t : part) {
        if (t.packet->failed() && failure == nullptr) failure = t.packet->failure.get();
      }
    }

    const int64_t start = SteadyNowNs();
    std::vector<std::vector<PacketPtr>> outputs;
    Status status;
    bool processed = false;
    if (failure == nullptr) {
      status = Invoke(i, bundle, parts, meta, &outputs);
      processed = true;
    }
    const int64_t end = SteadyNowNs();
    // Only a sample the node processed moves it into a scene; one that failed upstream
    // leaves the Reset for the scene's first processed sample.
    if (b.contract.ordered() && processed && status.ok()) last_scene_[i] = meta.scene_token();
    if (!status.ok()) {
      status = status.WithPrefix(SampleLabel(i, meta));
      if (exec_.on_error() == CANCEL) {
        Cancel(i, status);
        return;
      }
      outputs = FailurePackets(i, meta, status);
    } else if (failure != nullptr) {
      outputs = ForwardFailure(i, meta, *failure);
    }
    if (processed) profiler_.RecordProcess(i, start, end, ready, meta.sequence(), meta.sample_token());

    if (is_sink_[i] >= 0) {
      const PacketFailure* reason = failure;
      PacketFailure own;
      if (!status.ok()) {
        own = {b.name, status.ToString()};
        reason = &own;
      }
      auto record = tracker_.Arrive(meta.sequence(), is_sink_[i], meta.num_parts(), reason);
      if (record) SampleFinished(*record);
      return;
    }
    Publish(i, outputs);
  }

  // The whole-sample failure that replaces a fan-out reaching ordered node `i`.
  Bundle FanOutIntoOrderedNode(int i, const Bundle& bundle) {
    PacketMeta meta = bundle[0].packet->meta;
    meta.set_part(0);
    meta.set_num_parts(1);
    const Status s = FailedPreconditionError("ordered node received a fan-out of " +
                                             std::to_string(bundle[0].packet->meta.num_parts()) +
                                             " parts; gather the parts first (e.g. GatherNode)")
                         .WithPrefix(SampleLabel(i, meta));
    auto failed = std::make_shared<Packet>();
    failed->meta = meta;
    failed->failure = std::make_shared<const PacketFailure>(PacketFailure{graph_.nodes[i].name, s.ToString()});
    if (exec_.on_error() == CANCEL) Cancel(i, s);
    Bundle out = bundle;
    for (Token& t : out) t.packet = failed;
    return out;
  }

  // Runs the node's Process (and Reset at a scene change) and checks what it emitted.
  Status Invoke(int i, const Bundle& bundle, const std::vector<Bundle>& parts, const PacketMeta& meta,
                std::vector<std::vector<PacketPtr>>* outputs) {
    const BuiltNode& b = graph_.nodes[i];
    if (b.contract.ordered() && !last_scene_[i].empty() && last_scene_[i] != meta.scene_token()) {
      TBP_RETURN_IF_ERROR(RunGuarded(Label(i) + " Reset", exec_.inference_mode(), intra_op_threads_,
                                     [&] { return instances_[i]->Reset(); }));
    }
    std::unique_ptr<ProcessContext> ctx;
    std::vector<std::vector<PacketPtr>> per_port(b.contract.inputs().size());
    if (b.contract.gathers_parts()) {
      for (const Bundle& part : parts) {
        for (size_t p = 0; p < part.size(); ++p) per_port[p].push_back(part[p].packet);
      }
    } else {
      for (size_t p = 0; p < bundle.size(); ++p) per_port[p].push_back(bundle[p].packet);
    }
    // The node reads what its ports declare without checking it again.
    TBP_RETURN_IF_ERROR(CheckInputTensors(b.contract, b.input_types, per_port, kExecutorComputeDtype));
    if (b.contract.gathers_parts()) {
      ctx = std::make_unique<ProcessContext>(&b.name, &b.contract, std::move(per_port), meta);
    } else {
      std::vector<PacketPtr> inputs;
      for (const std::vector<PacketPtr>& port : per_port) inputs.push_back(port.front());
      ctx = std::make_unique<ProcessContext>(&b.name, &b.contract, std::move(inputs), meta);
    }
    TBP_RETURN_IF_ERROR(RunGuarded(Label(i) + " Process", exec_.inference_mode(), intra_op_threads_,
                                   [&] { return instances_[i]->Process(*ctx); }));
    TBP_RETURN_IF_ERROR(Finalize(i, meta, &ctx->emitted()));
    *outputs = std::move(ctx->emitted());
    return OkStatus();
  }

  // Checks every output port got a packet and stamps sequence and part numbers.
  Status Finalize(int i, const PacketMeta& meta, std::vector<std::vector<PacketPtr>>* ports) {
    const BuiltNode& b = graph_.nodes[i];
    for (size_t p = 0; p < ports->size(); ++p) {
      auto& packets = (*ports)[p];
      if (packets.empty()) {
        return InternalError("emitted no packet on output " + b.contract.outputs()[p].tag);
      }
      const int n = static_cast<int>(packets.size());
      if (n > 1 && meta.num_parts() > 1) {
        return FailedPreconditionError("fan-out of " + std::to_string(n) + " on output " + b.contract.outputs()[p].tag +
                                       " inside an existing fan-out (nested fan-outs are not supported)");
      }
      for (int k = 0; k < n; ++k) {
        const int part = n > 1 ? k : meta.part();
        const int num_parts = n > 1 ? n : meta.num_parts();
        const PacketMeta& m = packets[k]->meta;
        if (m.sequence() == meta.sequence() && m.part() == part && m.num_parts() == num_parts &&
            m.ingest_ns() == meta.ingest_ns()) {
          continue;
        }
        auto copy = std::make_shared<Packet>(*packets[k]);  // shallow: tensors are shared
        copy->meta.set_sequence(meta.sequence());
        copy->meta.set_ingest_ns(meta.ingest_ns());
        copy->meta.set_part(part);
        copy->meta.set_num_parts(num_parts);
        packets[k] = std::move(copy);
      }
    }
    return OkStatus();
  }

  std::vector<std::vector<PacketPtr>> FailurePackets(int i, const PacketMeta& meta, const Status& s) {
    return ForwardFailure(i, meta, PacketFailure{graph_.nodes[i].name, s.ToString()});
  }

  std::vector<std::vector<PacketPtr>> ForwardFailure(int i, const PacketMeta& meta, const PacketFailure& failure) {
    auto shared = std::make_shared<const PacketFailure>(failure);
    std::vector<std::vector<PacketPtr>> out(graph_.nodes[i].contract.outputs().size());
    for (auto& port : out) {
      auto p = std::make_shared<Packet>();
      p->meta = meta;
      p->failure = shared;
      port.push_back(std::move(p));
    }
    return out;
  }

  void Publish(int i, const std::vector<std::vector<PacketPtr>>& ports) {
    const int64_t now = SteadyNowNs();
    for (size_t p = 0; p < ports.size(); ++p) {
      for (const PacketPtr& packet : ports[p]) broadcasts_[i][p]->try_put(Token{packet, now});
    }
  }

  void SampleFinished(const SampleRecord& record) {
    profiler_.RecordSampleLatency(static_cast<int64_t>(record.latency_ms * 1e6));
    if (hooks_.on_sample_done) {
      std::lock_guard<std::mutex> lock(hook_mutex_);
      hooks_.on_sample_done(record);
    }
    limiter_->decrementer().try_put(flow::continue_msg());
  }

  std::string SampleLabel(int i, const PacketMeta& meta) const {
    return StrCat() << Label(i) << " failed on sample '" << meta.sample_token() << "' (sequence " << meta.sequence()
                    << ")";
  }

  void Cancel(int i, const Status& s) {
    std::lock_guard<std::mutex> lock(error_mutex_);
    if (cancelled_) return;
    first_error_ = s;
    first_error_node_ = graph_.nodes[i].name;
    cancelled_ = true;
  }

  const ValidatedGraph& graph_;
  const RunParams& params_;
  const RunHooks& hooks_;
  const ExecutorConfig& exec_;
  int num_threads_ = 1, max_in_flight_ = 1, intra_op_threads_ = 1;
  CompletionTracker tracker_;
  Profiler profiler_;
  std::vector<int> is_sink_;
  std::vector<std::unique_ptr<PartCollector>> collectors_;
  std::vector<std::string> last_scene_;  // ordered nodes only; touched by their serial body
  std::vector<std::unique_ptr<Node>> instances_;

  std::vector<std::unique_ptr<flow::graph_node>> owned_;
  std::vector<std::vector<std::unique_ptr<flow::broadcast_node<Token>>>> broadcasts_;
  std::unique_ptr<flow::input_node<EmissionPtr>> source_;
  std::unique_ptr<flow::limiter_node<EmissionPtr>> limiter_;

  int64_t next_sequence_ = 0;                                       // source body is serial
  std::vector<std::pair<std::string, std::string>> never_emitted_;  // never emitted (interrupt)
  int consecutive_source_failures_ = 0;
  bool source_exhausted_ = false;  // written by the serial source body, read after the run
  bool interrupted_ = false;       // likewise
  std::atomic<bool> cancelled_{false};
  std::mutex error_mutex_, hook_mutex_;
  Status first_error_;
  std::string first_error_node_;
};

}  // namespace

RunResult RunGraph(const ValidatedGraph& graph, const RunParams& params, const RunHooks& hooks) {
  Execution execution(graph, params, hooks);
  return execution.Run();
}

}  // namespace tbp
