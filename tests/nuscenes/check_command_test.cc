// `tbp check` end to end through the stand-in tool: output names table/token/field, exit
// codes 0 (clean), 1 (problems), 2 (usage).
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>

#include "tests/nuscenes/fixture.h"

namespace tbp::nuscenes {
namespace {

using testing::FreshDir;
using testing::MakeFixture;
using testing::ReadFile;

int RunCheck(const std::string& args, const std::string& out) {
  const std::string cmd = std::string(TBP_CHECK_TOOL) + " " + args + " > " + out + " 2>&1";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(CheckCommandTest, CleanRootExitsZero) {
  const std::string root = FreshDir();
  MakeFixture().Write(root + "/data");
  const std::string out = root + "/out.txt";
  EXPECT_EQ(RunCheck("check --dataroot " + root + "/data --version v1.0-mini", out), 0) << ReadFile(out);
  EXPECT_NE(
      ReadFile(out).find("no problems (2 scenes, 8 samples, 56 key-frame and 0 sweep sample_data, 9 annotations)"),
      std::string::npos)
      << ReadFile(out);
}

TEST(CheckCommandTest, SweepsAreCountedApart) {
  const std::string root = FreshDir();
  auto fx = MakeFixture();
  for (int c = 0; c < 7; ++c) fx.AddSweep(0, 2, c);
  fx.Write(root + "/data");
  const std::string out = root + "/out.txt";
  EXPECT_EQ(RunCheck("check --dataroot " + root + "/data --version v1.0-mini", out), 0) << ReadFile(out);
  EXPECT_NE(ReadFile(out).find("56 key-frame and 7 sweep sample_data"), std::string::npos) << ReadFile(out);
}

TEST(CheckCommandTest, ProblemsArePrintedAndExitOne) {
  const std::string root = FreshDir();
  auto fx = MakeFixture();
  const std::string sd = fx.key_frames.at(fx.scene_samples[0][0])[0];
  fx.Record("sample_data", sd)["sample_token"] = "ghost";
  fx.tables["map"] = nlohmann::json::array();
  fx.Write(root + "/data");
  const std::string out = root + "/out.txt";
  EXPECT_EQ(RunCheck("check --dataroot " + root + "/data --version v1.0-mini", out), 1);
  const std::string text = ReadFile(out);
  EXPECT_NE(text.find("sample_data " + sd + " sample_token: unknown sample token 'ghost'"), std::string::npos) << text;
  EXPECT_NE(text.find("map: the map table is empty"), std::string::npos) << text;
  EXPECT_NE(text.find("problem(s)"), std::string::npos) << text;
}

TEST(CheckCommandTest, UsageErrorsExitTwo) {
  const std::string root = FreshDir();
  const std::string out = root + "/out.txt";
  EXPECT_EQ(RunCheck("check --version v1.0-mini", out), 2) << ReadFile(out);
  EXPECT_EQ(RunCheck("check --dataroot " + root + "/nowhere", out), 2) << ReadFile(out);
  EXPECT_NE(ReadFile(out).find("no such directory"), std::string::npos) << ReadFile(out);
}

}  // namespace
}  // namespace tbp::nuscenes
