// LiftSplat (model/lift_splat/lift_splat.h) against a hand-worked frustum and a naive
// per-pixel, per-bin, per-channel loop; LiftSplatNode on a hand-built frame packet.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <Eigen/Geometry>

#include <cmath>
#include <vector>

#include "core/node.h"
#include "model/lift_splat/lift_splat.h"
#include "model/model_part.h"
#include "stages/lift_splat/lift_splat_node.h"

namespace tbp::stages {
namespace {

// Camera axes in the ego frame: x right = -ego y, y down = -ego z, z forward = ego x.
Eigen::Matrix3d ForwardCameraRotation() {
  Eigen::Matrix3d r;
  r << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  return r;
}

torch::Tensor ToTensor(const Eigen::Matrix4d& m) {
  torch::Tensor t = torch::empty({4, 4}, torch::kFloat);
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) t[r][c] = static_cast<float>(m(r, c));
  }
  return t;
}

Eigen::Matrix4d Rigid(const Eigen::Matrix3d& r, const Eigen::Vector3d& t) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = r;
  m.topRightCorner<3, 1>() = t;
  return m;
}

// The hand-worked setup: an 8 x 16 image, a 2 x 4 feature map (stride 4), K with f = 4 and
// the principal point at the image centre (8, 4); bins at 2, 4, 6, 8, 10 m; grid rows
// x in [0, 16), columns y in [-8, 8), 1 m cells.
model::LiftSplatConfig HandConfig() {
  model::LiftSplatConfig c;
  c.in_channels = 1;
  c.context_channels = 2;
  c.depth_min = 2.0;
  c.depth_max = 12.0;
  c.depth_step = 2.0;
  c.grid.x = {0.0, 16.0, 1.0};
  c.grid.y = {-8.0, 8.0, 1.0};
  c.z_min = -10.0;
  c.z_max = 10.0;
  c.image_height = 8;
  c.image_width = 16;
  return c;
}

torch::Tensor HandIntrinsics() {
  return torch::tensor({4.0f, 0.0f, 8.0f, 0.0f, 4.0f, 4.0f, 0.0f, 0.0f, 1.0f}).view({1, 1, 3, 3});
}

// Camera at ego (0.4, 0.3, 1.5) looking forward: cell boundaries stay clear of the points.
torch::Tensor HandCamToBev(const Eigen::Matrix3d& rotation = ForwardCameraRotation()) {
  return ToTensor(Rigid(rotation, {0.4, 0.3, 1.5})).view({1, 1, 4, 4});
}

// All depth mass on `bin` (logit 100 against 0: the rest is e^-100), context constant.
void SetHotBin(model::LiftSplatImpl& m, int bin, const std::vector<float>& context) {
  torch::NoGradGuard no_grad;
  const int64_t d = m.config().depth_bins();
  m.depth_net->weight.zero_();
  m.depth_net->bias.zero_();
  m.depth_net->bias[bin] = 100.0f;
  for (size_t ch = 0; ch < context.size(); ++ch) m.depth_net->bias[d + ch] = context[ch];
}

torch::Tensor RunHand(const model::LiftSplatConfig& config, int bin, const torch::Tensor& cam_to_bev = HandCamToBev()) {
  model::LiftSplat m(config);
  SetHotBin(*m, bin, {3.0f, -1.0f});
  torch::NoGradGuard no_grad;
  return m->forward(torch::zeros({1, 1, 1, 2, 4}), HandIntrinsics(), cam_to_bev);
}

// Expected BEV [2, X, Y] with `count` pixels in each listed cell and context (3, -1).
torch::Tensor Expected(const model::LiftSplatConfig& c, const std::vector<std::pair<int, int>>& cells, float count) {
  torch::Tensor e = torch::zeros({2, c.grid.rows(), c.grid.cols()});
  for (auto [row, col] : cells) {
    e[0][row][col] = 3.0f * count;
    e[1][row][col] = -1.0f * count;
  }
  return e;
}

TEST(LiftSplatTest, DepthBinsAndFrustumFollowTheDocumentedConventions) {
  model::LiftSplatConfig paper;  // FIERY: 2..50 step 1 -> 48 bins at 2, 3, ..., 49 m
  EXPECT_EQ(paper.depth_bins(), 48);
  model::LiftSplat m(HandConfig());
  EXPECT_TRUE(torch::equal(m->DepthCentres(), torch::tensor({2.0, 4.0, 6.0, 8.0, 10.0}, torch::kDouble)));
  EXPECT_EQ(m->depth_net->weight.sizes(), (std::vector<int64_t>{5 + 2, 1, 1, 1}));
  const torch::Tensor f = m->Frustum(2, 4);  // [D, h, w, 3] = (u d, v d, d)
  ASSERT_EQ(f.sizes(), (std::vector<int64_t>{5, 2, 4, 3}));
  // Feature pixel (r, c) sits at the centre of its 4 x 4 image patch: u = 4c + 2, v = 4r + 2.
  EXPECT_DOUBLE_EQ(f[3][1][2][0].item<double>(), 10.0 * 8.0);
  EXPECT_DOUBLE_EQ(f[3][1][2][1].item<double>(), 6.0 * 8.0);
  EXPECT_DOUBLE_EQ(f[3][1][2][2].item<double>(), 8.0);
  EXPECT_DOUBLE_EQ(f[0][0][0][0].item<double>(), 2.0 * 2.0);
}

// By hand: u = 2, 6, 10, 14 and v = 2, 6 give rays x/z = (u - 8) / 4 = -1.5, -0.5, 0.5, 1.5
// and y/z = -0.5, 0.5. At depth d the ego point is x = 0.4 + d, y = 0.3 - d (u - 8) / 4,
// z = 1.5 - d (v - 4) / 4; row floor(x), column floor(y + 8).
//   d = 2: x = 2.4 (row 2), y = 3.3, 1.3, -0.7, -2.7 (columns 11, 9, 7, 5), z = 2.5, 0.5:
//          every cell gets both image rows, 8 pixels in all.
//   d = 8: x = 8.4 (row 8), y = 12.3 (out), 4.3 (column 12), -3.7 (column 4), -11.7 (out),
//          z = 5.5, -2.5: two cells of 2 pixels, 4 pixels dropped.
TEST(LiftSplatTest, HandWorkedForwardCameraLandsInTheComputedCells) {
  const model::LiftSplatConfig c = HandConfig();
  const torch::Tensor near = RunHand(c, 0);
  ASSERT_EQ(near.sizes(), (std::vector<int64_t>{1, 2, 16, 16}));
  EXPECT_TRUE(torch::allclose(near[0], Expected(c, {{2, 11}, {2, 9}, {2, 7}, {2, 5}}, 2.0f), 1e-5, 1e-5)) << near[0][0];
  EXPECT_NEAR(near[0][0].sum().item<float>(), 8 * 3.0f, 1e-4);

  const torch::Tensor far = RunHand(c, 3);
  EXPECT_TRUE(torch::allclose(far[0], Expected(c, {{8, 12}, {8, 4}}, 2.0f), 1e-5, 1e-5)) << far[0][0];
  EXPECT_NEAR(far[0][1].sum().item<float>(), 4 * -1.0f, 1e-4);
}

TEST(LiftSplatTest, DropsPointsOutsideTheGridAndTheZRange) {
  // z_max 5: the upper image row at d = 8 (z = 5.5) goes, the lower (z = -2.5) stays.
  model::LiftSplatConfig c = HandConfig();
  c.z_max = 5.0;
  EXPECT_TRUE(torch::allclose(RunHand(c, 3)[0], Expected(c, {{8, 12}, {8, 4}}, 1.0f), 1e-5, 1e-5));
  c.z_min = -2.0;  // and now the lower one too
  EXPECT_TRUE(torch::allclose(RunHand(c, 3)[0], torch::zeros({2, 16, 16}), 1e-5, 1e-5));

  // Points 0.1 m below x_min are dropped (floor), not put into row 0 (FIERY's trunc).
  c = HandConfig();
  c.grid.x = {2.5, 18.5, 1.0};
  EXPECT_TRUE(torch::allclose(RunHand(c, 0)[0], torch::zeros({2, 16, 16}), 1e-5, 1e-5));
  c.grid.x = {2.3, 18.3, 1.0};
  EXPECT_TRUE(torch::allclose(RunHand(c, 0)[0], Expected(c, {{0, 11}, {0, 9}, {0, 7}, {0, 5}}, 2.0f), 1e-5, 1e-5));

  // x = 8.4 beyond x_max = 8 (exclusive).
  c = HandConfig();
  c.grid.x = {0.0, 8.0, 1.0};
  EXPECT_TRUE(torch::allclose(RunHand(c, 3)[0], torch::zeros({2, 8, 16}), 1e-5, 1e-5));

  // A camera looking backwards puts every point at x < 0, outside the grid.
  const Eigen::Matrix3d backwards =
      Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix() * ForwardCameraRotation();
  EXPECT_TRUE(
      torch::allclose(RunHand(HandConfig(), 0, HandCamToBev(backwards))[0], torch::zeros({2, 16, 16}), 1e-5, 1e-5));
}

struct RandomCase {
  model::LiftSplatConfig config;
  torch::Tensor feats, intrinsics, cam_to_bev;
};

RandomCase MakeRandomCase(torch::Dtype dtype = torch::kFloat) {
  torch::manual_seed(7);
  RandomCase r;
  model::LiftSplatConfig& c = r.config;
  c.in_channels = 3;
  c.context_channels = 3;
  c.depth_min = 1.0;
  c.depth_max = 5.0;
  c.depth_step = 1.0;
  c.grid.x = {-6.0, 6.0, 1.0};
  c.grid.y = {-5.0, 7.0, 0.75};
  c.z_min = -2.0;
  c.z_max = 2.0;
  c.image_height = 12;
  c.image_width = 16;
  const int64_t b = 2, n = 2;
  r.feats = torch::randn({b, n, 3, 3, 4}, dtype);
  r.intrinsics = torch::zeros({b, n, 3, 3}, dtype);
  r.cam_to_bev = torch::zeros({b, n, 4, 4}, dtype);
  for (int64_t i = 0; i < b; ++i) {
    for (int64_t j = 0; j < n; ++j) {
      const torch::Tensor u = torch::rand({6}, torch::kDouble);
      Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
      k(0, 0) = 8 + 4 * u[0].item<double>();
      k(1, 1) = 8 + 4 * u[1].item<double>();
      k(0, 2) = 7 + 2 * u[2].item<double>();
      k(1, 2) = 5 + 2 * u[3].item<double>();
      const double yaw = M_PI * j + 2.0 * u[4].item<double>() - 1.0;
      const Eigen::Matrix3d rot = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                                  Eigen::AngleAxisd(0.2 * u[5].item<double>(), Eigen::Vector3d::UnitX()) *
                                  ForwardCameraRotation();
      Eigen::Matrix4d k4 = Eigen::Matrix4d::Identity();
      k4.topLeftCorner<3, 3>() = k;
      r.intrinsics[i][j] = ToTensor(k4).slice(0, 0, 3).slice(1, 0, 3).to(dtype);
      r.cam_to_bev[i][j] = ToTensor(Rigid(rot, {0.3 * i - 0.2, 0.1 * j, 0.5})).to(dtype);
    }
  }
  return r;
}

// The module against a loop over every camera, pixel, bin and channel, with its own geometry.
TEST(LiftSplatTest, MatchesANaiveLoopOnRandomInputs) {
  RandomCase r = MakeRandomCase();
  const model::LiftSplatConfig& c = r.config;
  model::LiftSplat m(c);
  {
    torch::NoGradGuard no_grad;
    m->depth_net->bias.copy_(torch::randn_like(m->depth_net->bias));
  }
  torch::NoGradGuard no_grad;
  const torch::Tensor bev = m->forward(r.feats, r.intrinsics, r.cam_to_bev);

  const int64_t b = 2, n = 2, h = 3, w = 4, d = 4, cc = 3;
  const int rows = c.grid.rows(), cols = c.grid.cols();
  ASSERT_EQ(bev.sizes(), (std::vector<int64_t>{b, cc, rows, cols}));
  std::vector<double> ref(b * cc * rows * cols, 0.0);
  int kept = 0, dropped = 0;
  for (int64_t i = 0; i < b; ++i) {
    for (int64_t j = 0; j < n; ++j) {
      const torch::Tensor out = m->depth_net(r.feats[i][j].unsqueeze(0))[0].to(torch::kDouble);  // [D + C, h, w]
      Eigen::Matrix3d k;
      Eigen::Matrix4d e;
      for (int p = 0; p < 3; ++p) {
        for (int q = 0; q < 3; ++q) k(p, q) = r.intrinsics[i][j][p][q].item<double>();
      }
      for (int p = 0; p < 4; ++p) {
        for (int q = 0; q < 4; ++q) e(p, q) = r.cam_to_bev[i][j][p][q].item<double>();
      }
      const Eigen::Matrix3d k_inv = k.inverse();
      for (int64_t y = 0; y < h; ++y) {
        for (int64_t x = 0; x < w; ++x) {
          const double u = (x + 0.5) * 16.0 / w, v = (y + 0.5) * 12.0 / h;
          double norm = 0;
          std::vector<double> prob(d);
          for (int64_t bin = 0; bin < d; ++bin) norm += prob[bin] = std::exp(out[bin][y][x].item<double>());
          for (int64_t bin = 0; bin < d; ++bin) {
            const double depth = 1.0 + bin;
            const Eigen::Vector3d cam = k_inv * Eigen::Vector3d(u * depth, v * depth, depth);
            const Eigen::Vector4d pt = e * Eigen::Vector4d(cam.x(), cam.y(), cam.z(), 1.0);
            const int row = static_cast<int>(std::floor((pt.x() + 6.0) / 1.0));
            const int col = static_cast<int>(std::floor((pt.y() + 5.0) / 0.75));
            if (row < 0 || row >= rows || col < 0 || col >= cols || pt.z() < -2.0 || pt.z() >= 2.0) {
              ++dropped;
              continue;
            }
            ++kept;
            for (int64_t ch = 0; ch < cc; ++ch) {
              ref[((i * cc + ch) * rows + row) * cols + col] += prob[bin] / norm * out[d + ch][y][x].item<double>();
            }
          }
        }
      }
    }
  }
  EXPECT_GT(kept, 20);  // the case exercises both paths
  EXPECT_GT(dropped, 10);
  const torch::Tensor expected = torch::tensor(ref, torch::kDouble).view({b, cc, rows, cols});
  EXPECT_LT((bev.to(torch::kDouble) - expected).abs().max().item<double>(), 1e-5);
}

TEST(LiftSplatTest, GradientsReachDepthNetAndFeaturesAndMatchFiniteDifferences) {
  RandomCase r = MakeRandomCase(torch::kDouble);
  model::LiftSplat m(r.config);
  m->to(torch::kDouble);
  torch::Tensor feats = r.feats.clone().set_requires_grad(true);
  const torch::Tensor weights = torch::randn({2, 3, r.config.grid.rows(), r.config.grid.cols()}, torch::kDouble);
  auto loss_of = [&](const torch::Tensor& f) { return (m->forward(f, r.intrinsics, r.cam_to_bev) * weights).sum(); };
  loss_of(feats).backward();
  const torch::Tensor wg = m->depth_net->weight.grad(), bg = m->depth_net->bias.grad();
  ASSERT_TRUE(wg.defined() && bg.defined());
  EXPECT_GT(wg.abs().sum().item<double>(), 0.0);
  ASSERT_TRUE(feats.grad().defined());
  EXPECT_GT(feats.grad().abs().sum().item<double>(), 0.0);

  // Central differences on a depth logit's bias and a context bias.
  torch::NoGradGuard no_grad;
  const double eps = 1e-6;
  for (int64_t j : {1, 4 + 2}) {
    const double analytic = bg[j].item<double>();
    m->depth_net->bias[j] += eps;
    const double plus = loss_of(r.feats).item<double>();
    m->depth_net->bias[j] -= 2 * eps;
    const double minus = loss_of(r.feats).item<double>();
    m->depth_net->bias[j] += eps;
    EXPECT_NEAR(analytic, (plus - minus) / (2 * eps), 1e-6 * std::max(1.0, std::abs(analytic))) << "bias " << j;
    EXPECT_NE(analytic, 0.0) << "bias " << j;
  }
}

TEST(LiftSplatTest, RejectsUnusableConfigs) {
  model::LiftSplatConfig c = HandConfig();
  c.depth_max = c.depth_min;
  EXPECT_FALSE(model::ValidateLiftSplatConfig(c).ok());
  c = HandConfig();
  c.z_max = c.z_min;
  EXPECT_FALSE(model::ValidateLiftSplatConfig(c).ok());
  c = HandConfig();
  c.grid.x.max = c.grid.x.min;
  EXPECT_FALSE(model::ValidateLiftSplatConfig(c).ok());
  EXPECT_TRUE(model::ValidateLiftSplatConfig(HandConfig()).ok());
  LiftSplatOptions o;
  auto from = LiftSplatConfigFromOptions(o);  // defaults: FIERY's encoder on the 200 x 200 grid
  ASSERT_TRUE(from.ok()) << from.status();
  EXPECT_EQ(from->depth_bins(), 48);
  EXPECT_EQ(from->context_channels, 64);
  EXPECT_EQ(from->grid.rows(), 200);
  EXPECT_EQ(from->grid.cols(), 200);
}

Eigen::Quaterniond Yaw(double a) { return Eigen::Quaterniond(Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ())); }

void SetTransform(const Eigen::Vector3d& t, const Eigen::Quaterniond& q, RigidTransform* out) {
  for (int i = 0; i < 3; ++i) out->add_translation(t[i]);
  for (double v : {q.w(), q.x(), q.y(), q.z()}) out->add_rotation(v);
}

// Lidar pose: (100, 200, 1), yaw 90 degrees plus a 0.1 rad roll (dropped by YawOnly).
SampleRef HandSample() {
  SampleRef ref;
  ref.set_sample_token("s0");
  SetTransform({100, 200, 1}, Yaw(M_PI / 2) * Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX())),
               ref.mutable_lidar_ego_to_global());
  return ref;
}

// Camera 0: 0.5 m ahead of an ego that stands 1 m further along global x (ego -y) with the
// same yaw: global (101, 200.5, 1) -> minus the lidar origin (1, 0.5, 0) -> rotated by -90
// degrees: (0.5, -1, 0), rotation identity. Camera 1: the forward camera on an ego at the
// lidar pose without roll: cam_to_bev equals its sensor_to_ego.
void HandCameras(torch::Tensor* sensor_to_ego, torch::Tensor* ego_to_global) {
  const Eigen::Matrix3d yaw90 = Yaw(M_PI / 2).toRotationMatrix();
  *sensor_to_ego = torch::stack({ToTensor(Rigid(Eigen::Matrix3d::Identity(), {0.5, 0, 0})),
                                 ToTensor(Rigid(ForwardCameraRotation(), {0, 0, 1.5}))});
  *ego_to_global = torch::stack({ToTensor(Rigid(yaw90, {101, 200, 1})), ToTensor(Rigid(yaw90, {100, 200, 1}))});
}

TEST(LiftSplatNodeTest, CameraToBevMatricesUseEachImagesEgoPoseAndAYawOnlyBevFrame) {
  torch::Tensor sensor_to_ego, ego_to_global;
  HandCameras(&sensor_to_ego, &ego_to_global);
  auto m = CameraToBevMatrices(HandSample(), sensor_to_ego, ego_to_global);
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_EQ(m->sizes(), (std::vector<int64_t>{2, 4, 4}));
  EXPECT_TRUE(torch::allclose((*m)[0], ToTensor(Rigid(Eigen::Matrix3d::Identity(), {0.5, -1, 0})), 1e-5, 1e-5))
      << (*m)[0];
  EXPECT_TRUE(torch::allclose((*m)[1], sensor_to_ego[1], 1e-5, 1e-5)) << (*m)[1];

  SampleRef no_pose;
  EXPECT_FALSE(CameraToBevMatrices(no_pose, sensor_to_ego, ego_to_global).ok());
}

TEST(LiftSplatNodeTest, ProcessLiftsTheConfiguredLevelIntoOneBevPacket) {
  LiftSplatOptions options;
  options.mutable_grid()->set_x_min(-4);
  options.mutable_grid()->set_x_max(4);
  options.mutable_grid()->set_y_min(-4);
  options.mutable_grid()->set_y_max(4);
  options.mutable_grid()->set_resolution(1);
  options.set_in_channels(2);
  options.set_context_channels(3);
  options.set_depth_min(1);
  options.set_depth_max(5);
  options.set_level(1);
  options.set_image_height(8);
  options.set_image_width(16);
  options.mutable_init()->set_seed(3);
  RunParams params;
  OpenContext open("lift", &options, &params);
  LiftSplatNode node;
  ASSERT_TRUE(node.Open(open).ok());

  torch::Tensor sensor_to_ego, ego_to_global;
  HandCameras(&sensor_to_ego, &ego_to_global);
  torch::manual_seed(11);
  auto in = std::make_shared<Packet>();
  in->Add("feat0", torch::randn({2, 5, 4, 8}));  // another level, another width: must be ignored
  in->Add("feat1", torch::randn({2, 2, 2, 4}));
  const torch::Tensor k = torch::tensor({4.0f, 0.0f, 8.0f, 0.0f, 4.0f, 4.0f, 0.0f, 0.0f, 1.0f}).view({1, 3, 3});
  in->Add("intrinsics", k.expand({2, 3, 3}).contiguous());
  in->Add("sensor_to_ego", sensor_to_ego);
  in->Add("ego_to_global", ego_to_global);
  in->message = std::make_shared<SampleRef>(HandSample());

  const std::string name = "lift";
  const NodeContract contract = LiftSplatNode::Contract();
  ProcessContext ctx(&name, &contract, {in}, PacketMeta());
  {
    c10::InferenceMode inference;
    ASSERT_TRUE(node.Process(ctx).ok());
  }
  ASSERT_EQ(ctx.emitted().size(), 1u);
  ASSERT_EQ(ctx.emitted()[0].size(), 1u);
  const PacketPtr out = ctx.emitted()[0][0];
  EXPECT_EQ(out->message, in->message);
  auto bev = out->Get("bev");
  ASSERT_TRUE(bev.ok()) << bev.status();
  EXPECT_EQ(bev->sizes(), (std::vector<int64_t>{3, 8, 8}));
  EXPECT_GT(bev->abs().sum().item<float>(), 0.0f);

  // The same seeded module on the same level and geometry.
  const model::ModelPartInfo* part = model::ModelPartRegistry::Global().Find("LiftSplatNode");
  ASSERT_NE(part, nullptr);
  EXPECT_EQ(part->part, "encoder");
  auto built = model::BuildSeededPart(*part, options, 3);
  ASSERT_TRUE(built.ok()) << built.status();
  auto module = std::dynamic_pointer_cast<model::LiftSplatImpl>(*built);
  ASSERT_NE(module, nullptr);
  torch::NoGradGuard no_grad;
  const torch::Tensor cam_to_bev = *CameraToBevMatrices(HandSample(), sensor_to_ego, ego_to_global);
  const torch::Tensor expected = module->forward(
      in->Find("feat1")->tensor.unsqueeze(0), in->Find("intrinsics")->tensor.unsqueeze(0), cam_to_bev.unsqueeze(0))[0];
  EXPECT_TRUE(torch::allclose(*bev, expected, 1e-6, 1e-6));

  // A packet without its SampleRef is an error, not a BEV in an unknown frame.
  auto bare = std::make_shared<Packet>(*in);
  bare->message = nullptr;
  ProcessContext bare_ctx(&name, &contract, {bare}, PacketMeta());
  c10::InferenceMode inference;
  EXPECT_FALSE(node.Process(bare_ctx).ok());
}

}  // namespace
}  // namespace tbp::stages
