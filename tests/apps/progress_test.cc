// The progress line's rate and ETA (apps/tbp/progress.h): the first sample's warm-up is left out
// of the rate, slow runs read in seconds per sample, long ETAs in minutes and hours.
#include "apps/tbp/progress.h"

#include <gtest/gtest.h>

namespace tbp::app {
namespace {

TEST(FormatDuration, SecondsMinutesHours) {
  EXPECT_EQ(FormatDuration(0.4), "0s");
  EXPECT_EQ(FormatDuration(59.4), "59s");
  EXPECT_EQ(FormatDuration(725), "12m05s");
  EXPECT_EQ(FormatDuration(3 * 3600 + 7 * 60 + 20), "3h07m");
}

TEST(FormatRate, LeavesTheFirstSamplesWarmUpOut) {
  // 40 s for the first sample (model load), then 12 s each: 5 done after 88 s.
  EXPECT_EQ(FormatRate(5, 100, 88.0, 40.0, "samples"), " 12.0 s/sample ETA 19m00s");
  // One done: its own time is the only estimate.
  EXPECT_EQ(FormatRate(1, 3, 40.0, 40.0, "samples"), " 40.0 s/sample ETA 1m20s");
  EXPECT_EQ(FormatRate(0, 3, 5.0, 0.0, "samples"), "");
  EXPECT_EQ(FormatRate(3, -1, 41.0, 1.0, "batch"), " 20.0 s/batch");  // not a plural: kept
}

TEST(FormatRate, FastRunsInUnitsPerSecondAndNoEtaWhenDoneOrUnknown) {
  EXPECT_EQ(FormatRate(101, 1000, 10.5, 0.5, "samples"), " 10.00/s ETA 1m30s");
  EXPECT_EQ(FormatRate(1001, 1001, 100.5, 0.5, "samples"), " 10.00/s");
  EXPECT_EQ(FormatRate(11, -1, 2.0, 1.0, "steps"), " 10.00/s");
}

}  // namespace
}  // namespace tbp::app
