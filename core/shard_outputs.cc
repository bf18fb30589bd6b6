#include "core/shard_outputs.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

namespace tbp {
namespace fs = std::filesystem;

std::string ShardedName(const std::string& name, const ShardId& shard) {
  if (!shard.sharded()) return name;
  const size_t dot = name.rfind('.');
  const std::string tag = StrCat() << ".shard-" << shard.index << "-of-" << shard.count;
  return dot == std::string::npos ? name + tag : name.substr(0, dot) + tag + name.substr(dot);
}

Status WriteFileAtomically(const std::string& path, const std::string& text) {
  // Host, process and a random draw: ranks on different machines can share a process id.
  char host[64] = {};
  ::gethostname(host, sizeof(host) - 1);
  static thread_local std::mt19937_64 draw(std::random_device{}());
  const std::string tmp = StrCat() << path << ".tmp." << host << "." << ::getpid() << "." << std::hex << draw();
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return NotFoundError("cannot write " + path);
    out << text;
    out.flush();
    if (!out) {
      const int error = errno;
      out.close();
      std::error_code ignored;
      fs::remove(tmp, ignored);
      return DataLossError("short write to " + path + ": " + std::strerror(error ? error : EIO));
    }
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) return InternalError("cannot rename " + tmp + " to " + path + ": " + ec.message());
  return OkStatus();
}

Status WriteShardPlan(const std::string& dir, int shards, const std::vector<PlannedSample>& samples) {
  nlohmann::json plan = {{"shards", shards}, {"samples", nlohmann::json::array()}};
  for (const PlannedSample& s : samples) {
    plan["samples"].push_back({{"sample_token", s.sample_token}, {"scene_token", s.scene_token}, {"shard", s.shard}});
  }
  std::error_code ec;
  fs::create_directories(dir, ec);
  return WriteFileAtomically((fs::path(dir) / "shard_plan.json").string(), plan.dump() + "\n");
}

std::string ManifestMerge::Summary() const {
  std::ostringstream s;
  s << samples << " samples in " << shards << " shards: " << done << " done, " << failed << " failed";
  if (missing > 0) {
    s << " (" << missing << " never reported";
    if (!shards_without_manifest.empty()) {
      s << ": shard";
      for (size_t i = 0; i < shards_without_manifest.size(); ++i) s << (i ? ", " : " ") << shards_without_manifest[i];
      s << " wrote no manifest";
    }
    s << ")";
  }
  return s.str();
}

namespace {

StatusOr<nlohmann::json> ReadJsonFile(const fs::path& path) {
  std::ifstream in(path);
  TBP_RET_CHECK(in.good(), path.string() << " cannot be read");
  std::stringstream text;
  text << in.rdbuf();
  nlohmann::json j = nlohmann::json::parse(text.str(), nullptr, false);
  if (j.is_discarded()) return DataLossError(path.string() + " is not valid JSON");
  return j;
}

// The shard plan every folder that has one agrees on, and where it was first read.
struct ShardPlan {
  nlohmann::json plan;
  std::string path;
};

StatusOr<ShardPlan> ReadShardPlan(const std::vector<std::string>& shard_dirs) {
  ShardPlan found;
  for (const std::string& dir : shard_dirs) {
    const fs::path path = fs::path(dir) / "shard_plan.json";
    if (!fs::exists(path)) continue;
    TBP_ASSIGN_OR_RETURN(nlohmann::json j, ReadJsonFile(path));
    if (found.plan.is_null()) {
      found.plan = std::move(j);
      found.path = path.string();
    } else if (j != found.plan) {
      return InvalidArgumentError(StrCat() << path.string() << " differs from " << found.path
                                           << ": these folders are shards of different runs");
    }
  }
  TBP_RET_CHECK(!found.plan.is_null(), "none of the folders has a shard_plan.json (was the run sharded?)");
  const nlohmann::json& plan = found.plan;
  TBP_RET_CHECK(plan.contains("shards") && plan["shards"].is_number_integer() && plan.contains("samples") &&
                    plan["samples"].is_array(),
                found.path << ": expected {\"shards\": N, \"samples\": [...]}");
  return found;
}

// One shard's manifest lines into `reported` by sample token, each tagged with the shard.
Status ReadShardManifest(std::ifstream& in, const fs::path& path, int shard,
                         std::map<std::string, nlohmann::json>& reported) {
  int line_number = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_number;
    if (line.empty()) continue;
    nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    TBP_RET_CHECK(!j.is_discarded() && j.contains("sample_token"),
                  path.string() << ":" << line_number << ": not a manifest line");
    TBP_RET_CHECK(j["sample_token"].is_string(), path.string()
                                                     << ":" << line_number << ": sample_token is not a string");
    j["shard"] = shard;
    const std::string token = j["sample_token"].get<std::string>();
    reported[token] = std::move(j);
  }
  return OkStatus();
}

// Every shard's reported lines, by sample token; a shard may live in any of the folders (the
// first that has its manifest wins). Shards with no manifest anywhere go to the merge's list.
StatusOr<std::map<std::string, nlohmann::json>> CollectReportedLines(const std::vector<std::string>& shard_dirs,
                                                                     ManifestMerge& merge) {
  std::map<std::string, nlohmann::json> reported;
  for (int shard = 0; shard < merge.shards; ++shard) {
    const std::string name = ShardedName("manifest.jsonl", ShardId{shard, merge.shards});
    bool found = false;
    for (const std::string& dir : shard_dirs) {
      const fs::path path = fs::path(dir) / name;
      std::ifstream in(path);
      if (!in) continue;
      found = true;
      TBP_RETURN_IF_ERROR(ReadShardManifest(in, path, shard, reported));
      break;
    }
    if (!found) merge.shards_without_manifest.push_back(shard);
  }
  return reported;
}

// The failed line a planned sample gets when its shard never reported it.
nlohmann::json MissingSampleLine(const nlohmann::json& planned, const std::string& token, int shard,
                                 const ManifestMerge& merge) {
  const bool shard_lost = std::find(merge.shards_without_manifest.begin(), merge.shards_without_manifest.end(),
                                    shard) != merge.shards_without_manifest.end();
  return {{"sample_token", token},
          {"scene_token", planned.value("scene_token", "")},
          {"status", "failed"},
          {"node", ""},
          {"reason", shard_lost
                         ? std::string(StrCat() << "shard " << shard << " of " << merge.shards << " did not finish (no "
                                                << ShardedName("manifest.jsonl", ShardId{shard, merge.shards}) << ")")
                         : std::string(StrCat() << "shard " << shard << " finished without reporting this sample")},
          {"latency_ms", 0.0},
          {"shard", shard}};
}

// The merged manifest's text: one line per planned sample, in plan order, counted into `merge`.
std::string MergedManifest(const nlohmann::json& plan, const std::map<std::string, nlohmann::json>& reported,
                           ManifestMerge& merge) {
  std::string manifest;
  int64_t sequence = 0;
  for (const nlohmann::json& planned : plan["samples"]) {
    const std::string token = planned.value("sample_token", "");
    const int shard = planned.value("shard", 0);
    nlohmann::json line;
    if (auto it = reported.find(token); it != reported.end()) {
      line = it->second;
    } else {
      line = MissingSampleLine(planned, token, shard, merge);
      ++merge.missing;
    }
    line["sequence"] = sequence++;
    ++merge.samples;
    (line.value("status", "") == "done" ? merge.done : merge.failed) += 1;
    manifest += line.dump() + "\n";
  }
  return manifest;
}

}  // namespace

StatusOr<ManifestMerge> MergeShardManifests(const std::vector<std::string>& shard_dirs, const std::string& out_dir) {
  TBP_RET_CHECK(!shard_dirs.empty(), "no shard folders to merge");
  TBP_ASSIGN_OR_RETURN(const ShardPlan plan, ReadShardPlan(shard_dirs));
  ManifestMerge merge;
  merge.shards = plan.plan["shards"].get<int>();
  TBP_RET_CHECK(merge.shards >= 1, plan.path << ": shards must be >= 1");
  TBP_ASSIGN_OR_RETURN(const auto reported, CollectReportedLines(shard_dirs, merge));
  const std::string manifest = MergedManifest(plan.plan, reported, merge);
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  TBP_RETURN_IF_ERROR(WriteFileAtomically((fs::path(out_dir) / "manifest.jsonl").string(), manifest));
  return merge;
}

}  // namespace tbp
