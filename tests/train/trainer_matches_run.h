// The trainer's batched forward against a `tbp run` of the same graph and weights, for the
// trainer's tests: what trains is what runs.
#pragma once

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <string>
#include <utility>

#include "core/npy.h"
#include "train/trainer.h"

namespace tbp::train {

// For the first `samples` samples of the train split: every head the run wrote into `run_dir`
// (activated as the nodes activate them) equals the trainer's forward within `tolerance`.
inline void ExpectTrainerMatchesRun(TrainableModel& model, ExampleSource& source, const std::string& run_dir,
                                    int samples, double tolerance) {
  model.Train(false);
  auto rows = source.SplitSamples("train", samples);
  ASSERT_TRUE(rows.ok()) << rows.status().message();
  ASSERT_EQ(rows->size(), static_cast<size_t>(samples));
  torch::NoGradGuard no_grad;
  for (nuscenes::Row row : *rows) {
    auto example = source.Load(row, AugmentationDraw());
    ASSERT_TRUE(example.ok()) << example.status().message();
    const Batch batch = Collate({*example});
    const ModelOutputs got = model.Forward(batch.inputs);
    const std::string token = batch.tokens[0];
    for (const auto& [name, trainer] :
         {std::pair<std::string, torch::Tensor>{"segmentation", torch::softmax(got.heads.segmentation[0], 1)},
          {"centerness", torch::sigmoid(got.heads.centerness[0])},
          {"offset", got.heads.offset[0]},
          {"flow", got.heads.flow[0]},
          {"hdmap", torch::sigmoid(got.hdmap_logits[0])}}) {
      StatusOr<NpyArray> file = ReadNpyArray(run_dir + "/" + token + "/" + name + ".npy");
      ASSERT_TRUE(file.ok()) << file.status().message();
      ASSERT_EQ(file->header.shape, trainer.sizes().vec()) << name;
      const torch::Tensor in_graph = torch::from_blob(file->bytes.data(), file->header.shape, torch::kFloat).clone();
      EXPECT_LT((in_graph - trainer).abs().max().item<double>(), tolerance) << name << " of sample " << token;
    }
  }
}

}  // namespace tbp::train
