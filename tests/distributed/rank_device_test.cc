// Which GPU each rank of a torchrun job takes for the device every rank was given
// (core/distributed/rank_device.h), as a pure function of the launcher's variables and the
// visible GPU count, so it is tested without a GPU; and the handle's device binding on one
// process (no process group, so no GPU either).
#include "core/distributed/rank_device.h"

#include <gtest/gtest.h>

#include "core/distributed/distributed.h"

namespace tbp::dist {
namespace {

const c10::Device kCpu(c10::DeviceType::CPU);

c10::Device Cuda(int index) { return c10::Device(c10::DeviceType::CUDA, static_cast<c10::DeviceIndex>(index)); }

// Rank `rank` of `world` with `local_world` ranks per machine (torchrun's numbering).
LaunchEnvironment Job(int rank, int world, int local_world) {
  LaunchEnvironment env;
  env.rank = rank;
  env.world_size = world;
  env.local_rank = rank % local_world;
  env.local_world_size = local_world;
  env.master_addr = "127.0.0.1";
  env.master_port = 29500;
  return env;
}

std::string ErrorOf(const StatusOr<c10::Device>& device) {
  return device.ok() ? "ok: " + device->str() : device.status().message();
}

TEST(RankDeviceTest, OneProcessKeepsTheResolvedDevice) {
  EXPECT_EQ(*RankDevice("cuda", Cuda(0), LaunchEnvironment{}, 1), Cuda(0));
  EXPECT_EQ(*RankDevice("cuda:1", Cuda(1), LaunchEnvironment{}, 2), Cuda(1));
  EXPECT_EQ(*RankDevice("cpu", kCpu, LaunchEnvironment{}, 0), kCpu);
}

TEST(RankDeviceTest, TheCpuNeedsNoGpuPerRank) {
  EXPECT_EQ(*RankDevice("cpu", kCpu, Job(1, 2, 2), 0), kCpu);
  EXPECT_EQ(*RankDevice("cpu", kCpu, Job(3, 8, 8), 1), kCpu);
}

TEST(RankDeviceTest, CudaUnderTorchrunIsEachRanksLocalGpu) {
  EXPECT_EQ(*RankDevice("cuda", Cuda(0), Job(0, 2, 2), 2), Cuda(0));
  EXPECT_EQ(*RankDevice("cuda", Cuda(0), Job(1, 2, 2), 2), Cuda(1));
  // Two machines of two GPUs: global rank 3 is the second rank of the second machine.
  EXPECT_EQ(*RankDevice("cuda", Cuda(0), Job(3, 4, 2), 2), Cuda(1));
  // More GPUs than ranks: the first LOCAL_WORLD_SIZE of them.
  EXPECT_EQ(*RankDevice("cuda", Cuda(0), Job(1, 2, 2), 8), Cuda(1));
}

TEST(RankDeviceTest, AnExplicitIndexUnderTorchrunMustBeTheLocalRank) {
  EXPECT_EQ(*RankDevice("cuda:1", Cuda(1), Job(1, 2, 2), 2), Cuda(1));
  const std::string error = ErrorOf(RankDevice("cuda:1", Cuda(1), Job(0, 2, 2), 2));
  EXPECT_NE(error.find("executor.device 'cuda:1' under torchrun names GPU 1 for every rank, but this rank is "
                       "LOCAL_RANK 0"),
            std::string::npos)
      << error;
  EXPECT_NE(error.find("use 'cuda', which gives each rank cuda:LOCAL_RANK"), std::string::npos) << error;
}

TEST(RankDeviceTest, MoreRanksThanGpusIsRefusedOnEveryRank) {
  for (int rank = 0; rank < 2; ++rank) {
    const std::string error = ErrorOf(RankDevice("cuda", Cuda(0), Job(rank, 2, 2), 1));
    EXPECT_NE(error.find("executor.device 'cuda': WORLD_SIZE 2 but 1 visible GPU: NCCL needs one GPU per rank"),
              std::string::npos)
        << "rank " << rank << ": " << error;
  }
  // Checked before the index: the explicit rank's own GPU does not make it fit.
  EXPECT_NE(ErrorOf(RankDevice("cuda:0", Cuda(0), Job(0, 3, 3), 2)).find("WORLD_SIZE 3 but 2 visible GPUs"),
            std::string::npos);
  // A machine of a bigger job says both counts.
  const std::string multi = ErrorOf(RankDevice("cuda", Cuda(0), Job(2, 4, 2), 1));
  EXPECT_NE(multi.find("LOCAL_WORLD_SIZE 2 (WORLD_SIZE 4) but 1 visible GPU: NCCL needs one GPU per rank"),
            std::string::npos)
      << multi;
}

TEST(RankDeviceTest, MakingTheCpuCurrentDoesNothing) { MakeDeviceCurrent(kCpu); }

TEST(BindDeviceTest, OneProcessBindsWithoutAProcessGroup) {
  std::shared_ptr<Distributed> single = Distributed::Single();
  EXPECT_EQ(single->device(), kCpu);
  ASSERT_TRUE(single->BindDevice(Cuda(0)).ok());
  EXPECT_EQ(single->device(), Cuda(0));
  EXPECT_TRUE(single->BindDevice(Cuda(0)).ok()) << "the same device again";
  const Status other = single->BindDevice(Cuda(1));
  ASSERT_FALSE(other.ok());
  EXPECT_NE(other.message().find("this rank computes on cuda:0 already, not on cuda:1"), std::string::npos)
      << other.message();
}

}  // namespace
}  // namespace tbp::dist
