// The journal of a batch run and the merge of a resumed run's records (core/run_journal.h).
#include "core/run_journal.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace tbp {
namespace {
namespace fs = std::filesystem;

SampleRecord Record(const std::string& token, bool done, const std::string& scene = "s") {
  SampleRecord r;
  r.sample_token = token;
  r.scene_token = scene;
  r.done = done;
  if (!done) {
    r.failed_node = "decode";
    r.reason = "bad image";
  }
  return r;
}

std::vector<std::string> Tokens(const std::vector<SampleRecord>& records) {
  std::vector<std::string> tokens;
  for (const auto& r : records) tokens.push_back(r.sample_token);
  return tokens;
}

class RunJournalTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("tbp_run_journal_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  void WriteFile(const std::string& name, const std::string& text) { std::ofstream(dir_ / name) << text; }
  fs::path dir_;
};

TEST_F(RunJournalTest, AppendedLinesReadBackAsTheManifestsLines) {
  auto journal = ManifestJournal::Start(dir_.string(), ShardId{});
  ASSERT_TRUE(journal.ok()) << journal.status().message();
  ASSERT_TRUE((*journal)->Append(Record("a", true)).ok());
  ASSERT_TRUE((*journal)->Append(Record("b", false)).ok());
  // Flushed per line: readable while the journal is still open.
  auto read = ReadManifest((*journal)->path(), /*journal=*/true);
  ASSERT_TRUE(read.ok()) << read.status().message();
  ASSERT_EQ(read->size(), 2u);
  EXPECT_TRUE((*read)[0].done);
  EXPECT_FALSE((*read)[1].done);
  EXPECT_EQ((*read)[1].failed_node, "decode");
  EXPECT_EQ((*read)[1].reason, "bad image");
  EXPECT_EQ(ManifestLine((*read)[1]), ManifestLine(Record("b", false)));
  (*journal)->Remove();
  EXPECT_FALSE(fs::exists(ManifestJournalPath(dir_.string(), ShardId{})));
}

TEST_F(RunJournalTest, AJournalsLastLineCutShortIsDroppedButNotAManifests) {
  const std::string text = ManifestLine(Record("a", true)) + "\n" + "{\"sample_tok";
  WriteFile("cut.jsonl", text);
  auto journal = ReadManifest((dir_ / "cut.jsonl").string(), /*journal=*/true);
  ASSERT_TRUE(journal.ok()) << journal.status().message();
  EXPECT_EQ(Tokens(*journal), std::vector<std::string>{"a"});
  auto manifest = ReadManifest((dir_ / "cut.jsonl").string(), /*journal=*/false);
  ASSERT_FALSE(manifest.ok());
  EXPECT_NE(manifest.status().message().find("cut.jsonl:2: not a manifest line"), std::string::npos)
      << manifest.status().message();
}

TEST_F(RunJournalTest, ABadLineInsideAJournalIsAnErrorNamingFileAndLine) {
  WriteFile("bad.jsonl", "not json\n" + ManifestLine(Record("a", true)) + "\n");
  auto read = ReadManifest((dir_ / "bad.jsonl").string(), /*journal=*/true);
  ASSERT_FALSE(read.ok());
  EXPECT_NE(read.status().message().find("bad.jsonl:1:"), std::string::npos) << read.status().message();
  WriteFile("status.jsonl", R"({"sample_token": "a", "status": "maybe"})"
                            "\n");
  read = ReadManifest((dir_ / "status.jsonl").string(), /*journal=*/false);
  ASSERT_FALSE(read.ok());
  EXPECT_NE(read.status().message().find("status 'maybe'"), std::string::npos) << read.status().message();
}

TEST_F(RunJournalTest, PreviousRecordsAreTheManifestWithTheJournalOverIt) {
  WriteFile("manifest.jsonl", ManifestLine(Record("a", true)) + "\n" + ManifestLine(Record("b", false)) + "\n");
  // The journal is in completion order: d (sequence 2) finished before c (sequence 1).
  SampleRecord c = Record("c", true), d = Record("d", true), b = Record("b", true);
  b.sequence = 0, c.sequence = 1, d.sequence = 2;
  WriteFile("manifest.partial.jsonl", ManifestLine(b) + "\n" + ManifestLine(d) + "\n" + ManifestLine(c) + "\n");
  auto records = PreviousRunRecords(dir_.string(), ShardId{});
  ASSERT_TRUE(records.ok()) << records.status().message();
  EXPECT_EQ(Tokens(*records), (std::vector<std::string>{"a", "b", "c", "d"}));
  EXPECT_EQ(DoneSamples(*records).size(), 4u);
  fs::remove_all(dir_);
  records = PreviousRunRecords(dir_.string(), ShardId{});
  ASSERT_TRUE(records.ok());
  EXPECT_TRUE(records->empty());
}

TEST_F(RunJournalTest, ShardsKeepJournalsOfTheirOwn) {
  EXPECT_EQ(fs::path(ManifestJournalPath(dir_.string(), ShardId{1, 4})).filename(),
            "manifest.partial.shard-1-of-4.jsonl");
}

TEST(MergeResumedRecords, KeepsSourceOrderReplacesRerunSamplesAndRenumbers) {
  // Earlier: scene 1 done (a, b), scene 2 cut at c (d failed). Now: scene 2 again, then e.
  const std::vector<SampleRecord> earlier = {Record("a", true), Record("b", true), Record("c", true),
                                             Record("d", false)};
  const std::vector<SampleRecord> now = {Record("c", true), Record("d", true), Record("e", true)};
  const std::vector<SampleRecord> merged = MergeResumedRecords(earlier, now);
  EXPECT_EQ(Tokens(merged), (std::vector<std::string>{"a", "b", "c", "d", "e"}));
  for (size_t i = 0; i < merged.size(); ++i) {
    EXPECT_EQ(merged[i].sequence, static_cast<int64_t>(i));
    EXPECT_TRUE(merged[i].done) << merged[i].sample_token;
  }
}

TEST(MergeResumedRecords, ARerunSceneKeepsItsOrderWhenTheEarlierRunFinishedOnlyPartOfIt) {
  // Scene 1 (a, b) done; of scene 2 (c, d, e) only d finished before the kill. Scene 2 runs
  // again whole: c must come before d, where the earlier list had d alone.
  const std::vector<SampleRecord> earlier = {Record("a", true), Record("b", true), Record("d", true)};
  const std::vector<SampleRecord> now = {Record("c", true), Record("d", true), Record("e", true)};
  EXPECT_EQ(Tokens(MergeResumedRecords(earlier, now)), (std::vector<std::string>{"a", "b", "c", "d", "e"}));
  // A scene the earlier run finished after one it failed in stays after it.
  const std::vector<SampleRecord> failed_first = {Record("a", false), Record("b", true), Record("c", true)};
  const std::vector<SampleRecord> rerun = {Record("a", true), Record("b", true)};
  EXPECT_EQ(Tokens(MergeResumedRecords(failed_first, rerun)), (std::vector<std::string>{"a", "b", "c"}));
}

}  // namespace
}  // namespace tbp
