// Tests of model/backbone: torchvision parity (builds torchvision ResNets with Debian's
// /usr/bin/python3), FPN parity against a functional Python reference, load errors, shapes,
// freezing.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/npy_tensor.h"
#include "model/backbone/fpn.h"
#include "model/backbone/resnet.h"
#include "model/backbone/resnet_fpn.h"
#include "model/backbone/state_dict_io.h"

namespace tbp::model {
namespace {

namespace fs = std::filesystem;

// Debian's interpreter with python3-torch 1.13 and python3-torchvision 0.14 (not the first
// python3 on PATH, which may be a virtualenv without torch).
constexpr const char* kPython = "/usr/bin/python3";

fs::path MakeTempDir(const std::string& name) {
  fs::path dir = fs::path(testing::TempDir()) / ("tbp_backbone_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Writes `script` to dir/name and runs it with `args`; returns the exit status.
int RunPython(const fs::path& dir, const std::string& name, const std::string& script, const std::string& args) {
  const fs::path file = dir / name;
  std::ofstream(file) << script;
  const std::string cmd =
      std::string(kPython) + " " + file.string() + " " + args + " > " + (dir / (name + ".log")).string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  if (rc != 0) {
    std::ifstream log(dir / (name + ".log"));
    std::cerr << "python log:\n" << std::string(std::istreambuf_iterator<char>(log), {});
  }
  return rc;
}

torch::Tensor MustRead(const fs::path& p) {
  auto t = ReadNpy(p.string());
  EXPECT_TRUE(t.ok()) << t.status();
  return t.ok() ? *t : torch::Tensor();
}

// Relative max error: max|a-b| / max(1, max|b|). The parity criterion is <= 1e-4.
double RelMaxError(const torch::Tensor& a, const torch::Tensor& b) {
  const double diff = (a - b).abs().max().item<double>();
  const double scale = std::max(1.0, b.abs().max().item<double>());
  return diff / scale;
}

// Builds torchvision.models.resnet<depth>() with a fixed seed, randomises every BatchNorm's
// affine parameters and running statistics (so each buffer matters), saves the state_dict
// exactly as users do, and the C2..C5 outputs for a fixed input in eval mode.
constexpr const char* kTorchvisionScript = R"PY(
import collections
import sys
import numpy as np
import torch
import torchvision
out, depth = sys.argv[1], int(sys.argv[2])
torch.manual_seed(0)
m = getattr(torchvision.models, 'resnet%d' % depth)()
g = torch.Generator().manual_seed(1)
with torch.no_grad():
    for mod in m.modules():
        if isinstance(mod, torch.nn.BatchNorm2d):
            mod.weight.uniform_(0.5, 1.5, generator=g)
            mod.bias.normal_(0.0, 0.1, generator=g)
            mod.running_mean.normal_(0.0, 0.1, generator=g)
            mod.running_var.uniform_(0.5, 1.5, generator=g)
            mod.num_batches_tracked.fill_(7)
m.eval()
x = torch.randn(2, 3, 64, 96, generator=g)
sd = m.state_dict()
# What the C++ side reads (state_dict_io.h): a dict without the `_metadata` attribute.
torch.save(dict(sd), out + '/sd.pt')
torch.save(collections.OrderedDict(sd), out + '/sd_od.pt')
# OrderedDicts (as returned, with `_metadata`, or fresh): LibTorch 1.13 cannot unpickle them.
torch.save(sd, out + '/sd_raw.pt')
torch.save(sd, out + '/sd_legacy.pt', _use_new_zipfile_serialization=False)
with torch.no_grad():
    y = m.maxpool(m.relu(m.bn1(m.conv1(x))))
    np.save(out + '/input.npy', x.numpy())
    for i, layer in enumerate([m.layer1, m.layer2, m.layer3, m.layer4]):
        y = layer(y)
        np.save(out + '/c%d.npy' % (i + 2), y.numpy())
)PY";

void CheckTorchvisionParity(int depth) {
  const fs::path dir = MakeTempDir("tv" + std::to_string(depth));
  ASSERT_EQ(RunPython(dir, "make_resnet.py", kTorchvisionScript, dir.string() + " " + std::to_string(depth)), 0)
      << "the torchvision script failed (needs " << kPython << " with torch + torchvision)";

  ResNetOptions options;
  options.depth = depth;
  options.out_indices = {0, 1, 2, 3};
  ResNet model(options);
  Status s = LoadTorchvisionResNet(*model, (dir / "sd.pt").string());
  ASSERT_TRUE(s.ok()) << s;
  // Buffers are loaded, not only parameters.
  EXPECT_EQ(model->bn1->num_batches_tracked.item<int64_t>(), 7);
  model->eval();

  const torch::Tensor x = MustRead(dir / "input.npy");
  torch::NoGradGuard no_grad;
  const auto stages = model->forward(x);
  ASSERT_EQ(stages.size(), 4u);
  for (int i = 0; i < 4; ++i) {
    const torch::Tensor ref = MustRead(dir / ("c" + std::to_string(i + 2) + ".npy"));
    ASSERT_TRUE(stages[i].sizes().equals(ref.sizes()))
        << "C" << i + 2 << " " << stages[i].sizes() << " vs " << ref.sizes();
    const double err = RelMaxError(stages[i], ref);
    std::cout << "resnet" << depth << " C" << i + 2 << ": max|ref| " << ref.abs().max().item<double>()
              << ", max abs diff " << (stages[i] - ref).abs().max().item<double>() << ", relative " << err << "\n";
    EXPECT_LE(err, 1e-4) << "resnet" << depth << " C" << i + 2;
  }

  if (depth == 18) {
    // Any OrderedDict (the raw state_dict with `_metadata`, or a fresh one) and the legacy
    // (non-zip) format are refused with a hint saying how to save instead; the module is
    // left as it was.
    ResNet other(options);
    const torch::Tensor before = other->conv1->weight.clone();
    for (const char* file : {"sd_raw.pt", "sd_od.pt"}) {
      Status st = LoadTorchvisionResNet(*other, (dir / file).string());
      EXPECT_FALSE(st.ok()) << file;
      EXPECT_NE(st.message().find("torch.save(dict(model.state_dict())"), std::string::npos) << st;
    }
    EXPECT_TRUE(torch::equal(other->conv1->weight, before));
    Status legacy = LoadTorchvisionResNet(*other, (dir / "sd_legacy.pt").string());
    EXPECT_FALSE(legacy.ok());
    EXPECT_NE(legacy.message().find("zip"), std::string::npos) << legacy;
  }
  fs::remove_all(dir);
}

TEST(BackboneTest, TorchvisionResNet18Parity) { CheckTorchvisionParity(18); }
TEST(BackboneTest, TorchvisionResNet50Parity) { CheckTorchvisionParity(50); }

// The FPN against a functional re-statement of mmdet's FPN.forward in Python, fed the
// weights and inputs C++ wrote (which also proves torch.load reads WriteStateDictFile).
constexpr const char* kFpnScript = R"PY(
import sys
import numpy as np
import torch
import torch.nn.functional as F
out = sys.argv[1]
sd = torch.load(out + '/fpn.pt')
feats = [torch.from_numpy(np.load(out + '/in%d.npy' % i)) for i in range(3)]
num_outs = 5
lat = [F.conv2d(f, sd['lateral_convs.%d.conv.weight' % i], sd['lateral_convs.%d.conv.bias' % i])
       for i, f in enumerate(feats)]
for i in range(len(lat) - 1, 0, -1):
    lat[i - 1] = lat[i - 1] + F.interpolate(lat[i], size=lat[i - 1].shape[2:], mode='nearest')
outs = [F.conv2d(l, sd['fpn_convs.%d.conv.weight' % i], sd['fpn_convs.%d.conv.bias' % i], padding=1)
        for i, l in enumerate(lat)]
for j in range(len(feats), num_outs):
    src = outs[-1] if j == len(feats) else F.relu(outs[-1])
    outs.append(F.conv2d(src, sd['fpn_convs.%d.conv.weight' % j], sd['fpn_convs.%d.conv.bias' % j],
                         stride=2, padding=1))
for i, o in enumerate(outs):
    np.save(out + '/p%d.npy' % i, o.numpy())
)PY";

TEST(BackboneTest, FpnMatchesPythonReference) {
  const fs::path dir = MakeTempDir("fpn");
  torch::manual_seed(3);
  FpnOptions options;
  options.in_channels = {8, 16, 32};
  options.out_channels = 12;
  options.num_outs = 5;  // two extra convs: the second one sees a ReLU
  Fpn fpn(options);
  ASSERT_TRUE(WriteStateDictFile((dir / "fpn.pt").string(), ModuleStateDict(*fpn)).ok());
  // Odd sizes so that the nearest upsampling is by size, not by an exact factor of 2.
  std::vector<torch::Tensor> feats = {torch::randn({2, 8, 15, 19}), torch::randn({2, 16, 8, 10}),
                                      torch::randn({2, 32, 4, 5})};
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(WriteNpy((dir / ("in" + std::to_string(i) + ".npy")).string(), feats[i]).ok());
  }
  ASSERT_EQ(RunPython(dir, "fpn_ref.py", kFpnScript, dir.string()), 0);
  torch::NoGradGuard no_grad;
  const auto outs = fpn->forward(feats);
  ASSERT_EQ(outs.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    const torch::Tensor ref = MustRead(dir / ("p" + std::to_string(i) + ".npy"));
    ASSERT_TRUE(outs[i].sizes().equals(ref.sizes())) << i << ": " << outs[i].sizes();
    EXPECT_LE(RelMaxError(outs[i], ref), 1e-5) << "level " << i;
  }
  fs::remove_all(dir);
}

TEST(BackboneTest, LoadReportsEveryBadTensorByName) {
  const fs::path dir = MakeTempDir("load");
  ResNetOptions options;
  options.depth = 18;
  ResNet source(options), target(options);
  NamedTensors sd;
  for (auto& [name, t] : ModuleStateDict(*source)) {
    if (name == "layer1.0.bn1.running_var") continue;  // missing
    if (name == "layer2.0.conv1.weight") {
      sd.emplace_back(name, torch::zeros({128, 64, 1, 1}));  // wrong shape
      continue;
    }
    sd.emplace_back(name, t);
  }
  sd.emplace_back("layer9.0.conv1.weight", torch::zeros({3}));  // unexpected
  ASSERT_TRUE(WriteStateDictFile((dir / "bad.pt").string(), sd).ok());
  auto read = ReadStateDictFile((dir / "bad.pt").string());
  ASSERT_TRUE(read.ok()) << read.status();
  ASSERT_EQ(read->size(), sd.size());

  const torch::Tensor before = target->conv1->weight.clone();
  Status s = LoadStateDict(*target, *read);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  for (const char* name : {"missing: layer1.0.bn1.running_var", "unexpected: layer9.0.conv1.weight",
                           "layer2.0.conv1.weight (file [128, 64, 1, 1] vs module [128, 64, 3, 3])"}) {
    EXPECT_NE(s.message().find(name), std::string::npos) << name << " not in: " << s.message();
  }
  // Nothing is copied when anything is wrong.
  EXPECT_TRUE(torch::equal(target->conv1->weight, before));

  // The intact dict round-trips through the file and loads; a missing file is NotFound.
  ASSERT_TRUE(WriteStateDictFile((dir / "good.pt").string(), ModuleStateDict(*source)).ok());
  auto good = ReadStateDictFile((dir / "good.pt").string());
  ASSERT_TRUE(good.ok()) << good.status();
  ASSERT_TRUE(LoadStateDict(*target, *good).ok());
  EXPECT_TRUE(torch::equal(target->conv1->weight, source->conv1->weight));
  EXPECT_TRUE(torch::equal(target->layer4->named_buffers()["1.bn2.running_var"],
                           source->layer4->named_buffers()["1.bn2.running_var"]));
  EXPECT_EQ(ReadStateDictFile((dir / "none.pt").string()).status().code(), StatusCode::kNotFound);
  fs::remove_all(dir);
}

TEST(BackboneTest, NamesAreTorchvisions) {
  ResNetOptions options;
  options.depth = 50;
  ResNet model(options);
  auto params = model->named_parameters();
  auto buffers = model->named_buffers();
  for (const char* p : {"conv1.weight", "bn1.weight", "bn1.bias", "layer1.0.conv3.weight",
                        "layer1.0.downsample.0.weight", "layer1.0.downsample.1.bias", "layer4.2.bn3.weight"}) {
    EXPECT_TRUE(params.contains(p)) << p;
  }
  for (const char* b : {"bn1.running_mean", "bn1.running_var", "bn1.num_batches_tracked", "layer3.5.bn2.running_var"}) {
    EXPECT_TRUE(buffers.contains(b)) << b;
  }
  EXPECT_FALSE(params.contains("layer1.1.downsample.0.weight"));
  // torchvision's resnet50 has 161 parameters (fc.weight and fc.bias among them) and 159
  // buffers; ours has no fc.
  EXPECT_EQ(params.size(), 159u);
  EXPECT_EQ(buffers.size(), 159u);
}

TEST(BackboneTest, PaperShapesR101At224x480) {
  ResNetFpnOptions options;  // paper: R101, C3..C5, 256, 4 levels
  ResNetFpn model(options);
  model->eval();
  torch::NoGradGuard no_grad;
  const auto c = model->img_backbone->forward(torch::randn({1, 3, 224, 480}));
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c[0].sizes(), (std::vector<int64_t>{1, 512, 28, 60}));
  EXPECT_EQ(c[1].sizes(), (std::vector<int64_t>{1, 1024, 14, 30}));
  EXPECT_EQ(c[2].sizes(), (std::vector<int64_t>{1, 2048, 7, 15}));
  const auto p = model->img_neck->forward(c);
  ASSERT_EQ(p.size(), 4u);
  EXPECT_EQ(p[0].sizes(), (std::vector<int64_t>{1, 256, 28, 60}));
  EXPECT_EQ(p[1].sizes(), (std::vector<int64_t>{1, 256, 14, 30}));
  EXPECT_EQ(p[2].sizes(), (std::vector<int64_t>{1, 256, 7, 15}));
  EXPECT_EQ(p[3].sizes(), (std::vector<int64_t>{1, 256, 4, 8}));
  int64_t tokens = 0;
  for (const auto& t : p) tokens += t.size(2) * t.size(3);
  EXPECT_EQ(tokens, 2237);  // docs/model.md
}

TEST(BackboneTest, TinyShapesR18At64x128) {
  ResNetFpnOptions options;
  options.depth = 18;
  options.stage_indices = {1, 2};
  options.out_channels = 32;
  options.num_levels = 2;
  ResNetFpn model(options);
  model->eval();
  torch::NoGradGuard no_grad;
  const auto p = model->forward(torch::randn({2, 3, 64, 128}));
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(p[0].sizes(), (std::vector<int64_t>{2, 32, 8, 16}));
  EXPECT_EQ(p[1].sizes(), (std::vector<int64_t>{2, 32, 4, 8}));
  EXPECT_EQ(model->img_neck->fpn_convs->size(), 2u);
}

TEST(BackboneTest, FrozenStagesAndNormEval) {
  ResNetOptions options;
  options.depth = 18;
  options.frozen_stages = 1;
  options.norm_eval = true;
  ResNet model(options);
  model->train();
  for (const auto& p : model->named_parameters()) {
    const bool frozen =
        p.key().rfind("conv1.", 0) == 0 || p.key().rfind("bn1.", 0) == 0 || p.key().rfind("layer1.", 0) == 0;
    EXPECT_EQ(p.value().requires_grad(), !frozen) << p.key();
  }
  int norms = 0;
  for (const auto& m : model->modules(false)) {
    if (m->as<tbp::dist::SyncableBatchNormImpl>()) {
      EXPECT_FALSE(m->is_training());
      ++norms;
    }
  }
  EXPECT_EQ(norms, 20) << "ResNet-18 has 20 batch norms: the loop must find them";
  EXPECT_TRUE(model->layer2->is_training());
  const torch::Tensor mean = model->layer3->named_buffers()["0.bn1.running_mean"].clone();
  model->forward(torch::randn({2, 3, 64, 64}) * 3 + 1);
  EXPECT_TRUE(torch::equal(model->layer3->named_buffers()["0.bn1.running_mean"], mean));

  ResNetOptions plain;
  plain.depth = 18;
  ResNet free_model(plain);
  free_model->train();
  EXPECT_TRUE(free_model->conv1->weight.requires_grad());
  EXPECT_TRUE(free_model->bn1->is_training());
}

}  // namespace
}  // namespace tbp::model
