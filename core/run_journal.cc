#include "core/run_journal.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

namespace tbp {
namespace fs = std::filesystem;

std::string ManifestJournalPath(const std::string& dir, const ShardId& shard) {
  return (fs::path(dir) / ShardedName("manifest.partial.jsonl", shard)).string();
}

std::string ManifestLine(const SampleRecord& s) {
  nlohmann::json line = {{"sequence", s.sequence},
                         {"sample_token", s.sample_token},
                         {"scene_token", s.scene_token},
                         {"status", s.done        ? "done"
                                    : s.cancelled ? "cancelled"
                                                  : "failed"},
                         {"latency_ms", s.latency_ms}};
  if (!s.done) {
    line["node"] = s.failed_node;
    line["reason"] = s.reason;
  }
  return line.dump();
}

StatusOr<std::unique_ptr<ManifestJournal>> ManifestJournal::Start(const std::string& dir, const ShardId& shard) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  const std::string path = ManifestJournalPath(dir, shard);
  std::FILE* file = std::fopen(path.c_str(), "w");
  if (file == nullptr) return NotFoundError("cannot write " + path + ": " + std::strerror(errno));
  return std::unique_ptr<ManifestJournal>(new ManifestJournal(path, file));
}

ManifestJournal::~ManifestJournal() {
  if (file_ != nullptr) std::fclose(file_);
}

Status ManifestJournal::Append(const SampleRecord& record) {
  if (file_ == nullptr) return OkStatus();
  const std::string line = ManifestLine(record) + "\n";
  // fflush hands the line to the kernel: a killed process loses nothing it wrote.
  if (std::fwrite(line.data(), 1, line.size(), file_) != line.size() || std::fflush(file_) != 0) {
    return InternalError(StrCat() << "cannot append to " << path_ << ": " << std::strerror(errno));
  }
  return OkStatus();
}

void ManifestJournal::Remove() {
  if (file_ != nullptr) std::fclose(file_);
  file_ = nullptr;
  std::error_code ignored;
  fs::remove(path_, ignored);
}

namespace {

StatusOr<SampleRecord> ParseManifestLine(const std::string& text) {
  const nlohmann::json line = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!line.is_object() || !line.contains("sample_token") || !line["sample_token"].is_string() ||
      !line.contains("status") || !line["status"].is_string()) {
    return InvalidArgumentError("not a manifest line (an object with sample_token and status)");
  }
  SampleRecord r;
  r.sample_token = line["sample_token"].get<std::string>();
  r.scene_token = line.value("scene_token", "");
  r.sequence = line.value("sequence", int64_t{0});
  r.latency_ms = line.value("latency_ms", 0.0);
  const std::string status = line["status"].get<std::string>();
  if (status != "done" && status != "failed" && status != "cancelled") {
    return InvalidArgumentError("status '" + status + "'");
  }
  r.done = status == "done";
  r.cancelled = status == "cancelled";
  r.failed_node = line.value("node", "");
  r.reason = line.value("reason", "");
  return r;
}

}  // namespace

StatusOr<std::vector<SampleRecord>> ReadManifest(const std::string& path, bool journal) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFoundError("cannot read " + path);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<SampleRecord> records;
  size_t start = 0;
  for (int line_number = 1; start < text.size(); ++line_number) {
    const size_t end = text.find('\n', start);
    const bool complete = end != std::string::npos;
    const std::string line = text.substr(start, complete ? end - start : std::string::npos);
    start = complete ? end + 1 : text.size();
    if (line.empty()) continue;
    StatusOr<SampleRecord> record = ParseManifestLine(line);
    if (!record.ok()) {
      if (journal && !complete) break;  // the line a kill cut short
      return InvalidArgumentError(StrCat() << path << ":" << line_number << ": " << record.status().message());
    }
    records.push_back(*std::move(record));
  }
  return records;
}

StatusOr<std::vector<SampleRecord>> PreviousRunRecords(const std::string& dir, const ShardId& shard) {
  std::vector<SampleRecord> earlier;
  const std::string manifest = (fs::path(dir) / ShardedName("manifest.jsonl", shard)).string();
  if (fs::exists(manifest)) {
    TBP_ASSIGN_OR_RETURN(earlier, ReadManifest(manifest, /*journal=*/false));
  }
  const std::string journal = ManifestJournalPath(dir, shard);
  if (!fs::exists(journal)) return earlier;
  TBP_ASSIGN_OR_RETURN(std::vector<SampleRecord> later, ReadManifest(journal, /*journal=*/true));
  // The journal is in the order samples completed; its run's source order is by sequence.
  std::stable_sort(later.begin(), later.end(),
                   [](const SampleRecord& a, const SampleRecord& b) { return a.sequence < b.sequence; });
  return MergeResumedRecords(earlier, later);
}

std::unordered_set<std::string> DoneSamples(const std::vector<SampleRecord>& records) {
  std::unordered_set<std::string> done;
  for (const SampleRecord& r : records) {
    if (r.done) done.insert(r.sample_token);
  }
  return done;
}

std::vector<SampleRecord> MergeResumedRecords(const std::vector<SampleRecord>& earlier,
                                              const std::vector<SampleRecord>& now) {
  // Both lists are in source order, and a sample in both anchors them: this run's samples
  // up to an anchor go where it was (a rerun scene whose first samples the earlier run never
  // finished), the earlier run's others stay in place, and what is left of this run follows.
  std::map<std::string, size_t> now_index;
  for (size_t i = 0; i < now.size(); ++i) now_index[now[i].sample_token] = i;
  std::vector<SampleRecord> merged;
  std::vector<bool> placed(now.size(), false);
  size_t next_now = 0;
  auto place_up_to = [&](size_t end) {
    for (; next_now < end; ++next_now) {
      if (!placed[next_now]) merged.push_back(now[next_now]);
      placed[next_now] = true;
    }
  };
  std::set<std::string> seen;
  for (const SampleRecord& r : earlier) {
    if (!seen.insert(r.sample_token).second) continue;  // a journal over a manifest may repeat one
    const auto it = now_index.find(r.sample_token);
    if (it == now_index.end()) {
      merged.push_back(r);
    } else {
      place_up_to(it->second + 1);
    }
  }
  place_up_to(now.size());
  for (size_t i = 0; i < merged.size(); ++i) merged[i].sequence = static_cast<int64_t>(i);
  return merged;
}

}  // namespace tbp
