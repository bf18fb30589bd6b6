#include "apps/tbp/shard_merge.h"

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "eval/metrics/bev_metrics.h"

namespace tbp::app {
namespace fs = std::filesystem;

namespace {
const std::regex& ShardFilePattern() {
  static const std::regex pattern(R"(metrics\.shard-(\d+)-of-(\d+)\.json)");
  return pattern;
}
}  // namespace

bool HasShardMetrics(const std::vector<std::string>& shard_dirs) {
  for (const std::string& dir : shard_dirs) {
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
      if (std::regex_match(entry.path().filename().string(), ShardFilePattern())) return true;
    }
  }
  return false;
}

StatusOr<MetricsMerge> MergeShardMetrics(const std::vector<std::string>& shard_dirs, const std::string& out_dir,
                                         int shards) {
  const std::regex& kShardFile = ShardFilePattern();
  std::map<int, fs::path> files;  // shard -> file
  int count = 0;
  for (const std::string& dir : shard_dirs) {
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
      std::smatch m;
      const std::string name = entry.path().filename().string();
      if (!std::regex_match(name, m, kShardFile)) continue;
      const int index = std::stoi(m[1]), n = std::stoi(m[2]);
      if (shards > 0 && n != shards) continue;
      TBP_RET_CHECK(count == 0 || n == count, entry.path().string() << " is a shard of " << n << ", others of " << count
                                                                    << ": these folders are shards of different runs");
      count = n;
      auto [it, inserted] = files.emplace(index, entry.path());
      TBP_RET_CHECK(inserted, "shard " << index << " has two metrics files: " << it->second.string() << " and "
                                       << entry.path().string());
    }
    TBP_RET_CHECK(!ec, "cannot list " << dir << ": " << ec.message());
  }
  TBP_RET_CHECK(count > 0, "no metrics.shard-I-of-N.json in "
                               << shard_dirs.front() << (shard_dirs.size() > 1 ? " or the other folders" : ""));
  if (shards > 0) count = shards;
  MetricsMerge merge;
  merge.shards = count;
  eval::MetricCounts total;
  nlohmann::json not_scored = nlohmann::json::array();
  for (int shard = 0; shard < count; ++shard) {
    auto it = files.find(shard);
    if (it == files.end()) {
      merge.missing_shards.push_back(shard);
      continue;
    }
    std::ifstream in(it->second);
    std::stringstream text;
    text << in.rdbuf();
    StatusOr<eval::MetricCounts> counts = eval::CountsFromJson(text.str());
    if (!counts.ok()) return Status(counts.status().code(), it->second.string() + ": " + counts.status().message());
    total.Add(*counts);
    const nlohmann::json j = nlohmann::json::parse(text.str(), nullptr, false);
    if (!j.is_discarded() && j.contains("not_scored")) {
      for (const auto& entry : j["not_scored"]) not_scored.push_back(entry);
    }
  }
  nlohmann::json merged = nlohmann::json::parse(eval::MetricsJson(total));
  merged["not_scored"] = not_scored;
  if (!merge.missing_shards.empty()) merged["missing_shards"] = merge.missing_shards;
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  TBP_RETURN_IF_ERROR(WriteFileAtomically((fs::path(out_dir) / "metrics.json").string(), merged.dump(2) + "\n"));
  TBP_RETURN_IF_ERROR(
      WriteFileAtomically((fs::path(out_dir) / "metrics.md").string(), eval::MetricsMarkdown(eval::Finalize(total))));
  merge.scored_samples = merged.value("num_samples", int64_t{0});
  return merge;
}

}  // namespace tbp::app
