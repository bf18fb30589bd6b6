#include "core/graph_runtime.h"

#include <ATen/Context.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <mutex>
#include <thread>

#include "core/device.h"
#include "core/device_transfer.h"
#include "core/emitted_packets.h"
#include "core/flow_edges.h"
#include "core/flow_wiring.h"
#include "core/input_tensor.h"
#include "core/part_collector.h"
#include "core/port_type_check.h"
#include "core/profiler.h"
#include "core/sample_completion.h"
#include "core/torch_guard.h"

namespace tbp {

int64_t RunResult::failed_count() const {
  return std::count_if(samples.begin(), samples.end(), [](const SampleRecord& s) { return !s.done && !s.cancelled; });
}

int64_t RunResult::cancelled_count() const {
  return std::count_if(samples.begin(), samples.end(), [](const SampleRecord& s) { return s.cancelled; });
}

namespace {

// A source that fails this many times in a row is assumed not to advance.
constexpr int kMaxConsecutiveSourceFailures = 1000;

// One run of a graph: opens its nodes, runs every sample through the flow graph
// (core/flow_wiring.h) with the bodies below, closes the nodes and accounts for every sample.
// The bodies run on TBB workers: a node's Process, the runtime's type check of its inputs,
// the failure forwarding, and the sinks' completion tracking.
class Execution {
 public:
  Execution(const ValidatedGraph& graph, const RunParams& params, const RunHooks& hooks)
      : graph_(graph),
        params_(params),
        hooks_(hooks),
        exec_(graph.config.executor()),
        completion_(static_cast<int>(graph.sinks.size())),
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
    arena.execute([&] { result.status = OpenRunClose(); });
    result.samples = completion_.Finished();
    result.interrupted = interrupted_;
    if (interrupted_) AppendNeverEmitted(&result.samples);
    if (profiler_.enabled()) FillProfile(&result);
    return result;
  }

 private:
  static std::vector<std::string> Names(const ValidatedGraph& g, bool types) {
    std::vector<std::string> out;
    for (const auto& n : g.nodes) out.push_back(types ? n.type : n.name);
    return out;
  }

  std::string Label(int i) const { return "node '" + graph_.nodes[i].name + "' (" + graph_.nodes[i].type + ")"; }

  std::string SampleLabel(int i, const PacketMeta& meta) const {
    return StrCat() << Label(i) << " failed on sample '" << meta.sample_token() << "' (sequence " << meta.sequence()
                    << ")";
  }

  // --- the run's steps -----------------------------------------------------------------

  // Inside the arena: the run's status (Open's failure, the first error under CANCEL, a
  // stall, or Close's failure, in that order).
  Status OpenRunClose() {
    TBP_RETURN_IF_ERROR(PlaceRun());
    TBP_RETURN_IF_ERROR(OpenAll());
    if (hooks_.on_start) hooks_.on_start(instances_[graph_.source]->SizeHint());
    const int64_t start = SteadyNowNs();
    RunFlowGraph();
    profiler_.SetRunSpan(start, SteadyNowNs());
    const Status stalled = EndSamplesInFlight();
    if (interrupted_) never_emitted_ = instances_[graph_.source]->PendingSamples();  // before Close
    Status close = CloseAll();
    return cancelled_ ? first_error_ : !stalled.ok() ? stalled : close;
  }

  void RunFlowGraph() {
    FlowWiring wiring(
        graph_, max_in_flight_,
        FlowBodies{[this] { return SourceBody(); }, [this](int i, const EdgeBundle& bundle) { Body(i, bundle); },
                   [this](int i, const EdgeBundle& bundle) { return FanOutIntoOrderedNode(i, bundle); }});
    wiring_ = &wiring;
    try {
      wiring.RunToCompletion();
    } catch (const std::exception& e) {
      Cancel(graph_.source, InternalError(StrCat() << "flow graph failed: " << e.what()));
    }
    wiring_ = nullptr;
  }

  // After the flow graph: a sample still in flight was cancelled, or never reached every
  // sink; the latter is a stall when the source had not ended.
  Status EndSamplesInFlight() {
    if (cancelled_) {
      completion_.AbandonInFlight(first_error_node_, "cancelled: " + first_error_.message());
      return OkStatus();
    }
    const int64_t stuck = completion_.AbandonInFlight("",
                                                      "sample did not reach every sink: a join got fan-out parts on "
                                                      "one input and whole samples on another");
    if (source_exhausted_ || interrupted_) return OkStatus();
    return InternalError(StrCat() << "run stalled with " << stuck
                                  << " samples stuck in flight before the source ended (see manifest.jsonl)");
  }

  // The samples the source never emitted, after the last one it did.
  void AppendNeverEmitted(std::vector<SampleRecord>* samples) {
    int64_t sequence = next_sequence_;
    for (auto& [sample, scene] : never_emitted_) {
      SampleRecord r;
      r.sequence = sequence++;
      r.sample_token = std::move(sample);
      r.scene_token = std::move(scene);
      r.cancelled = true;
      r.reason = "cancelled: the run was interrupted before it started";
      samples->push_back(std::move(r));
    }
  }

  void FillProfile(RunResult* result) {
    result->profile = profiler_.Summarize();
    result->profile.set_graph_name(graph_.config.name());
    result->profile.set_samples_done(static_cast<int64_t>(result->samples.size()) - result->failed_count() -
                                     result->cancelled_count());
    result->profile.set_samples_failed(result->failed_count());
    result->profile.set_num_threads(num_threads_);
    result->profile.set_intra_op_threads(intra_op_threads_);
    result->profile.set_max_in_flight(max_in_flight_);
    result->profile.set_device(device_.str());
    result->profile.set_precision(Precision_Name(exec_.precision()));
    if (device_.is_cuda()) result->profile.set_peak_device_memory_bytes(PeakDeviceMemoryBytes(device_));
    if (graph_.config.profiler().trace()) result->trace_json = profiler_.TraceJson();
  }

  // The run's device, resolved again (BuildGraph checked the text; the GPUs a process sees
  // cannot change in between, but a graph may be run long after it was built) and handed to
  // every node's Open through the run's parameters.
  Status PlaceRun() {
    TBP_ASSIGN_OR_RETURN(device_, ResolveDevice(exec_.device()));
    params_.values[kRunDeviceParam] = device_.str();
    // A node's latency on a GPU is its kernels', not their launches': the profiler waits for
    // the device after each Process (docs/engine.md, "Latency on a GPU").
    synchronize_after_process_ = device_.is_cuda() && graph_.config.profiler().enabled();
    // BuildGraph refuses BF16 anywhere but on a CUDA device.
    autocast_ = device_.is_cuda() && exec_.precision() == BF16;
    if (device_.is_cuda()) ResetPeakDeviceMemory(device_);
    // On a GPU, deterministic also means cuDNN's deterministic algorithms, picked without
    // autotuning (process-wide settings; docs/gpu.md says what stays non-deterministic).
    if (device_.is_cuda() && exec_.deterministic()) {
      at::globalContext().setDeterministicCuDNN(true);
      at::globalContext().setBenchmarkCuDNN(false);
    }
    return OkStatus();
  }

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

  // --- the source's body (serial) ------------------------------------------------------

  // The next sample's emission, or null to stop the source.
  EmissionPtr SourceBody() {
    const int i = graph_.source;
    if (cancelled_) return nullptr;
    if (hooks_.stop_requested && hooks_.stop_requested()) {
      interrupted_ = true;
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
      return nullptr;
    }
    ++next_sequence_;
    ctx.mutable_meta().set_sequence(meta.sequence());
    ctx.mutable_meta().set_ingest_ns(start);
    ctx.mutable_meta().set_part(0);
    ctx.mutable_meta().set_num_parts(1);
    completion_.Register(meta.sequence(), ctx.meta(), start);
    auto emission = std::make_shared<Emission>();
    if (s.ok()) s = StampEmitted(graph_.nodes[i].contract, ctx.meta(), &ctx.emitted());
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
        return nullptr;
      }
      emission->ports = FailurePacketsOf(i, ctx.meta(), s);
    }
    profiler_.RecordProcess(i, start, end, start, meta.sequence(), ctx.meta().sample_token());
    return emission;
  }

  // --- a node's body -------------------------------------------------------------------

  // One bundle at node `i`: gathers a fan-out's parts first when the node asks for it, runs
  // the node unless an input carries a failure (which it forwards instead), and sends the
  // result on, or, at a sink, reports the arrival.
  void Body(int i, const EdgeBundle& bundle) {
    if (cancelled_) return;
    const BuiltNode& b = graph_.nodes[i];
    int64_t ready = 0;
    for (const EdgeToken& t : bundle) ready = std::max(ready, t.ready_ns);

    std::vector<EdgeBundle> parts;
    PacketMeta meta = bundle[0].packet->meta;
    if (b.contract.gathers_parts()) {
      auto all = collectors_[i]->Add(bundle);
      if (!all) return;  // more parts of this sample to come
      parts = std::move(*all);
      meta.set_part(0);
      meta.set_num_parts(1);
    }
    const PacketFailure* failure = FirstFailure(parts.empty() ? std::vector<EdgeBundle>{bundle} : parts);

    const int64_t start = SteadyNowNs();
    PortPackets outputs;
    Status status;
    const bool processed = failure == nullptr;
    if (processed) status = Invoke(i, bundle, parts, meta, &outputs);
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
      outputs = FailurePacketsOf(i, meta, status);
    } else if (failure != nullptr) {
      outputs = FailurePackets(b.contract.outputs().size(), meta, *failure);
    }
    if (processed) profiler_.RecordProcess(i, start, end, ready, meta.sequence(), meta.sample_token());

    if (is_sink_[i] >= 0) {
      ArriveAtSink(i, meta, failure, status);
      return;
    }
    wiring_->Publish(i, outputs);
  }

  static const PacketFailure* FirstFailure(const std::vector<EdgeBundle>& parts) {
    for (const EdgeBundle& part : parts) {
      for (const EdgeToken& t : part) {
        if (t.packet->failed()) return t.packet->failure.get();
      }
    }
    return nullptr;
  }

  // Runs the node's Process (and Reset at a scene change) and checks what it emitted.
  Status Invoke(int i, const EdgeBundle& bundle, const std::vector<EdgeBundle>& parts, const PacketMeta& meta,
                PortPackets* outputs) {
    const BuiltNode& b = graph_.nodes[i];
    if (b.contract.ordered() && !last_scene_[i].empty() && last_scene_[i] != meta.scene_token()) {
      TBP_RETURN_IF_ERROR(RunGuarded(Label(i) + " Reset", exec_.inference_mode(), intra_op_threads_,
                                     [&] { return instances_[i]->Reset(); }));
    }
    std::unique_ptr<ProcessContext> ctx;
    std::vector<std::vector<PacketPtr>> per_port(b.contract.inputs().size());
    if (b.contract.gathers_parts()) {
      for (const EdgeBundle& part : parts) {
        for (size_t p = 0; p < part.size(); ++p) per_port[p].push_back(part[p].packet);
      }
    } else {
      for (size_t p = 0; p < bundle.size(); ++p) per_port[p].push_back(bundle[p].packet);
    }
    // The node reads what its ports declare without checking it again.
    TBP_RETURN_IF_ERROR(CheckInputTensors(b.contract, b.input_types, per_port, kExecutorComputeDtype, device_));
    if (b.contract.gathers_parts()) {
      ctx = std::make_unique<ProcessContext>(&b.name, &b.contract, std::move(per_port), meta);
    } else {
      std::vector<PacketPtr> inputs;
      for (const std::vector<PacketPtr>& port : per_port) inputs.push_back(port.front());
      ctx = std::make_unique<ProcessContext>(&b.name, &b.contract, std::move(inputs), meta);
    }
    TBP_RETURN_IF_ERROR(RunGuarded(
        Label(i) + " Process", exec_.inference_mode(), intra_op_threads_, [&] { return instances_[i]->Process(*ctx); },
        autocast_));
    if (autocast_) PromoteReducedFloats(&ctx->emitted());
    if (synchronize_after_process_) SynchronizeDevice(device_);
    TBP_RETURN_IF_ERROR(StampEmitted(b.contract, meta, &ctx->emitted()));
    *outputs = std::move(ctx->emitted());
    return OkStatus();
  }

  // The whole-sample failure that replaces a fan-out reaching ordered node `i`.
  EdgeBundle FanOutIntoOrderedNode(int i, const EdgeBundle& bundle) {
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
    EdgeBundle out = bundle;
    for (EdgeToken& t : out) t.packet = failed;
    return out;
  }

  PortPackets FailurePacketsOf(int i, const PacketMeta& meta, const Status& s) const {
    return FailurePackets(graph_.nodes[i].contract.outputs().size(), meta,
                          PacketFailure{graph_.nodes[i].name, s.ToString()});
  }

  // --- the sinks -----------------------------------------------------------------------

  // A part of a sample reached sink `i`, carrying the failure it arrived with or the sink's
  // own; when that completes the sample, the source may emit another.
  void ArriveAtSink(int i, const PacketMeta& meta, const PacketFailure* failure, const Status& status) {
    const PacketFailure* reason = failure;
    PacketFailure own;
    if (!status.ok()) {
      own = {graph_.nodes[i].name, status.ToString()};
      reason = &own;
    }
    auto record = completion_.Arrive(meta.sequence(), is_sink_[i], meta.num_parts(), reason);
    if (record) SampleFinished(*record);
  }

  void SampleFinished(const SampleRecord& record) {
    profiler_.RecordSampleLatency(static_cast<int64_t>(record.latency_ms * 1e6));
    if (hooks_.on_sample_done) {
      std::lock_guard<std::mutex> lock(hook_mutex_);
      hooks_.on_sample_done(record);
    }
    wiring_->ReleaseInFlightSlot();
  }

  void Cancel(int i, const Status& s) {
    std::lock_guard<std::mutex> lock(error_mutex_);
    if (cancelled_) return;
    first_error_ = s;
    first_error_node_ = graph_.nodes[i].name;
    cancelled_ = true;
  }

  const ValidatedGraph& graph_;
  RunParams params_;  // the caller's, with the run's device (PlaceRun)
  const RunHooks& hooks_;
  const ExecutorConfig& exec_;
  int num_threads_ = 1, max_in_flight_ = 1, intra_op_threads_ = 1;
  c10::Device device_{c10::DeviceType::CPU};
  bool synchronize_after_process_ = false;
  bool autocast_ = false;  // executor.precision BF16 on a CUDA device
  SampleCompletion completion_;
  Profiler profiler_;
  std::vector<int> is_sink_;
  std::vector<std::unique_ptr<PartCollector>> collectors_;
  std::vector<std::string> last_scene_;  // ordered nodes only; touched by their serial body
  std::vector<std::unique_ptr<Node>> instances_;
  FlowWiring* wiring_ = nullptr;  // during RunFlowGraph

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
