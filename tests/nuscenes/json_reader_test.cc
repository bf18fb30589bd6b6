// Streaming table reader: record hand-over, malformed JSON positions, non-array files.
#include "data/nuscenes/json_reader.h"

#include <fstream>

#include <gtest/gtest.h>

#include "tests/nuscenes/fixture.h"

namespace tbp::nuscenes {
namespace {

using testing::FreshDir;

std::string WriteFile(const std::string& name, const std::string& text) {
  const std::string path = FreshDir() + "/" + name;
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

TEST(JsonReaderTest, HandsOverEveryElementInOrder) {
  const std::string path = WriteFile("t.json", R"([{"token": "a", "v": [1, 2]}, 7, {"token": "b"}])");
  std::vector<std::string> seen;
  ASSERT_TRUE(ForEachRecord(path, [&](const nlohmann::json& r, size_t i) {
                seen.push_back(std::to_string(i) + ":" + r.dump());
              }).ok());
  EXPECT_EQ(seen, (std::vector<std::string>{R"(0:{"token":"a","v":[1,2]})", "1:7", R"(2:{"token":"b"})"}));
}

TEST(JsonReaderTest, LineColumnAgreesWithTheParser) {
  // The error is at the "," where a key was expected: line 3, column 3.
  const std::string path = WriteFile("bad.json", "[\n {\"a\": 1},\n {,}\n]");
  Status s = ForEachRecord(path, [](const nlohmann::json&, size_t) {});
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find(path + ":3:3: syntax error"), std::string::npos) << s;
  const LineColumn at = LineColumnAt(path, 16);  // 1-based byte 16 is the ','
  EXPECT_EQ(at.line, 3u);
  EXPECT_EQ(at.column, 3u);
}

TEST(JsonReaderTest, TruncatedFile) {
  const std::string path = WriteFile("cut.json", "[{\"token\": \"a\"}, {\"tok");
  Status s = ForEachRecord(path, [](const nlohmann::json&, size_t) {});
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find(path + ":1:"), std::string::npos) << s;
}

TEST(JsonReaderTest, TopLevelMustBeAnArray) {
  const std::string path = WriteFile("obj.json", R"({"token": "a"})");
  Status s = ForEachRecord(path, [](const nlohmann::json&, size_t) { ADD_FAILURE() << "no records expected"; });
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("expected a JSON array of records, got object"), std::string::npos) << s;
}

TEST(JsonReaderTest, MissingFileIsNotFound) {
  Status s = ForEachRecord(FreshDir() + "/none.json", [](const nlohmann::json&, size_t) {});
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_NE(s.message().find("none.json: no such file"), std::string::npos) << s;
}

TEST(JsonReaderTest, NumberOverflowIsAnErrorNotACrash) {
  const std::string path = WriteFile("big.json", "[{\"v\": 1e999}]");
  Status s = ForEachRecord(path, [](const nlohmann::json&, size_t) {});
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("big.json"), std::string::npos) << s;
}

}  // namespace
}  // namespace tbp::nuscenes
