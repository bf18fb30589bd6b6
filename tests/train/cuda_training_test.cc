// Training on a GPU, for the CUDA configuration on a machine with one (tests/train/CMakeLists.txt
// registers it there only, labelled gpu): a seeded model's losses on cuda are the CPU's within
// TF32 tolerance; a run trains on cuda; a checkpoint a GPU run wrote loads on the CPU and back
// with equal tensors; a train_state.pt written on cuda resumes on the CPU, and one written on
// the CPU resumes on cuda (the files hold host tensors; trainer.h "Device").
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <filesystem>

#include "core/graph_config.h"
#include "model/backbone/state_dict_io.h"
#include "model/checkpoint.h"
#include "stages/stages.h"
#include "tests/train/test_world.h"
#include "train/batch_device.h"
#include "train/trainer.h"

namespace tbp::train {
namespace {

namespace fs = std::filesystem;

const c10::Device kCpu(c10::DeviceType::CPU);
const c10::Device kCuda(c10::DeviceType::CUDA, 0);

class CudaTrainingTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    stages::LinkBuiltinStages();
    root_ = new std::string(ScratchDir("tbp_cuda_training_world"));
    GenerateTestWorld(*root_, /*scenes=*/4, /*samples_per_scene=*/10, /*seed=*/5);  // as tbp_trainer_tests
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
  }

  static GraphConfig TinyGraph(const std::string& device) {
    GraphSources sources;
    sources.graph_path = std::string(TBP_SOURCE_DIR) + "/configs/tbp_former_tiny.pbtxt";
    sources.overlay_paths.push_back(std::string(TBP_SOURCE_DIR) + "/configs/ablations/temporal_identity.pbtxt");
    sources.plugin_dirs.push_back(TBP_PLUGIN_DIR);
    StatusOr<GraphConfig> config = ResolveGraph(sources);
    EXPECT_TRUE(config.ok()) << config.status().message();
    config->mutable_executor()->set_device(device);
    return *config;
  }

  static TrainSettings Settings(const std::string& name, const std::string& device) {
    TrainSettings s;
    s.graph = TinyGraph(device);
    s.options.set_epochs(1);
    s.options.set_batch_size(1);
    s.options.set_threads(1);
    s.options.set_prefetch(2);
    s.options.set_max_steps(4);
    s.options.mutable_optimizer()->set_learning_rate(1e-3);
    s.dataroot = *root_;
    s.version = "v1.0-mini";
    s.split = "train";
    s.out = ScratchDir("tbp_cuda_training_" + name);
    fs::remove_all(s.out);
    return s;
  }

  static std::unique_ptr<TrainableModel> Model(const std::string& checkpoint, c10::Device device) {
    auto model = TrainableModel::Create(TinyGraph(device.str()), checkpoint, device);
    EXPECT_TRUE(model.ok()) << model.status().message();
    return model.ok() ? std::move(*model) : nullptr;
  }

  static Batch OneBatch(const TrainableModel& model) {
    auto db = nuscenes::Database::Load(*root_, "v1.0-mini");
    EXPECT_TRUE(db.ok()) << db.status().message();
    ExampleSource source(std::shared_ptr<const nuscenes::Database>(std::move(*db)), model.spec(), {});
    auto rows = source.SplitSamples("train", 2);
    EXPECT_TRUE(rows.ok() && rows->size() == 2u);
    std::vector<TrainingExample> examples;
    for (nuscenes::Row row : *rows) examples.push_back(*source.Load(row, AugmentationDraw()));
    return Collate(examples);
  }

  // Every tensor of every part of `a` equals `b`'s, on the host.
  static void ExpectSameTensors(const TrainableModel& a, const TrainableModel& b) {
    const model::CheckpointParts pa = a.Parts(), pb = b.Parts();
    ASSERT_EQ(pa.size(), pb.size());
    int64_t compared = 0;
    for (size_t i = 0; i < pa.size(); ++i) {
      const model::NamedTensors ta = model::ModuleStateDict(*pa[i].second), tb = model::ModuleStateDict(*pb[i].second);
      ASSERT_EQ(ta.size(), tb.size()) << pa[i].first;
      for (size_t k = 0; k < ta.size(); ++k) {
        EXPECT_TRUE(torch::equal(ta[k].second.cpu(), tb[k].second.cpu())) << pa[i].first << "." << ta[k].first;
        ++compared;
      }
    }
    EXPECT_GT(compared, 50);
  }

  static std::string* root_;
};
std::string* CudaTrainingTest::root_ = nullptr;

TEST_F(CudaTrainingTest, TheModelIsOnTheGpuAndItsLossesAreTheCpusWithinTf32Tolerance) {
  auto cpu = Model("", kCpu);
  auto gpu = Model("", kCuda);
  ASSERT_TRUE(cpu && gpu);
  for (const torch::Tensor& p : gpu->OtherParameters()) ASSERT_TRUE(p.is_cuda());
  for (const torch::Tensor& p : gpu->BackboneParameters()) ASSERT_TRUE(p.is_cuda());
  ExpectSameTensors(*cpu, *gpu);  // seeded alike
  cpu->Train(false);
  gpu->Train(false);
  Batch on_cpu = OneBatch(*cpu), on_gpu = on_cpu;
  MoveBatchToDevice(&on_gpu, kCuda);
  EXPECT_TRUE(on_gpu.inputs.images.is_cuda() && on_gpu.segmentation.is_cuda() && on_gpu.hdmap.is_cuda());
  torch::NoGradGuard no_grad;
  const LossOptions options;
  const LossTerms a = ComputeLossTerms(cpu->Forward(on_cpu.inputs), on_cpu, options);
  const LossTerms b = ComputeLossTerms(gpu->Forward(on_gpu.inputs), on_gpu, options);
  ASSERT_TRUE(b.segmentation.is_cuda());
  for (const auto& [name, x, y] : {std::tuple{"segmentation", a.segmentation, b.segmentation},
                                   {"centerness", a.centerness, b.centerness},
                                   {"offset", a.offset, b.offset},
                                   {"flow", a.flow, b.flow},
                                   {"hdmap", a.hdmap, b.hdmap}}) {
    const double want = x.item<double>(), got = y.item<double>();
    // cuDNN's convolutions may use TF32 on the GPU: agreement to about 1e-3, not bit for bit.
    EXPECT_NEAR(got, want, 2e-2 * std::max(1.0, std::abs(want))) << name;
  }
}

TEST_F(CudaTrainingTest, ACheckpointWrittenOnTheGpuLoadsOnTheCpuAndBack) {
  auto gpu = Model("", kCuda);
  ASSERT_TRUE(gpu);
  {
    // Move the weights off their seeds, so that a load that did nothing would show.
    torch::NoGradGuard no_grad;
    for (torch::Tensor& p : gpu->OtherParameters()) p.add_(0.25);
  }
  const std::string dir = ScratchDir("tbp_cuda_checkpoint");
  fs::create_directories(dir);
  ASSERT_TRUE(model::WriteCheckpoint(dir + "/from_gpu.pt", gpu->Parts()).ok());
  auto file = model::ReadStateDictFile(dir + "/from_gpu.pt");
  ASSERT_TRUE(file.ok()) << file.status().message();
  for (const auto& [name, tensor] : *file) EXPECT_TRUE(tensor.is_cpu()) << name;
  auto cpu = Model(dir + "/from_gpu.pt", kCpu);
  ASSERT_TRUE(cpu);
  ExpectSameTensors(*gpu, *cpu);
  ASSERT_TRUE(model::WriteCheckpoint(dir + "/from_cpu.pt", cpu->Parts()).ok());
  auto back = Model(dir + "/from_cpu.pt", kCuda);
  ASSERT_TRUE(back);
  for (const torch::Tensor& p : back->OtherParameters()) ASSERT_TRUE(p.is_cuda());
  ExpectSameTensors(*gpu, *back);
  fs::remove_all(dir);
}

TEST_F(CudaTrainingTest, AStateWrittenOnTheGpuResumesOnTheCpu) {
  TrainSettings s = Settings("gpu_then_cpu", "cuda");
  s.stop_after_steps = 2;
  auto first = Train(s);
  ASSERT_TRUE(first.ok()) << first.status().message();
  EXPECT_EQ(first->steps, 2);
  auto file = model::ReadStateDictFile(first->checkpoint);
  ASSERT_TRUE(file.ok()) << file.status().message();
  for (const auto& [name, tensor] : *file) EXPECT_TRUE(tensor.is_cpu()) << name;
  TrainSettings resumed = s;
  resumed.graph = TinyGraph("cpu");
  resumed.stop_after_steps = 0;
  resumed.resume = true;
  auto second = Train(resumed);
  ASSERT_TRUE(second.ok()) << second.status().message();
  EXPECT_EQ(second->resumed_from, 2);
  EXPECT_EQ(second->steps, 4);
  fs::remove_all(s.out);
}

TEST_F(CudaTrainingTest, AStateWrittenOnTheCpuResumesOnTheGpu) {
  TrainSettings s = Settings("cpu_then_gpu", "cpu");
  s.stop_after_steps = 2;
  auto first = Train(s);
  ASSERT_TRUE(first.ok()) << first.status().message();
  TrainSettings resumed = s;
  resumed.graph = TinyGraph("cuda");
  resumed.stop_after_steps = 0;
  resumed.resume = true;
  int64_t logged = 0;
  bool finite = true;
  resumed.on_step = [&](const StepRecord& r) {
    ++logged;
    finite = finite && std::isfinite(r.loss.total) && std::isfinite(r.grad_norm);
  };
  auto second = Train(resumed);
  ASSERT_TRUE(second.ok()) << second.status().message();
  EXPECT_EQ(second->steps, 4);
  EXPECT_EQ(logged, 2);
  EXPECT_TRUE(finite);
  fs::remove_all(s.out);
}

}  // namespace
}  // namespace tbp::train
