// Train: TrainingRun runs a training job as named steps (setup, resume, step, after the step,
// epoch end) and keeps the run's state between them. The details live in their own units: the
// loader (train/batch_loader.h), the seeds (train/seed_streams.h), the ranks' collectives
// (train/rank_sync.h), the resumable .pt files (train/training_state_io.h), the logs
// (train/training_log.h), the losses (train/batch_losses.h) and validation
// (train/validation_loss.h).
#include "train/trainer.h"

#include <c10/util/Exception.h>
#include <torch/cuda.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <thread>

#include "core/device.h"
#include "core/distributed/rank_device.h"
#include "core/distributed/sync_batch_norm.h"
#include "train/batch_device.h"
#include "train/batch_loader.h"
#include "train/rank_sync.h"
#include "train/seed_streams.h"
#include "train/training_log.h"
#include "train/training_state_io.h"

namespace tbp::train {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) { return std::chrono::duration<double>(Clock::now() - since).count(); }

double LearningRateFactor(const OptimizerOptions& o, int64_t step, int64_t total_steps) {
  if (o.warmup_steps() > 0 && step < o.warmup_steps()) return static_cast<double>(step + 1) / o.warmup_steps();
  const double span = std::max<int64_t>(1, total_steps - o.warmup_steps());
  const double progress = std::clamp((step - o.warmup_steps()) / span, 0.0, 1.0);
  return o.min_lr_ratio() + (1.0 - o.min_lr_ratio()) * 0.5 * (1.0 + std::cos(M_PI * progress));
}

// A step's forward pass, kept until the step ends.
struct ForwardPass {
  Batch batch;
  ModelOutputs outputs;
  LossTerms terms;
  torch::Tensor total;  // the weighted loss the step differentiates
  LossValues losses;    // the global batch's means
};

// One call of Train: the model, optimiser, samples and counters its steps share.
class TrainingRun {
 public:
  explicit TrainingRun(const TrainSettings& s)
      : s_(s), o_(s.options), dist_(s.distributed ? s.distributed : dist::Distributed::Single()) {}
  StatusOr<TrainSummary> Run();

 private:
  // Setup, in order: options and out/, the device, the model, the splits, the schedule, the
  // optimiser.
  Status Setup();
  Status ConfigureRun();
  Status PlaceOnDevice();
  Status OpenModel();
  Status LoadSamples();
  void PlanSchedule();
  void BuildOptimizer();
  Status Resume();
  // One batch: the step, then what follows it; false ends training (*failure says whether it failed).
  bool TrainBatch(std::vector<TrainingExample>& batch, int epoch, Status* failure);
  // One optimiser step on this rank's share of the global batch.
  Status Step(const std::vector<TrainingExample>& examples, int epoch);
  Status ForwardLosses(const std::vector<TrainingExample>& examples, ForwardPass* pass);
  // Backward, the ranks' average and clipping; the gradient norm before clipping.
  StatusOr<double> ComputeGradients(const torch::Tensor& total, double* allreduce_seconds);
  double UpdateWeights();  // the scheduled learning rate, then AdamW; returns the rate
  // After a step: the periodic checkpoint, the epoch's end, and whether to go on.
  StatusOr<bool> AfterStep(int epoch);
  Status SaveState();
  Status EndEpoch(int epoch);
  // Whether TrainSettings::stop_requested asks to stop, agreed by all ranks.
  StatusOr<bool> StopRequested();
  TrainSummary Summary() const;
  TrainingState State() { return {model_.get(), &weighting_, optimizer_.get()}; }
  RunShape Shape() const { return {global_batch_, o_.seed(), static_cast<int64_t>(train_samples_.size())}; }
  bool writes_files() const { return dist_->is_main(); }

  const TrainSettings& s_;
  const TrainOptions& o_;
  std::shared_ptr<dist::Distributed> dist_;
  c10::Device device_{c10::DeviceType::CPU};  // this rank's
  std::unique_ptr<TrainableModel> model_;
  LossWeighting weighting_{nullptr};
  std::unique_ptr<torch::optim::AdamW> optimizer_;
  std::unique_ptr<ExampleSource> source_;
  std::vector<nuscenes::Row> train_samples_, val_samples_;
  int64_t step_ = 0, total_steps_ = 0, steps_per_epoch_ = 0, resumed_from_ = 0;
  int batch_size_ = 1;        // per rank
  int64_t global_batch_ = 1;  // batch_size_ x ranks
  StepLog log_;
  Clock::time_point last_step_end_;
  LossValues last_validation_;
  bool interrupted_ = false;
  fs::path out_;
};

Status TrainingRun::Setup() {
  TBP_RETURN_IF_ERROR(ConfigureRun());
  TBP_RETURN_IF_ERROR(PlaceOnDevice());
  TBP_RETURN_IF_ERROR(OpenModel());
  TBP_RETURN_IF_ERROR(LoadSamples());
  PlanSchedule();
  BuildOptimizer();
  if (dist_->distributed()) {
    TBP_RETURN_IF_ERROR(AgreeAcrossRanks(*dist_, {s_.graph, o_, *source_, train_samples_, val_samples_}));
    TBP_RETURN_IF_ERROR(BroadcastModelFromRankZero(*dist_, *model_, weighting_));
  }
  return OkStatus();
}

Status TrainingRun::ConfigureRun() {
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
  return OkStatus();
}

Status TrainingRun::PlaceOnDevice() {
  const std::string& text = s_.graph.executor().device();
  const StatusOr<c10::Device> resolved = ResolveDevice(text);
  // A device this build or machine cannot have: BuildGraph refuses the graph in OpenModel,
  // naming it among the graph's problems, as `tbp run` does.
  if (!resolved.ok()) return OkStatus();
  const int64_t visible = resolved->is_cuda() ? static_cast<int64_t>(torch::cuda::device_count()) : 0;
  TBP_ASSIGN_OR_RETURN(device_, dist::RankDevice(text, *resolved, dist_->environment(), visible));
  dist::MakeDeviceCurrent(device_);
  return dist_->BindDevice(device_);
}

Status TrainingRun::OpenModel() {
  // Across ranks only rank 0 reads the starting weights: the broadcast in Setup gives them to
  // all. The nodes open on them as `tbp run --checkpoint` does (else seeded, or torchvision's
  // where the graph's backbone names a file).
  const bool reads_init = !s_.init_checkpoint.empty() && !s_.resume && dist_->is_main();
  TBP_ASSIGN_OR_RETURN(model_, TrainableModel::Create(s_.graph, reads_init ? s_.init_checkpoint : "", device_));
  weighting_ = LossWeighting(o_.loss().uncertainty_weighting(), o_.loss().hdmap_weight());
  // Before BuildOptimizer, which holds these very parameters.
  if (!device_.is_cpu()) weighting_->to(device_);
  return OkStatus();
}

Status TrainingRun::LoadSamples() {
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
  return OkStatus();
}

void TrainingRun::PlanSchedule() {
  steps_per_epoch_ = static_cast<int64_t>(train_samples_.size()) / global_batch_;
  total_steps_ = steps_per_epoch_ * std::max(1, o_.epochs());
  if (o_.max_steps() > 0)
    total_steps_ = o_.epochs() >= 1 ? std::min<int64_t>(total_steps_, o_.max_steps()) : o_.max_steps();
}

void TrainingRun::BuildOptimizer() {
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
}

Status TrainingRun::Resume() {
  TBP_ASSIGN_OR_RETURN(step_, ResumeTrainingState(*dist_, out_, State(), Shape()));
  resumed_from_ = step_;
  // Steps after the saved one are replayed, so their log lines go.
  if (writes_files()) DropLoggedStepsAfter(out_, step_);
  return OkStatus();
}

StatusOr<bool> TrainingRun::StopRequested() {
  if (!s_.stop_requested) return false;
  return AgreeToStop(*dist_, s_.stop_requested());
}

Status TrainingRun::SaveState() {
  if (!writes_files()) return OkStatus();
  return SaveTrainingState(out_, State(), Shape(), step_);
}

Status TrainingRun::ForwardLosses(const std::vector<TrainingExample>& examples, ForwardPass* pass) {
  torch::manual_seed(StepSeed(o_.seed(), step_, dist_->rank()));
  pass->batch = Collate(examples);
  MoveBatchToDevice(&pass->batch, device_);
  TBP_RETURN_IF_ERROR(BroadcastBuffersFromRankZero(*dist_, *model_, o_.sync_batch_norm()));
  model_->Train(true);
  pass->outputs = model_->Forward(pass->batch.inputs);
  ValidPixelNormaliser normaliser;
  if (dist_->distributed()) normaliser = GlobalValidPixelNormaliser(*dist_);
  pass->terms = ComputeLossTerms(pass->outputs, pass->batch, o_.loss(), normaliser);
  pass->total = weighting_->forward(pass->terms);
  // The global batch's mean losses, on every rank: a non-finite loss stops all ranks alike.
  AccumulateLosses(&pass->losses, pass->terms, pass->total, static_cast<int64_t>(examples.size()));
  TBP_RETURN_IF_ERROR(AllReduceLossSums(*dist_, &pass->losses, "loss all-reduce"));
  pass->losses = MeanLosses(pass->losses);
  TBP_RET_CHECK(std::isfinite(pass->losses.total),
                "step " << step_ + 1 << ": the loss is not finite (" << pass->losses.total << ") on samples "
                        << pass->batch.tokens.front() << "..." << (dist_->distributed() ? " (or another rank's)" : ""));
  return OkStatus();
}

StatusOr<double> TrainingRun::ComputeGradients(const torch::Tensor& total, double* allreduce_seconds) {
  optimizer_->zero_grad();
  total.backward();
  std::vector<torch::Tensor> params;
  for (auto& group : optimizer_->param_groups()) {
    for (auto& p : group.params()) params.push_back(p);
  }
  const auto reduce_start = Clock::now();
  TBP_RETURN_IF_ERROR(AverageGradients(*dist_, params, o_.gradient_bucket_mb()));
  *allreduce_seconds = dist_->distributed() ? Seconds(reduce_start) : 0.0;
  const double clip = o_.optimizer().grad_clip_norm();
  return torch::nn::utils::clip_grad_norm_(params, clip > 0 ? clip : std::numeric_limits<double>::infinity());
}

double TrainingRun::UpdateWeights() {
  const double factor = LearningRateFactor(o_.optimizer(), step_, total_steps_);
  const double base = o_.optimizer().learning_rate();
  auto& groups = optimizer_->param_groups();
  static_cast<torch::optim::AdamWOptions&>(groups[0].options())
      .lr(base * o_.optimizer().backbone_lr_multiplier() * factor);
  static_cast<torch::optim::AdamWOptions&>(groups[1].options()).lr(base * factor);
  optimizer_->step();
  ++step_;
  return base * factor;
}

Status TrainingRun::Step(const std::vector<TrainingExample>& examples, int epoch) {
  const auto start = Clock::now();
  const double data_wait = std::chrono::duration<double>(start - last_step_end_).count();
  ForwardPass pass;
  TBP_RETURN_IF_ERROR(ForwardLosses(examples, &pass));
  StepRecord r;
  TBP_ASSIGN_OR_RETURN(r.grad_norm, ComputeGradients(pass.total, &r.allreduce_seconds));
  r.learning_rate = UpdateWeights();
  r.step = step_;
  r.total_steps = total_steps_;
  r.epoch = epoch;
  r.loss = pass.losses;
  r.step_seconds = Seconds(start);
  r.data_wait_seconds = data_wait;
  r.samples_per_second = static_cast<double>(global_batch_) / std::max(1e-9, r.step_seconds + data_wait);
  if (writes_files()) {
    log_.Append(r, dist_->distributed());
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
  r.device = device_.str();
  if (!val_samples_.empty()) {
    // Validate the model rank 0 saved.
    TBP_RETURN_IF_ERROR(BroadcastBuffersFromRankZero(*dist_, *model_, o_.sync_batch_norm()));
    TBP_ASSIGN_OR_RETURN(r.validation, ValidationLoss(*model_, *source_, val_samples_, o_, dist_.get()));
    r.has_validation = true;
    last_validation_ = r.validation;
    if (writes_files()) AppendValidationLog(out_, epoch, step_, r.validation);
  }
  if (s_.on_epoch_end) TBP_RETURN_IF_ERROR(s_.on_epoch_end(r));
  last_step_end_ = Clock::now();
  return OkStatus();
}

StatusOr<bool> TrainingRun::AfterStep(int epoch) {
  if (o_.checkpoint_every() > 0 && step_ % o_.checkpoint_every() == 0) TBP_RETURN_IF_ERROR(SaveState());
  if (step_ % steps_per_epoch_ == 0 || step_ == total_steps_) TBP_RETURN_IF_ERROR(EndEpoch(epoch));
  if (s_.stop_after_steps > 0 && step_ >= s_.stop_after_steps) {
    TBP_RETURN_IF_ERROR(SaveState());
    return false;
  }
  TBP_ASSIGN_OR_RETURN(const bool stop, StopRequested());
  if (!stop) return true;
  interrupted_ = true;
  TBP_RETURN_IF_ERROR(SaveState());
  return false;
}

bool TrainingRun::TrainBatch(std::vector<TrainingExample>& batch, int epoch, Status* failure) {
  // The loader hands batches over on its own threads, and a thread's current GPU is its own:
  // what LibTorch makes without naming a device (pinned staging, contexts) goes to this rank's.
  dist::MakeDeviceCurrent(device_);
  try {
    *failure = Step(batch, epoch);
    batch.clear();
    if (!failure->ok()) return false;
    StatusOr<bool> go_on = AfterStep(epoch);
    *failure = go_on.status();
    return go_on.ok() && *go_on;
  } catch (const c10::Error& e) {
    *failure = InternalError(StrCat() << "step " << step_ + 1 << ": " << e.what_without_backtrace());
  } catch (const std::exception& e) {
    *failure = InternalError(StrCat() << "step " << step_ + 1 << ": " << e.what());
  }
  return false;
}

TrainSummary TrainingRun::Summary() const {
  TrainSummary summary;
  summary.steps = step_;
  summary.resumed_from = resumed_from_;
  summary.train_samples = static_cast<int64_t>(train_samples_.size());
  summary.checkpoint = (out_ / "checkpoint.pt").string();
  summary.last_validation = last_validation_;
  summary.interrupted = interrupted_;
  return summary;
}

StatusOr<TrainSummary> TrainingRun::Run() {
  TBP_RETURN_IF_ERROR(Setup());
  if (s_.resume) TBP_RETURN_IF_ERROR(Resume());
  if (writes_files()) TBP_RETURN_IF_ERROR(log_.Open(out_, s_.resume));
  std::unique_ptr<dist::BatchNormSyncScope> sync_scope;
  if (dist_->distributed() && o_.sync_batch_norm()) sync_scope = std::make_unique<dist::BatchNormSyncScope>(dist_);

  std::vector<SampleVisit> visits = TrainingVisits(
      train_samples_, {o_.seed(), batch_size_, global_batch_, steps_per_epoch_, dist_->rank()}, step_, total_steps_);
  BatchLoading loading;
  loading.augment = o_.augmentation().max_zoom() > 0 || o_.augmentation().max_bev_rotation_deg() > 0;
  loading.prefetch = o_.prefetch() + batch_size_;
  loading.batch_size = batch_size_;
  if (s_.on_start && writes_files()) s_.on_start(step_, total_steps_);
  last_step_end_ = Clock::now();
  Status failure;
  TBP_RETURN_IF_ERROR(
      LoadBatches(*source_, std::move(visits), loading,
                  [&](std::vector<TrainingExample>& batch, int epoch) { return TrainBatch(batch, epoch, &failure); }));
  TBP_RETURN_IF_ERROR(failure);
  if (step_ == resumed_from_) TBP_RETURN_IF_ERROR(SaveState());  // nothing left to run: still leave a checkpoint
  // Rank 0 hosts the store: the ranks leave together, after its last file is written.
  TBP_RETURN_IF_ERROR(dist_->Barrier("end-of-training barrier"));
  return Summary();
}

}  // namespace

StatusOr<TrainSummary> Train(const TrainSettings& settings) {
  try {
    TrainingRun run(settings);
    return run.Run();
  } catch (const c10::Error& e) {
    return InternalError(StrCat() << "training: " << e.what_without_backtrace());
  }
}

}  // namespace tbp::train
