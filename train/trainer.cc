#include "train/trainer.h"

#include <c10/util/Exception.h>
#include <oneapi/tbb/parallel_pipeline.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <thread>

#include <google/protobuf/text_format.h>

#include "core/distributed/sync_batch_norm.h"
#include "model/checkpoint.h"

namespace tbp::train {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) { return std::chrono::duration<double>(Clock::now() - since).count(); }

// splitmix64: independent streams from (seed, a, b) without correlated std::mt19937 seeds.
uint64_t Mix(uint64_t seed, uint64_t a, uint64_t b = 0) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ull * (a + 1) + 0xBF58476D1CE4E5B9ull * (b + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

std::vector<nuscenes::Row> EpochOrder(const std::vector<nuscenes::Row>& samples, int64_t seed, int epoch) {
  std::vector<nuscenes::Row> order = samples;
  std::mt19937_64 rng(Mix(static_cast<uint64_t>(seed), static_cast<uint64_t>(epoch), 17));
  // Fisher-Yates by hand: std::shuffle's draws are not specified by the standard.
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng() % i]);
  return order;
}

double LearningRateFactor(const OptimizerOptions& o, int64_t step, int64_t total_steps) {
  if (o.warmup_steps() > 0 && step < o.warmup_steps()) return static_cast<double>(step + 1) / o.warmup_steps();
  const double span = std::max<int64_t>(1, total_steps - o.warmup_steps());
  const double progress = std::clamp((step - o.warmup_steps()) / span, 0.0, 1.0);
  return o.min_lr_ratio() + (1.0 - o.min_lr_ratio()) * 0.5 * (1.0 + std::cos(M_PI * progress));
}

void Accumulate(LossValues* sum, const LossTerms& t, const torch::Tensor& total, int64_t samples) {
  auto v = [&](const torch::Tensor& x) { return x.defined() ? x.item<double>() * samples : 0.0; };
  sum->total += v(total);
  sum->segmentation += v(t.segmentation);
  sum->centerness += v(t.centerness);
  sum->offset += v(t.offset);
  sum->flow += v(t.flow);
  sum->hdmap += v(t.hdmap);
  sum->samples += samples;
}

LossValues Mean(LossValues sum) {
  if (sum.samples == 0) return sum;
  const double n = static_cast<double>(sum.samples);
  for (double* x : {&sum.total, &sum.segmentation, &sum.centerness, &sum.offset, &sum.flow, &sum.hdmap}) *x /= n;
  return sum;
}

// The loss values as one tensor (for all-reduce) and back.
torch::Tensor PackLosses(const LossValues& l) {
  return torch::tensor(
      {l.total, l.segmentation, l.centerness, l.offset, l.flow, l.hdmap, static_cast<double>(l.samples)},
      torch::kDouble);
}
LossValues UnpackLosses(const torch::Tensor& t) {
  const auto v = t.accessor<double, 1>();
  LossValues l;
  l.total = v[0], l.segmentation = v[1], l.centerness = v[2], l.offset = v[3], l.flow = v[4], l.hdmap = v[5];
  l.samples = static_cast<int64_t>(std::llround(v[6]));
  return l;
}

// FNV-1a: a hash that is the same in every process and build, for the ranks' agreement check.
std::string Fingerprint(const std::string& text) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : text) h = (h ^ c) * 0x100000001b3ull;
  std::ostringstream s;
  s << std::hex << h;
  return s.str();
}

nlohmann::json LossJson(const LossValues& l) {
  return {{"loss", l.total},
          {"segmentation", l.segmentation},
          {"centerness", l.centerness},
          {"offset", l.offset},
          {"flow", l.flow},
          {"hdmap", l.hdmap}};
}

// One loaded sample on its way through the pipeline.
struct Item {
  int epoch = 0;
  int64_t position = 0;  // in the epoch's order
  nuscenes::Row row = nuscenes::kNoRow;
  uint64_t augment_seed = 0;
  TrainingExample example;
  Status status;
};

// Loads `items` with up to `prefetch` in flight and hands them to `consume` in order, on one
// thread at a time. `consume` returns false to stop early. Load errors are handed over too.
void LoadInOrder(const ExampleSource& source, std::vector<Item> items, bool augment, int prefetch,
                 const std::function<bool(Item&)>& consume) {
  size_t next = 0;
  std::atomic<bool> stop{false};
  tbb::parallel_pipeline(
      static_cast<size_t>(std::max(1, prefetch)),
      tbb::make_filter<void, Item*>(tbb::filter_mode::serial_in_order, [&](tbb::flow_control& fc) -> Item* {
        if (stop.load() || next >= items.size()) {
          fc.stop();
          return nullptr;
        }
        return &items[next++];
      }) & tbb::make_filter<Item*, Item*>(tbb::filter_mode::parallel, [&](Item* item) -> Item* {
        if (stop.load()) return item;
        try {
          StatusOr<TrainingExample> ex = source.Load(item->row, augment, item->augment_seed);
          if (ex.ok()) {
            item->example = std::move(*ex);
          } else {
            item->status = ex.status();
          }
        } catch (const std::exception& e) {
          item->status = InternalError(e.what());
        }
        return item;
      }) & tbb::make_filter<Item*, void>(tbb::filter_mode::serial_in_order, [&](Item* item) {
        if (stop.load()) return;
        if (!consume(*item)) stop.store(true);
        item->example = TrainingExample();  // release the tensors as soon as they are used
      }));
}

Status SampleError(const ExampleSource& source, const Item& item) {
  return Status(item.status.code(), StrCat() << "sample '" << source.db().Str(source.db().sample(item.row).token)
                                             << "': " << item.status.message());
}

Status WriteAtomically(const std::string& path, const std::function<void(const std::string&)>& write) {
  const std::string tmp = path + ".tmp";
  try {
    write(tmp);
  } catch (const std::exception& e) {
    return InternalError(StrCat() << "cannot write " << path << ": " << e.what());
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) return InternalError(StrCat() << "cannot rename " << tmp << " to " << path << ": " << ec.message());
  return OkStatus();
}

class TrainingRun {
 public:
  explicit TrainingRun(const TrainSettings& s)
      : s_(s), o_(s.options), dist_(s.distributed ? s.distributed : dist::Distributed::Single()) {}
  StatusOr<TrainSummary> Run();

 private:
  Status Setup();
  Status Resume();
  Status Step(const std::vector<TrainingExample>& examples, int epoch);
  Status SaveState();
  Status EndEpoch(int epoch);
  // Whether TrainSettings::stop_requested asks to stop, agreed by all ranks.
  StatusOr<bool> StopRequested();
  void Log(const StepRecord& r);
  Status AgreeAcrossRanks();
  Status BroadcastModelFromRankZero();
  // Sums every parameter's gradient across ranks and divides by the world size.
  Status AverageGradients(const std::vector<torch::Tensor>& params);
  Status BroadcastBuffersFromRankZero();
  std::vector<torch::Tensor> ModelBuffers() const;  // every part's buffers, detached
  bool writes_files() const { return dist_->is_main(); }

  const TrainSettings& s_;
  const TrainOptions& o_;
  std::shared_ptr<dist::Distributed> dist_;
  std::unique_ptr<TrainableModel> model_;
  LossWeighting weighting_{nullptr};
  std::unique_ptr<torch::optim::AdamW> optimizer_;
  std::unique_ptr<ExampleSource> source_;
  std::vector<nuscenes::Row> train_samples_, val_samples_;
  int64_t step_ = 0, total_steps_ = 0, steps_per_epoch_ = 0, resumed_from_ = 0;
  int batch_size_ = 1;        // per rank
  int64_t global_batch_ = 1;  // batch_size_ x ranks
  std::ofstream log_;
  Clock::time_point last_step_end_;
  LossValues last_validation_;
  bool interrupted_ = false;
  fs::path out_;
};

Status TrainingRun::Setup() {
  TBP_RET_CHECK(o_.batch_size() >= 1, "batch_size must be >= 1, got " << o_.batch_size());
  TBP_RET_CHECK(o_.epochs() >= 1 || o_.max_steps() > 0, "epochs must be >= 1 (or max_steps > 0)");
  batch_size_ = o_.batch_size();
  global_batch_ = static_cast<int64_t>(batch_size_) * dist_->world_size();
  at::set_num_threads(o_.threads() > 0 ? o_.threads()
                                       : static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
  out_ = s_.out;
  std::error_code ec;
  fs::create_directories(out_, ec);
  TBP_RET_CHECK(!ec, "cannot create " << out_.string() << ": " << ec.message());

  // Across ranks only rank 0 reads the starting weights: the broadcast below gives them to all.
  // The nodes open on them as `tbp run --checkpoint` does (else seeded, or torchvision's where
  // the graph's backbone names a file).
  const bool reads_init = !s_.init_checkpoint.empty() && !s_.resume && dist_->is_main();
  TBP_ASSIGN_OR_RETURN(model_, TrainableModel::Create(s_.graph, reads_init ? s_.init_checkpoint : ""));
  weighting_ = LossWeighting(o_.loss().uncertainty_weighting(), o_.loss().hdmap_weight());

  TBP_ASSIGN_OR_RETURN(std::shared_ptr<nuscenes::Database> db,
                       nuscenes::Database::Load(fs::absolute(s_.dataroot).string(), s_.version));
  source_ = std::make_unique<ExampleSource>(db, model_->spec(), o_.augmentation());
  TBP_ASSIGN_OR_RETURN(train_samples_, source_->SplitSamples(s_.split, o_.max_samples()));
  TBP_RET_CHECK(static_cast<int64_t>(train_samples_.size()) >= global_batch_,
                "split '" << s_.split << "' has " << train_samples_.size() << " samples with a full window of "
                          << model_->spec().frames << " past and " << model_->spec().future_frames
                          << " future frames, fewer than one batch of " << global_batch_
                          << (dist_->distributed() ? " (batch_size x ranks)" : ""));
  if (!o_.val_split().empty()) {
    TBP_ASSIGN_OR_RETURN(val_samples_, source_->SplitSamples(o_.val_split(), o_.val_max_samples()));
  }

  steps_per_epoch_ = static_cast<int64_t>(train_samples_.size()) / global_batch_;
  total_steps_ = steps_per_epoch_ * std::max(1, o_.epochs());
  if (o_.max_steps() > 0)
    total_steps_ = o_.epochs() >= 1 ? std::min<int64_t>(total_steps_, o_.max_steps()) : o_.max_steps();

  const OptimizerOptions& opt = o_.optimizer();
  auto group_options = [&](double lr) {
    auto options = std::make_unique<torch::optim::AdamWOptions>(lr);
    options->betas({opt.beta1(), opt.beta2()}).weight_decay(opt.weight_decay());
    return options;
  };
  std::vector<torch::Tensor> others = model_->OtherParameters();
  for (const torch::Tensor& p : weighting_->parameters()) others.push_back(p);
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(model_->BackboneParameters(), group_options(opt.learning_rate() * opt.backbone_lr_multiplier()));
  groups.emplace_back(others, group_options(opt.learning_rate()));
  optimizer_ = std::make_unique<torch::optim::AdamW>(groups, torch::optim::AdamWOptions(opt.learning_rate()));
  if (dist_->distributed()) {
    TBP_RETURN_IF_ERROR(AgreeAcrossRanks());
    TBP_RETURN_IF_ERROR(BroadcastModelFromRankZero());
  }
  return OkStatus();
}

Status TrainingRun::AgreeAcrossRanks() {
  std::string graph, options;
  // Plugins by file name: machines may install the same build under different folders.
  GraphConfig portable = s_.graph;
  for (auto& plugin : *portable.mutable_plugin()) plugin.set_path(fs::path(plugin.path()).filename().string());
  google::protobuf::TextFormat::PrintToString(portable, &graph);
  google::protobuf::TextFormat::PrintToString(o_, &options);
  std::string split;
  for (const auto* rows : {&train_samples_, &val_samples_}) {
    for (nuscenes::Row row : *rows) split.append(source_->db().Str(source_->db().sample(row).token)).push_back('\n');
    split.push_back('|');
  }
  const std::vector<std::pair<std::string, std::string>> parts = {
      {"graph", Fingerprint(graph)}, {"train options", Fingerprint(options)}, {"dataset split", Fingerprint(split)}};
  std::string mine;
  for (const auto& [name, hash] : parts) mine += name + "=" + hash + ";";
  TBP_ASSIGN_OR_RETURN(std::vector<std::string> all, dist_->AllGather("train-agreement", mine));
  // Every rank has read every value before any rank leaves (rank 0's exit takes the store).
  TBP_RETURN_IF_ERROR(dist_->Barrier("agreement barrier"));
  for (int r = 1; r < dist_->world_size(); ++r) {
    if (all[r] == all[0]) continue;
    for (const auto& [name, hash] : parts) {
      const std::string key = name + "=";
      auto value_in = [&](const std::string& s) {
        const size_t at = s.find(key);
        return at == std::string::npos ? std::string("?")
                                       : s.substr(at + key.size(), s.find(';', at) - at - key.size());
      };
      if (value_in(all[r]) != value_in(all[0])) {
        return InvalidArgumentError(
            StrCat() << "rank " << r << "'s " << name << (name == "train options" ? " differ" : " differs")
                     << " from rank 0's (hash " << value_in(all[r]) << " vs " << value_in(all[0])
                     << "): every rank must run the same command on the same data");
      }
    }
  }
  return OkStatus();
}

std::vector<torch::Tensor> TrainingRun::ModelBuffers() const {
  std::vector<torch::Tensor> buffers;
  for (const auto& [part, module] : model_->Parts()) {
    for (const torch::Tensor& b : module->buffers()) buffers.push_back(b.detach());
  }
  return buffers;
}

Status TrainingRun::BroadcastModelFromRankZero() {
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> state = ModelBuffers();
  for (const auto& [part, module] : model_->Parts()) {
    for (const torch::Tensor& p : module->parameters()) state.push_back(p.detach());
  }
  for (const torch::Tensor& p : weighting_->parameters()) state.push_back(p.detach());
  return dist_->Broadcast(state, 0, "broadcast of rank 0's initial weights");
}

Status TrainingRun::AverageGradients(const std::vector<torch::Tensor>& params) {
  if (!dist_->distributed()) return OkStatus();
  torch::NoGradGuard no_grad;
  // Frozen parameters (requires_grad off, e.g. the backbone's first stages) take no part. A
  // trainable one that this step did not reach on some rank contributes zeros there; one no
  // rank reached keeps an undefined gradient, so that AdamW skips it as on one process.
  std::vector<torch::Tensor> trainable;
  for (const torch::Tensor& p : params) {
    if (p.requires_grad()) trainable.push_back(p);
  }
  torch::Tensor reached = torch::zeros({static_cast<int64_t>(trainable.size())}, torch::kLong);
  for (size_t i = 0; i < trainable.size(); ++i)
    reached[static_cast<int64_t>(i)] = trainable[i].grad().defined() ? 1 : 0;
  TBP_RETURN_IF_ERROR(dist_->AllReduceSum(reached, "gradient presence all-reduce"));
  std::vector<torch::Tensor> owners, grads;
  for (size_t i = 0; i < trainable.size(); ++i) {
    if (reached[static_cast<int64_t>(i)].item<int64_t>() == 0) continue;
    if (!trainable[i].grad().defined()) trainable[i].mutable_grad() = torch::zeros_like(trainable[i]);
    owners.push_back(trainable[i]);
    grads.push_back(trainable[i].grad());
  }
  const int64_t bucket_limit = std::max<int64_t>(1, int64_t{o_.gradient_bucket_mb()} * (1 << 20) / 4);
  size_t begin = 0;
  while (begin < grads.size()) {
    size_t end = begin;
    int64_t elements = 0;
    while (end < grads.size() && (end == begin || elements + grads[end].numel() <= bucket_limit))
      elements += grads[end++].numel();
    std::vector<torch::Tensor> flat_parts;
    for (size_t i = begin; i < end; ++i) flat_parts.push_back(grads[i].reshape({-1}));
    torch::Tensor bucket = torch::cat(flat_parts);
    TBP_RETURN_IF_ERROR(dist_->AllReduceSum(bucket, "gradient all-reduce"));
    bucket.div_(dist_->world_size());
    int64_t offset = 0;
    for (size_t i = begin; i < end; ++i) {
      const int64_t n = grads[i].numel();
      grads[i].copy_(bucket.slice(0, offset, offset + n).view_as(grads[i]));
      offset += n;
    }
    begin = end;
  }
  return OkStatus();
}

Status TrainingRun::BroadcastBuffersFromRankZero() {
  // Without synchronised batch norm each rank's running statistics follow its own samples;
  // like DDP (broadcast_buffers), every step starts from rank 0's, the ones that are saved.
  if (!dist_->distributed() || o_.sync_batch_norm()) return OkStatus();
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> buffers = ModelBuffers();
  return dist_->Broadcast(buffers, 0, "broadcast of rank 0's buffers");
}

StatusOr<bool> TrainingRun::StopRequested() {
  if (!s_.stop_requested) return false;
  const bool here = s_.stop_requested();
  if (!dist_->distributed()) return here;
  // A signal reaches the ranks at different steps: they stop together at the first step
  // after any of them saw it, so that no rank waits in a collective for one that left.
  torch::Tensor any = torch::full({1}, here ? 1 : 0, torch::kLong);
  TBP_RETURN_IF_ERROR(dist_->AllReduceSum(any, "stop-request all-reduce"));
  return any.item<int64_t>() > 0;
}

Status TrainingRun::SaveState() {
  if (!writes_files()) return OkStatus();
  TBP_RETURN_IF_ERROR(stages::WriteCheckpoint((out_ / "checkpoint.pt").string(), model_->Parts()));
  return WriteAtomically((out_ / "train_state.pt").string(), [&](const std::string& tmp) {
    torch::serialize::OutputArchive archive;
    for (const auto& [part, module] : model_->Parts()) {
      torch::serialize::OutputArchive sub;
      module->save(sub);
      archive.write("model." + part, sub);
    }
    torch::serialize::OutputArchive weights, optimizer;
    weighting_->save(weights);
    optimizer_->save(optimizer);
    archive.write("loss_weighting", weights);
    archive.write("optimizer", optimizer);
    archive.write("step", torch::tensor(step_, torch::kLong));
    archive.write("batch_size", torch::tensor(global_batch_, torch::kLong));  // the global batch
    archive.write("seed", torch::tensor(o_.seed(), torch::kLong));
    archive.write("samples", torch::tensor(static_cast<int64_t>(train_samples_.size()), torch::kLong));
    archive.save_to(tmp);
  });
}

Status TrainingRun::Resume() {
  const std::string path = (out_ / "train_state.pt").string();
  // Rank 0 reads the state and sends it to every rank ('+' then the bytes, or '-' then why
  // not), so the other machines need no copy of the run folder.
  std::string state;
  if (dist_->is_main()) {
    if (!fs::exists(path)) {
      state = StrCat() << "-"
                       << "--resume: " << path << " does not exist (no earlier run in " << out_.string() << ")";
    } else if (std::ifstream in(path, std::ios::binary); !in) {
      state = StrCat() << "-"
                       << "--resume: cannot read " << path;
    } else {
      std::ostringstream bytes;
      bytes << in.rdbuf();
      state = "+" + bytes.str();
    }
  }
  TBP_RETURN_IF_ERROR(dist_->BroadcastBytes(&state, 0, "broadcast of rank 0's train_state.pt"));
  TBP_RET_CHECK(!state.empty() && state[0] == '+',
                (state.empty() ? std::string("--resume: rank 0 sent no state") : state.substr(1)));
  try {
    torch::serialize::InputArchive archive;
    archive.load_from(state.data() + 1, state.size() - 1);
    auto read_int = [&](const char* key) {
      torch::Tensor t;
      archive.read(key, t);
      return t.item<int64_t>();
    };
    for (auto [key, expected] : {std::pair{"batch_size", global_batch_}, std::pair{"seed", o_.seed()},
                                 std::pair{"samples", static_cast<int64_t>(train_samples_.size())}}) {
      const int64_t saved = read_int(key);
      const std::string what = std::string(key) == "batch_size" ? "global batch (batch_size x ranks)" : key;
      TBP_RET_CHECK(saved == expected, "--resume: " << path << " was written with " << what << " " << saved
                                                    << ", this run has " << expected
                                                    << "; a resumed run must use the same options");
    }
    for (const auto& [part, module] : model_->Parts()) {
      torch::serialize::InputArchive sub;
      archive.read("model." + part, sub);
      const_cast<torch::nn::Module*>(module)->load(sub);
    }
    torch::serialize::InputArchive weights, optimizer;
    archive.read("loss_weighting", weights);
    weighting_->load(weights);
    archive.read("optimizer", optimizer);
    optimizer_->load(optimizer);
    step_ = read_int("step");
  } catch (const c10::Error& e) {
    return DataLossError(StrCat() << "--resume: cannot read " << path << ": " << e.what_without_backtrace());
  }
  resumed_from_ = step_;
  if (!writes_files()) return OkStatus();
  // Steps after the saved one are replayed, so their log lines go.
  const fs::path log_path = out_ / "train_log.jsonl";
  std::vector<std::string> kept;
  if (std::ifstream in(log_path); in) {
    for (std::string line; std::getline(in, line);) {
      if (line.empty()) continue;
      const auto j = nlohmann::json::parse(line, nullptr, false);
      if (!j.is_discarded() && j.value("step", int64_t{0}) <= step_) kept.push_back(line);
    }
  }
  std::ofstream rewrite(log_path, std::ios::trunc);
  for (const std::string& line : kept) rewrite << line << "\n";
  return OkStatus();
}

void TrainingRun::Log(const StepRecord& r) {
  nlohmann::json j = LossJson(r.loss);
  j["step"] = r.step;
  j["epoch"] = r.epoch;
  j["lr"] = r.learning_rate;
  j["grad_norm"] = r.grad_norm;
  j["step_s"] = r.step_seconds;
  j["data_wait_s"] = r.data_wait_seconds;
  if (dist_->distributed()) j["allreduce_s"] = r.allreduce_seconds;
  j["samples_per_s"] = r.samples_per_second;
  log_ << j.dump() << "\n";
  log_.flush();
}

Status TrainingRun::Step(const std::vector<TrainingExample>& examples, int epoch) {
  const auto start = Clock::now();
  const double data_wait = std::chrono::duration<double>(start - last_step_end_).count();
  // Rank 0 draws what it drew before ranks existed; the others draw their own streams.
  torch::manual_seed(Mix(static_cast<uint64_t>(o_.seed()), static_cast<uint64_t>(step_), 3 + 7 * dist_->rank()) >> 1);
  const Batch batch = Collate(examples);
  TBP_RETURN_IF_ERROR(BroadcastBuffersFromRankZero());
  model_->Train(true);
  const ModelOutputs outputs = model_->Forward(batch.inputs);
  ValidPixelNormaliser normaliser;
  if (dist_->distributed()) {
    normaliser = [this](int64_t local) {
      torch::Tensor count = torch::full({1}, local, torch::kLong);
      dist::ThrowIfError(dist_->AllReduceSum(count, "valid-pixel count all-reduce"));
      return static_cast<double>(count.item<int64_t>()) / dist_->world_size();
    };
  }
  const LossTerms terms = ComputeLossTerms(outputs, batch, o_.loss(), normaliser);
  const torch::Tensor total = weighting_->forward(terms);
  // The global batch's mean losses, on every rank: a non-finite loss stops all ranks alike.
  LossValues losses;
  Accumulate(&losses, terms, total, static_cast<int64_t>(examples.size()));
  torch::Tensor packed = PackLosses(losses);
  TBP_RETURN_IF_ERROR(dist_->AllReduceSum(packed, "loss all-reduce"));
  losses = Mean(UnpackLosses(packed));
  TBP_RET_CHECK(std::isfinite(losses.total), "step " << step_ + 1 << ": the loss is not finite (" << losses.total
                                                     << ") on samples " << batch.tokens.front() << "..."
                                                     << (dist_->distributed() ? " (or another rank's)" : ""));
  optimizer_->zero_grad();
  total.backward();
  std::vector<torch::Tensor> params;
  for (auto& group : optimizer_->param_groups()) {
    for (auto& p : group.params()) params.push_back(p);
  }
  const auto reduce_start = Clock::now();
  TBP_RETURN_IF_ERROR(AverageGradients(params));
  const double allreduce_seconds = dist_->distributed() ? Seconds(reduce_start) : 0.0;
  const double clip = o_.optimizer().grad_clip_norm();
  const double grad_norm =
      torch::nn::utils::clip_grad_norm_(params, clip > 0 ? clip : std::numeric_limits<double>::infinity());
  const double factor = LearningRateFactor(o_.optimizer(), step_, total_steps_);
  const double base = o_.optimizer().learning_rate();
  auto& groups = optimizer_->param_groups();
  static_cast<torch::optim::AdamWOptions&>(groups[0].options())
      .lr(base * o_.optimizer().backbone_lr_multiplier() * factor);
  static_cast<torch::optim::AdamWOptions&>(groups[1].options()).lr(base * factor);
  optimizer_->step();
  ++step_;

  StepRecord r;
  r.step = step_;
  r.total_steps = total_steps_;
  r.epoch = epoch;
  r.loss = losses;
  r.learning_rate = base * factor;
  r.grad_norm = grad_norm;
  r.step_seconds = Seconds(start);
  r.data_wait_seconds = data_wait;
  r.allreduce_seconds = allreduce_seconds;
  r.samples_per_second = static_cast<double>(global_batch_) / std::max(1e-9, r.step_seconds + data_wait);
  if (writes_files()) {
    Log(r);
    if (s_.on_step) s_.on_step(r);
  }
  last_step_end_ = Clock::now();
  return OkStatus();
}

Status TrainingRun::EndEpoch(int epoch) {
  TBP_RETURN_IF_ERROR(SaveState());
  // The epoch-end eval reads rank 0's checkpoint on every rank: it must be on disk first.
  TBP_RETURN_IF_ERROR(dist_->Barrier("checkpoint barrier"));
  EpochRecord r;
  r.epoch = epoch;
  r.step = step_;
  r.checkpoint = (out_ / "checkpoint.pt").string();
  if (!val_samples_.empty()) {
    TBP_RETURN_IF_ERROR(BroadcastBuffersFromRankZero());  // validate the model rank 0 saved
    TBP_ASSIGN_OR_RETURN(r.validation, ValidationLoss(*model_, *source_, val_samples_, o_, dist_.get()));
    r.has_validation = true;
    last_validation_ = r.validation;
    if (writes_files()) {
      nlohmann::json j = LossJson(r.validation);
      j["epoch"] = epoch;
      j["step"] = step_;
      j["samples"] = r.validation.samples;
      std::ofstream(out_ / "val_log.jsonl", std::ios::app) << j.dump() << "\n";
    }
  }
  if (s_.on_epoch_end) TBP_RETURN_IF_ERROR(s_.on_epoch_end(r));
  last_step_end_ = Clock::now();
  return OkStatus();
}

StatusOr<TrainSummary> TrainingRun::Run() {
  TBP_RETURN_IF_ERROR(Setup());
  if (s_.resume) TBP_RETURN_IF_ERROR(Resume());
  if (writes_files()) {
    log_.open(out_ / "train_log.jsonl", s_.resume ? std::ios::app : std::ios::trunc);
    TBP_RET_CHECK(log_.good(), "cannot write " << (out_ / "train_log.jsonl").string());
  }
  std::unique_ptr<dist::BatchNormSyncScope> sync_scope;
  if (dist_->distributed() && o_.sync_batch_norm()) sync_scope = std::make_unique<dist::BatchNormSyncScope>(dist_);

  // Every remaining sample visit of this rank, in order: the run is a function of the step
  // count. Global visit k belongs to rank (k mod global batch) / batch_size.
  std::vector<Item> items;
  const int64_t per_epoch = steps_per_epoch_ * global_batch_;
  std::pair<int, std::vector<nuscenes::Row>> order{-1, {}};
  for (int64_t k = step_ * global_batch_; k < total_steps_ * global_batch_; ++k) {
    if ((k % global_batch_) / batch_size_ != dist_->rank()) continue;
    const int epoch = static_cast<int>(k / per_epoch);
    const int64_t position = k % per_epoch;
    if (order.first != epoch) order = {epoch, EpochOrder(train_samples_, o_.seed(), epoch)};
    Item item;
    item.epoch = epoch;
    item.position = position;
    item.row = order.second[position];
    item.augment_seed =
        Mix(static_cast<uint64_t>(o_.seed()), static_cast<uint64_t>(epoch), static_cast<uint64_t>(position));
    items.push_back(std::move(item));
  }
  const bool augment = o_.augmentation().max_zoom() > 0 || o_.augmentation().max_bev_rotation_deg() > 0;
  Status failure;
  std::vector<TrainingExample> pending;
  if (s_.on_start && writes_files()) s_.on_start(step_, total_steps_);
  last_step_end_ = Clock::now();
  LoadInOrder(*source_, std::move(items), augment, o_.prefetch() + batch_size_, [&](Item& item) {
    if (!item.status.ok()) {
      failure = SampleError(*source_, item);
      return false;
    }
    pending.push_back(std::move(item.example));
    if (static_cast<int>(pending.size()) < batch_size_) return true;
    try {
      failure = Step(pending, item.epoch);
      pending.clear();
      if (failure.ok() && o_.checkpoint_every() > 0 && step_ % o_.checkpoint_every() == 0) failure = SaveState();
      const bool epoch_done = step_ % steps_per_epoch_ == 0;
      if (failure.ok() && (epoch_done || step_ == total_steps_)) failure = EndEpoch(item.epoch);
      if (failure.ok() && s_.stop_after_steps > 0 && step_ >= s_.stop_after_steps) {
        failure = SaveState();
        return false;
      }
      if (failure.ok()) {
        StatusOr<bool> stop = StopRequested();
        if (!stop.ok()) failure = stop.status();
        if (stop.ok() && *stop) {
          failure = SaveState();
          interrupted_ = true;
          return false;
        }
      }
    } catch (const c10::Error& e) {
      failure = InternalError(StrCat() << "step " << step_ + 1 << ": " << e.what_without_backtrace());
    } catch (const std::exception& e) {
      failure = InternalError(StrCat() << "step " << step_ + 1 << ": " << e.what());
    }
    return failure.ok();
  });
  TBP_RETURN_IF_ERROR(failure);
  if (step_ == resumed_from_) TBP_RETURN_IF_ERROR(SaveState());  // nothing left to run: still leave a checkpoint
  // Rank 0 hosts the store: the ranks leave together, after its last file is written.
  TBP_RETURN_IF_ERROR(dist_->Barrier("end-of-training barrier"));

  TrainSummary summary;
  summary.steps = step_;
  summary.resumed_from = resumed_from_;
  summary.train_samples = static_cast<int64_t>(train_samples_.size());
  summary.checkpoint = (out_ / "checkpoint.pt").string();
  summary.last_validation = last_validation_;
  summary.interrupted = interrupted_;
  return summary;
}

}  // namespace

std::vector<double> SegmentationClassWeights(const LossOptions& options) {
  if (options.segmentation_class_weight_size() == 0) return {1.0, 2.0};
  return {options.segmentation_class_weight().begin(), options.segmentation_class_weight().end()};
}

LossTerms ComputeLossTerms(const ModelOutputs& out, const Batch& batch, const LossOptions& options,
                           const ValidPixelNormaliser& normaliser) {
  LossTerms t;
  const double gamma = options.future_discount();
  t.segmentation = TopKSegmentationLoss(out.heads.segmentation, batch.segmentation, SegmentationClassWeights(options),
                                        options.top_k_ratio(), gamma);
  // The head's centerness is a logit; the graph applies the sigmoid (HeadsNode).
  t.centerness = CentreLoss(torch::sigmoid(out.heads.centerness), batch.centerness, gamma);
  t.offset = MaskedL1Loss(out.heads.offset, batch.offset, gamma, normaliser);
  t.flow = MaskedL1Loss(out.heads.flow, batch.flow, gamma, normaliser);
  t.hdmap = HdMapLoss(out.hdmap_logits, batch.hdmap);
  return t;
}

StatusOr<LossValues> ValidationLoss(TrainableModel& model, const ExampleSource& source,
                                    const std::vector<nuscenes::Row>& samples, const TrainOptions& options,
                                    dist::Distributed* group) {
  LossWeighting plain(false, options.loss().hdmap_weight());
  model.Train(false);
  LossValues sum;
  Status failure;
  const int rank = group ? group->rank() : 0, ranks = group ? group->world_size() : 1;
  std::vector<Item> items;
  for (size_t i = rank; i < samples.size(); i += ranks) {
    Item item;
    item.row = samples[i];
    items.push_back(std::move(item));
  }
  LoadInOrder(source, std::move(items), /*augment=*/false, std::max(1, options.prefetch()), [&](Item& item) {
    if (!item.status.ok()) {
      failure = SampleError(source, item);
      return false;
    }
    try {
      torch::NoGradGuard no_grad;
      const Batch batch = Collate({item.example});
      const LossTerms terms = ComputeLossTerms(model.Forward(batch.inputs), batch, options.loss());
      Accumulate(&sum, terms, plain->forward(terms), 1);
    } catch (const c10::Error& e) {
      failure = InternalError(StrCat() << "validation on sample '" << item.example.token
                                       << "': " << e.what_without_backtrace());
    }
    return failure.ok();
  });
  model.Train(true);
  TBP_RETURN_IF_ERROR(failure);
  if (group != nullptr && group->distributed()) {
    torch::Tensor packed = PackLosses(sum);
    TBP_RETURN_IF_ERROR(group->AllReduceSum(packed, "validation-loss all-reduce"));
    sum = UnpackLosses(packed);
  }
  return Mean(sum);
}

StatusOr<TrainSummary> Train(const TrainSettings& settings) {
  try {
    TrainingRun run(settings);
    return run.Run();
  } catch (const c10::Error& e) {
    return InternalError(StrCat() << "training: " << e.what_without_backtrace());
  }
}

}  // namespace tbp::train
