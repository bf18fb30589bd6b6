// The trainer's collectives across ranks (train/rank_sync.h).
#include "train/rank_sync.h"

#include <google/protobuf/text_format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <utility>

namespace tbp::train {
namespace {

namespace fs = std::filesystem;

using NamedHashes = std::vector<std::pair<std::string, std::string>>;

// FNV-1a: a hash that is the same in every process and build, for the ranks' agreement check.
std::string Fingerprint(const std::string& text) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : text) h = (h ^ c) * 0x100000001b3ull;
  std::ostringstream s;
  s << std::hex << h;
  return s.str();
}

NamedHashes IdentityHashes(const RunIdentity& identity) {
  std::string graph, options;
  // Plugins by file name: machines may install the same build under different folders.
  GraphConfig portable = identity.graph;
  for (auto& plugin : *portable.mutable_plugin()) plugin.set_path(fs::path(plugin.path()).filename().string());
  google::protobuf::TextFormat::PrintToString(portable, &graph);
  google::protobuf::TextFormat::PrintToString(identity.options, &options);
  std::string split;
  const nuscenes::Database& db = identity.source.db();
  for (const auto* rows : {&identity.train_samples, &identity.val_samples}) {
    for (nuscenes::Row row : *rows) split.append(db.Str(db.sample(row).token)).push_back('\n');
    split.push_back('|');
  }
  return {
      {"graph", Fingerprint(graph)}, {"train options", Fingerprint(options)}, {"dataset split", Fingerprint(split)}};
}

// The first part in which a rank's "name=hash;..." differs from rank 0's.
Status FindDisagreement(const std::vector<std::string>& all, const NamedHashes& parts, int world_size) {
  for (int r = 1; r < world_size; ++r) {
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

std::vector<torch::Tensor> ModelBuffers(const TrainableModel& model) {  // every part's, detached
  std::vector<torch::Tensor> buffers;
  for (const auto& [part, module] : model.Parts()) {
    for (const torch::Tensor& b : module->buffers()) buffers.push_back(b.detach());
  }
  return buffers;
}

// The gradients of the trainable parameters some rank's step reached, each defined: zeros
// where this rank's step did not reach it. Frozen parameters (requires_grad off, e.g. the
// backbone's first stages) take no part; one no rank reached keeps an undefined gradient, so
// that AdamW skips it as on one process.
StatusOr<std::vector<torch::Tensor>> ReachedGradients(dist::Distributed& ranks,
                                                      const std::vector<torch::Tensor>& params) {
  std::vector<torch::Tensor> trainable;
  for (const torch::Tensor& p : params) {
    if (p.requires_grad()) trainable.push_back(p);
  }
  torch::Tensor reached = torch::zeros({static_cast<int64_t>(trainable.size())}, torch::kLong);
  for (size_t i = 0; i < trainable.size(); ++i)
    reached[static_cast<int64_t>(i)] = trainable[i].grad().defined() ? 1 : 0;
  TBP_RETURN_IF_ERROR(ranks.AllReduceSum(reached, "gradient presence all-reduce"));
  std::vector<torch::Tensor> grads;
  for (size_t i = 0; i < trainable.size(); ++i) {
    if (reached[static_cast<int64_t>(i)].item<int64_t>() == 0) continue;
    if (!trainable[i].grad().defined()) trainable[i].mutable_grad() = torch::zeros_like(trainable[i]);
    grads.push_back(trainable[i].grad());
  }
  return grads;
}

// Averages grads[begin, end) as one flat all-reduce.
Status AverageBucket(dist::Distributed& ranks, const std::vector<torch::Tensor>& grads, size_t begin, size_t end) {
  std::vector<torch::Tensor> flat_parts;
  for (size_t i = begin; i < end; ++i) flat_parts.push_back(grads[i].reshape({-1}));
  torch::Tensor bucket = torch::cat(flat_parts);
  TBP_RETURN_IF_ERROR(ranks.AllReduceSum(bucket, "gradient all-reduce"));
  bucket.div_(ranks.world_size());
  int64_t offset = 0;
  for (size_t i = begin; i < end; ++i) {
    const int64_t n = grads[i].numel();
    grads[i].copy_(bucket.slice(0, offset, offset + n).view_as(grads[i]));
    offset += n;
  }
  return OkStatus();
}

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

}  // namespace

Status AgreeAcrossRanks(dist::Distributed& ranks, const RunIdentity& identity) {
  const NamedHashes parts = IdentityHashes(identity);
  std::string mine;
  for (const auto& [name, hash] : parts) mine += name + "=" + hash + ";";
  TBP_ASSIGN_OR_RETURN(std::vector<std::string> all, ranks.AllGather("train-agreement", mine));
  // Every rank has read every value before any rank leaves (rank 0's exit takes the store).
  TBP_RETURN_IF_ERROR(ranks.Barrier("agreement barrier"));
  return FindDisagreement(all, parts, ranks.world_size());
}

Status BroadcastModelFromRankZero(dist::Distributed& ranks, const TrainableModel& model, LossWeighting& weighting) {
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> state = ModelBuffers(model);
  for (const auto& [part, module] : model.Parts()) {
    for (const torch::Tensor& p : module->parameters()) state.push_back(p.detach());
  }
  for (const torch::Tensor& p : weighting->parameters()) state.push_back(p.detach());
  return ranks.Broadcast(state, 0, "broadcast of rank 0's initial weights");
}

Status BroadcastBuffersFromRankZero(dist::Distributed& ranks, const TrainableModel& model, bool sync_batch_norm) {
  // Without synchronised batch norm each rank's running statistics follow its own samples;
  // like DDP (broadcast_buffers), every step starts from rank 0's, the ones that are saved.
  if (!ranks.distributed() || sync_batch_norm) return OkStatus();
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> buffers = ModelBuffers(model);
  return ranks.Broadcast(buffers, 0, "broadcast of rank 0's buffers");
}

Status AverageGradients(dist::Distributed& ranks, const std::vector<torch::Tensor>& params, int bucket_mb) {
  if (!ranks.distributed()) return OkStatus();
  torch::NoGradGuard no_grad;
  TBP_ASSIGN_OR_RETURN(const std::vector<torch::Tensor> grads, ReachedGradients(ranks, params));
  const int64_t bucket_limit = std::max<int64_t>(1, int64_t{bucket_mb} * (1 << 20) / 4);
  size_t begin = 0;
  while (begin < grads.size()) {
    size_t end = begin;
    int64_t elements = 0;
    while (end < grads.size() && (end == begin || elements + grads[end].numel() <= bucket_limit))
      elements += grads[end++].numel();
    TBP_RETURN_IF_ERROR(AverageBucket(ranks, grads, begin, end));
    begin = end;
  }
  return OkStatus();
}

Status AllReduceLossSums(dist::Distributed& ranks, LossValues* sum, const std::string& what) {
  torch::Tensor packed = PackLosses(*sum);
  TBP_RETURN_IF_ERROR(ranks.AllReduceSum(packed, what));
  *sum = UnpackLosses(packed);
  return OkStatus();
}

ValidPixelNormaliser GlobalValidPixelNormaliser(dist::Distributed& ranks) {
  return [group = &ranks](int64_t local) {
    torch::Tensor count = torch::full({1}, local, torch::kLong);
    dist::ThrowIfError(group->AllReduceSum(count, "valid-pixel count all-reduce"));
    return static_cast<double>(count.item<int64_t>()) / group->world_size();
  };
}

StatusOr<bool> AgreeToStop(dist::Distributed& ranks, bool here) {
  if (!ranks.distributed()) return here;
  // A signal reaches the ranks at different steps: they stop together at the first step
  // after any of them saw it, so that no rank waits in a collective for one that left.
  torch::Tensor any = torch::full({1}, here ? 1 : 0, torch::kLong);
  TBP_RETURN_IF_ERROR(ranks.AllReduceSum(any, "stop-request all-reduce"));
  return any.item<int64_t>() > 0;
}

}  // namespace tbp::train
