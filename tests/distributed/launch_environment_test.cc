// The launcher's variables as torchrun sets them, and the errors for every malformed one.
#include "core/distributed/launch_environment.h"

#include <gtest/gtest.h>

#include <map>

namespace tbp::dist {
namespace {

EnvLookup Env(std::map<std::string, std::string> vars) {
  return [vars](const std::string& name) -> std::optional<std::string> {
    auto it = vars.find(name);
    if (it == vars.end()) return std::nullopt;
    return it->second;
  };
}

std::string ErrorOf(std::map<std::string, std::string> vars) {
  auto e = ReadLaunchEnvironment(Env(std::move(vars)));
  return e.ok() ? "ok" : e.status().message();
}

TEST(LaunchEnvironmentTest, NoVariablesIsOneProcess) {
  auto e = ReadLaunchEnvironment(Env({}));
  ASSERT_TRUE(e.ok());
  EXPECT_FALSE(e->distributed());
  EXPECT_EQ(e->rank, 0);
  EXPECT_EQ(e->world_size, 1);
  EXPECT_DOUBLE_EQ(e->timeout_seconds, kDefaultTimeoutSeconds);
}

TEST(LaunchEnvironmentTest, ReadsWhatTorchrunSets) {
  auto e = ReadLaunchEnvironment(Env({{"RANK", "3"},
                                      {"WORLD_SIZE", "4"},
                                      {"LOCAL_RANK", "1"},
                                      {"LOCAL_WORLD_SIZE", "2"},
                                      {"MASTER_ADDR", "10.0.0.7"},
                                      {"MASTER_PORT", "29400"},
                                      {"TORCHELASTIC_USE_AGENT_STORE", "True"},
                                      {"TORCHELASTIC_RESTART_COUNT", "2"},
                                      {"TBP_DIST_TIMEOUT_S", "12.5"}}));
  ASSERT_TRUE(e.ok()) << e.status().message();
  EXPECT_TRUE(e->distributed());
  EXPECT_EQ(e->rank, 3);
  EXPECT_EQ(e->world_size, 4);
  EXPECT_EQ(e->local_rank, 1);
  EXPECT_EQ(e->local_world_size, 2);
  EXPECT_EQ(e->master_addr, "10.0.0.7");
  EXPECT_EQ(e->master_port, 29400);
  EXPECT_TRUE(e->agent_hosts_store);
  EXPECT_EQ(e->restart_count, 2);
  EXPECT_DOUBLE_EQ(e->timeout_seconds, 12.5);
  EXPECT_EQ(e->Describe(), "rank 3 of 4 (local 1 of 2), store 10.0.0.7:29400 (torchrun agent)");
}

TEST(LaunchEnvironmentTest, AWorldOfOneNeedsNoStore) {
  auto e = ReadLaunchEnvironment(Env({{"RANK", "0"}, {"WORLD_SIZE", "1"}}));
  ASSERT_TRUE(e.ok());
  EXPECT_FALSE(e->distributed());
}

TEST(LaunchEnvironmentTest, MalformedVariablesAreNamed) {
  EXPECT_EQ(ErrorOf({{"RANK", "0"}}),
            "RANK is set but WORLD_SIZE is not: a distributed launcher sets both (torchrun does)");
  EXPECT_EQ(ErrorOf({{"WORLD_SIZE", "2"}}),
            "WORLD_SIZE is set but RANK is not: a distributed launcher sets both (torchrun does)");
  EXPECT_EQ(ErrorOf({{"RANK", "2"}, {"WORLD_SIZE", "2"}}), "RANK=2 is outside [0, 1]");
  EXPECT_EQ(ErrorOf({{"RANK", "x"}, {"WORLD_SIZE", "2"}}), "RANK='x' is not an integer");
  EXPECT_EQ(ErrorOf({{"RANK", "0"}, {"WORLD_SIZE", "2"}, {"MASTER_PORT", "1"}}),
            "WORLD_SIZE=2 but MASTER_ADDR is not set: the ranks need the store's address");
  EXPECT_EQ(ErrorOf({{"RANK", "0"}, {"WORLD_SIZE", "2"}, {"MASTER_ADDR", "h"}}),
            "WORLD_SIZE=2 but MASTER_PORT is not set: the ranks need the store's port");
  EXPECT_EQ(ErrorOf({{"RANK", "0"}, {"WORLD_SIZE", "2"}, {"MASTER_ADDR", "h"}, {"MASTER_PORT", "http"}}),
            "MASTER_PORT='http' is not an integer");
  EXPECT_EQ(ErrorOf({{"RANK", "0"}, {"WORLD_SIZE", "2"}, {"MASTER_ADDR", "h"}, {"MASTER_PORT", "70000"}}),
            "MASTER_PORT=70000 is outside [1, 65535]");
  EXPECT_EQ(ErrorOf({{"TBP_DIST_TIMEOUT_S", "-1"}}), "TBP_DIST_TIMEOUT_S='-1' is not a number of seconds in (0, 1e7]");
  EXPECT_EQ(ErrorOf({{"TBP_DIST_TIMEOUT_S", "inf"}}),
            "TBP_DIST_TIMEOUT_S='inf' is not a number of seconds in (0, 1e7]");
  EXPECT_EQ(ErrorOf({{"RANK", "1"}, {"WORLD_SIZE", "2"}, {"LOCAL_RANK", "3"}}), "LOCAL_RANK=3 is outside [0, 1]");
}

TEST(ShardSpecTest, ParsesIOfNAndNamesBadOnes) {
  auto s = ParseShard("2/5");
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->index, 2);
  EXPECT_EQ(s->count, 5);
  EXPECT_EQ(ParseShard("5/5").status().message(), "--shard's I=5 is outside [0, 4]");
  EXPECT_EQ(ParseShard("3").status().message(), "--shard '3': expected I/N, e.g. 0/4 for the first of 4 shards");
  EXPECT_EQ(ParseShard("a/2").status().message(), "--shard's I='a' is not an integer");
}

}  // namespace
}  // namespace tbp::dist
