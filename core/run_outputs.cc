#include "core/run_outputs.h"

#include <google/protobuf/text_format.h>
#include <google/protobuf/util/json_util.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>

#include "core/graph_config.h"
#include "core/profiler.h"
#include "core/run_journal.h"

namespace tbp {
namespace fs = std::filesystem;

namespace {

Status EnsureDir(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return NotFoundError("cannot create output folder " + dir + ": " + ec.message());
  return OkStatus();
}

}  // namespace

StatusOr<std::string> ResolvedConfigText(const GraphConfig& config) {
  std::string text;
  google::protobuf::TextFormat::Printer printer;
  printer.SetExpandAny(true);
  if (!printer.PrintToString(config, &text)) return InternalError("cannot print graph config");
  return "# Resolved graph of this run (base + overlays + --set).\n" + text;
}

StatusOr<bool> IsResolvedConfig(const std::string& earlier_text, const GraphConfig& config) {
  TBP_ASSIGN_OR_RETURN(const std::string now, ResolvedConfigText(config));
  if (earlier_text == now) return true;
  StatusOr<GraphConfig> earlier = ParseGraphText(earlier_text, "graph.pbtxt");
  if (!earlier.ok()) return false;  // not a graph this version reads: another graph
  TBP_ASSIGN_OR_RETURN(const std::string reprinted, ResolvedConfigText(*earlier));
  return reprinted == now;
}

Status WriteResolvedConfig(const std::string& dir, const GraphConfig& config) {
  TBP_RETURN_IF_ERROR(EnsureDir(dir));
  TBP_ASSIGN_OR_RETURN(const std::string text, ResolvedConfigText(config));
  return WriteFileAtomically((fs::path(dir) / "graph.pbtxt").string(), text);
}

Status WriteRunOutputs(const std::string& dir, const RunResult& result, const ShardId& shard) {
  TBP_RETURN_IF_ERROR(EnsureDir(dir));
  std::string manifest;
  for (const SampleRecord& s : result.samples) manifest += ManifestLine(s) + "\n";
  TBP_RETURN_IF_ERROR(WriteFileAtomically((fs::path(dir) / ShardedName("manifest.jsonl", shard)).string(), manifest));
  if (result.profile.node_size() > 0) {
    std::string json;
    google::protobuf::util::JsonPrintOptions options;
    options.add_whitespace = true;
    options.preserve_proto_field_names = true;
    options.always_print_primitive_fields = true;
    if (!google::protobuf::util::MessageToJsonString(result.profile, &json, options).ok()) {
      return InternalError("cannot print the latency profile as JSON");
    }
    TBP_RETURN_IF_ERROR(WriteFileAtomically((fs::path(dir) / ShardedName("latency.json", shard)).string(), json));
    TBP_RETURN_IF_ERROR(WriteFileAtomically((fs::path(dir) / ShardedName("latency.txt", shard)).string(),
                                            Profiler::FormatTable(result.profile)));
  }
  if (!result.trace_json.empty()) {
    TBP_RETURN_IF_ERROR(
        WriteFileAtomically((fs::path(dir) / ShardedName("profile.json", shard)).string(), result.trace_json));
  }
  return OkStatus();
}

std::string SummarizeRun(const RunResult& result, int max_failures_listed) {
  const int64_t failed = result.failed_count(), cancelled = result.cancelled_count();
  std::string out = StrCat() << result.samples.size() << " samples: " << result.samples.size() - failed - cancelled
                             << " done, " << failed << " failed";
  if (cancelled > 0) out += StrCat() << ", " << cancelled << " cancelled";
  int listed = 0;
  for (const SampleRecord& s : result.samples) {
    if (s.done || s.cancelled) continue;
    if (listed++ == max_failures_listed) {
      out += "\n  ... (see manifest.jsonl)";
      break;
    }
    out += StrCat() << "\n  sample '" << s.sample_token << "' (sequence " << s.sequence << "): " << s.reason;
  }
  return out;
}

}  // namespace tbp
