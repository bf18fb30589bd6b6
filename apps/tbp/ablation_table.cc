#include "apps/tbp/ablation_table.h"

#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <vector>

namespace tbp::app {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using Pointer = Json::json_pointer;

// Every number a row averages over seeds, as JSON pointers into a RunRecord.
const std::vector<std::string>& AveragedMetrics() {
  static const std::vector<std::string> metrics = [] {
    std::vector<std::string> m;
    for (const char* metric : {"iou", "vpq", "vrq", "vsq", "present_iou", "iou_flow_warp", "vpq_flow_warp"}) {
      for (const char* range : {"short", "long"}) m.push_back(std::string("/") + metric + "/" + range);
    }
    for (const char* layer : {"drivable", "lane"}) m.push_back(std::string("/hdmap_iou/") + layer + "/long");
    return m;
  }();
  return metrics;
}

Json ReadJson(const fs::path& path) {
  std::ifstream in(path);
  if (!in) return Json();
  Json j = Json::parse(in, nullptr, false);
  return j.is_discarded() ? Json() : j;
}

std::string Percent(double fraction) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(1) << 100.0 * fraction;
  return s.str();
}

// "38.2" for one seed, "38.2 (37.1, 39.3)" for several; "-" where nothing finished.
std::string Cell(const Json& row, const std::string& pointer) {
  const Pointer p(pointer);
  if (!row.contains(p) || !row[p].is_number()) return "-";
  std::string cell = Percent(row[p].get<double>());
  const Json& runs = row.value("seeds", Json::array());
  if (runs.size() > 1) {
    cell += " (";
    for (size_t i = 0; i < runs.size(); ++i) {
      if (i > 0) cell += ", ";
      const bool has = runs[i].value("exit_code", 1) == 0 && runs[i].contains(p) && runs[i][p].is_number();
      cell += has ? Percent(runs[i][p].get<double>()) : "-";
    }
    cell += ")";
  }
  return cell;
}

}  // namespace

Json RunRecord(const std::string& run_dir, long long seed, int exit_code) {
  const fs::path dir(run_dir);
  Json record = {{"seed", seed}, {"exit_code", exit_code}, {"folder", dir.filename().string()}};
  const Json m = ReadJson(dir / "eval" / "metrics.json");
  if (m.is_object()) {
    for (const char* k : {"iou", "vpq", "vrq", "vsq", "hdmap_iou"}) {
      if (m.contains(k)) record[k] = m[k];
    }
    record["samples"] = m.value("num_samples", 0);
    for (const char* range : {"short", "long"}) {
      const Pointer frames("/per_frame/iou/" + std::string(range));
      if (m.contains(frames) && m[frames].is_array() && !m[frames].empty()) {
        record["present_iou"][range] = m[frames][0];
      }
    }
  }
  // The same heads with flow-warped future instances, where tbp ablate re-scored them.
  const Json warped = ReadJson(dir / "eval" / "flow_warp" / "metrics.json");
  if (warped.is_object() && warped.contains("iou") && warped.contains("vpq")) {
    record["iou_flow_warp"] = warped["iou"];
    record["vpq_flow_warp"] = warped["vpq"];
  }
  double train_seconds = 0;
  Json last;
  if (std::ifstream log(dir / "train_log.jsonl"); log) {
    for (std::string line; std::getline(log, line);) {
      Json step = Json::parse(line, nullptr, false);
      if (step.is_discarded() || !step.is_object()) continue;
      train_seconds += step.value("step_s", 0.0) + step.value("data_wait_s", 0.0);
      last = step;
    }
  }
  record["train_seconds"] = train_seconds;
  if (last.is_object()) {
    record["steps"] = last.value("step", 0);
    record["final_train_loss"] = last.value("loss", 0.0);
  }
  return record;
}

Json VariantRow(const Json& identity, const Json& runs) {
  Json row = identity;
  row["seeds"] = runs;
  int done = 0;
  double train_seconds = 0;
  for (const Json& run : runs) {
    train_seconds += run.value("train_seconds", 0.0);
    if (run.value("exit_code", 1) != 0) continue;
    if (done == 0) row["steps"] = run.value("steps", 0);
    ++done;
  }
  row["seeds_done"] = done;
  row["train_seconds"] = train_seconds;
  for (const std::string& pointer : AveragedMetrics()) {
    const Pointer p(pointer);
    double sum = 0;
    int n = 0;
    for (const Json& run : runs) {
      if (run.value("exit_code", 1) == 0 && run.contains(p) && run[p].is_number()) {
        sum += run[p].get<double>();
        ++n;
      }
    }
    if (n > 0 && n == done) row[p] = sum / n;
  }
  return row;
}

std::string AblationMarkdown(const Json& rows, const std::string& val_split) {
  std::ostringstream md;
  md << "Evaluated on split `" << val_split
     << "` (vehicle IoU and VPQ x100, short = central 30 m, long = the whole grid; \"now\" = the present "
        "frame alone; HD-map IoU x100 of drivable area and lanes over the whole grid; \"VPQ fw\" = VPQ of the same "
        "heads with flow-warped future instances instead of FIERY's per-frame decoding). With several seeds "
        "a cell is the mean, then each seed's value in seed order.\n\n";
  md << "| Variant | BEV | Temporal | IoU Short | IoU Long | VPQ Short | VPQ Long | Drivable | Lane | IoU now Short | "
        "VPQ fw Short | VPQ fw Long | Seeds | Steps | Train min |\n";
  md << "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const Json& row : rows) {
    const Json& runs = row.value("seeds", Json::array());
    md << "| " << row.value("variant", "") << " | " << row.value("bev", "-") << " | " << row.value("temporal", "-");
    for (const char* p :
         {"/iou/short", "/iou/long", "/vpq/short", "/vpq/long", "/hdmap_iou/drivable/long", "/hdmap_iou/lane/long",
          "/present_iou/short", "/vpq_flow_warp/short", "/vpq_flow_warp/long"}) {
      md << " | " << Cell(row, p);
    }
    md << " | " << row.value("seeds_done", 0) << "/" << runs.size() << " | " << row.value("steps", 0) << " | "
       << std::fixed << std::setprecision(1) << row.value("train_seconds", 0.0) / 60.0 << " |";
    for (const Json& run : runs) {
      const int code = run.value("exit_code", 1);
      if (code != 0) md << " seed " << run.value("seed", 0LL) << " failed (exit " << code << ")";
    }
    md << "\n";
  }
  return md.str();
}

}  // namespace tbp::app
