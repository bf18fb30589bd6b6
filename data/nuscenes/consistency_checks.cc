#include "data/nuscenes/consistency_checks.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <unordered_map>

#include "core/status.h"
#include "geometry/rigid.h"

namespace tbp::nuscenes {
namespace {

// The name a problem gives a row: its token, or "#<row>" when it has none.
std::string RowName(const Tables& t, TokenId token, size_t row) {
  return token == kEmptyToken ? std::string(StrCat() << "#" << row) : std::string(t.Str(token));
}

class Checker {
 public:
  Checker(const Tables& t, const TableIndex& index, std::vector<Problem>* problems)
      : t_(t), index_(index), problems_(problems) {}

  void Add(Table table, TokenId token, size_t row, std::string field, std::string message) {
    problems_->push_back({TableName(table), RowName(t_, token, row), std::move(field), std::move(message)});
  }

  // Reports when `ref` does not resolve in `to`; "" is fine only if `optional`.
  Row Ref(Table from, TokenId token, size_t row, const char* field, TokenId ref, Table to, bool optional = false) {
    if (ref == kEmptyToken) {
      if (!optional) Add(from, token, row, field, StrCat() << "empty, expected a " << TableName(to) << " token");
      return kNoRow;
    }
    const Row target = index_.Find(to, ref);
    if (target == kNoRow) {
      Add(from, token, row, field, StrCat() << "unknown " << TableName(to) << " token '" << t_.Str(ref) << "'");
    }
    return target;
  }

  void ForeignKeys() {
    for (size_t i = 0; i < t_.calibrated_sensor.size(); ++i) {
      const auto& r = t_.calibrated_sensor[i];
      Ref(Table::kCalibratedSensor, r.token, i, "sensor_token", r.sensor_token, Table::kSensor);
    }
    for (size_t i = 0; i < t_.instance.size(); ++i) {
      const auto& r = t_.instance[i];
      Ref(Table::kInstance, r.token, i, "category_token", r.category_token, Table::kCategory);
      Ref(Table::kInstance, r.token, i, "first_annotation_token", r.first_annotation_token, Table::kSampleAnnotation);
      Ref(Table::kInstance, r.token, i, "last_annotation_token", r.last_annotation_token, Table::kSampleAnnotation);
    }
    for (size_t i = 0; i < t_.map.size(); ++i) {
      const auto& r = t_.map[i];
      for (TokenId log : r.log_tokens) Ref(Table::kMap, r.token, i, "log_tokens", log, Table::kLog);
    }
    for (size_t i = 0; i < t_.sample.size(); ++i) {
      const auto& r = t_.sample[i];
      Ref(Table::kSample, r.token, i, "scene_token", r.scene_token, Table::kScene);
      Ref(Table::kSample, r.token, i, "prev", r.prev, Table::kSample, true);
      Ref(Table::kSample, r.token, i, "next", r.next, Table::kSample, true);
    }
    for (size_t i = 0; i < t_.sample_annotation.size(); ++i) {
      const auto& r = t_.sample_annotation[i];
      const Table a = Table::kSampleAnnotation;
      Ref(a, r.token, i, "sample_token", r.sample_token, Table::kSample);
      Ref(a, r.token, i, "instance_token", r.instance_token, Table::kInstance);
      for (TokenId attr : r.attribute_tokens) Ref(a, r.token, i, "attribute_tokens", attr, Table::kAttribute);
      Ref(a, r.token, i, "visibility_token", r.visibility_token, Table::kVisibility, true);
      Ref(a, r.token, i, "prev", r.prev, a, true);
      Ref(a, r.token, i, "next", r.next, a, true);
    }
    for (size_t i = 0; i < t_.sample_data.size(); ++i) {
      const auto& r = t_.sample_data[i];
      const Table d = Table::kSampleData;
      Ref(d, r.token, i, "sample_token", r.sample_token, Table::kSample);
      Ref(d, r.token, i, "ego_pose_token", r.ego_pose_token, Table::kEgoPose);
      Ref(d, r.token, i, "calibrated_sensor_token", r.calibrated_sensor_token, Table::kCalibratedSensor);
      Ref(d, r.token, i, "prev", r.prev, d, true);
      Ref(d, r.token, i, "next", r.next, d, true);
    }
    for (size_t i = 0; i < t_.scene.size(); ++i) {
      const auto& r = t_.scene[i];
      Ref(Table::kScene, r.token, i, "log_token", r.log_token, Table::kLog);
      Ref(Table::kScene, r.token, i, "first_sample_token", r.first_sample_token, Table::kSample);
      Ref(Table::kScene, r.token, i, "last_sample_token", r.last_sample_token, Table::kSample);
    }
  }

  // MapMask needs a map, map[0] needs log_tokens, and log['map_token'] needs
  // every log in some map.
  void Maps() {
    if (t_.map.empty()) {
      problems_->push_back({"map", "", "", "the map table is empty (every log needs a map)"});
    }
    std::vector<bool> covered(t_.log.size(), false);
    for (size_t i = 0; i < t_.map.size(); ++i) {
      const auto& m = t_.map[i];
      if (!m.has_log_tokens) continue;  // the parser reported the missing field
      for (TokenId log : m.log_tokens) {
        const Row row = index_.Find(Table::kLog, log);
        if (row != kNoRow) covered[row] = true;
      }
    }
    for (size_t i = 0; i < t_.log.size(); ++i) {
      if (!covered[i]) Add(Table::kLog, t_.log[i].token, i, "token", "log is in no map's log_tokens");
    }
  }

  // Symmetric prev/next, same group, increasing timestamps. A group of 0 is unknown (its link
  // dangles, which the foreign-key check reports) and matches any.
  template <typename RowT, typename GroupFn, typename TimeFn>
  void Chain(Table table, const std::vector<RowT>& rows, const char* group_name, GroupFn group, TimeFn timestamp) {
    for (size_t i = 0; i < rows.size(); ++i) {
      const RowT& a = rows[i];
      if (a.token == kEmptyToken) continue;
      const Row next = index_.Find(table, a.next);
      if (next != kNoRow) {
        const RowT& b = rows[next];
        if (b.prev != a.token) {
          Add(table, b.token, next, "prev",
              StrCat() << "is '" << t_.Str(b.prev) << "' but " << t_.Str(a.token) << ".next points here");
        }
        if (group(a) != group(b) && group(a) != 0 && group(b) != 0) {
          Add(table, a.token, i, "next", StrCat() << "links to a row of another " << group_name);
        }
        const int64_t ta = timestamp(a), tb = timestamp(b);
        if (ta != kUnknownTime && tb != kUnknownTime && tb <= ta) {
          Add(table, b.token, next, "timestamp",
              StrCat() << tb << " does not increase along the chain (prev " << t_.Str(a.token) << " has " << ta << ")");
        }
      }
      const Row prev = index_.Find(table, a.prev);
      if (prev != kNoRow && rows[prev].next != a.token) {
        Add(table, rows[prev].token, prev, "next",
            StrCat() << "is '" << t_.Str(rows[prev].next) << "' but " << t_.Str(a.token) << ".prev points here");
      }
    }
  }

  // The chain each sample_data row belongs on: its sensor and its sample's scene (a sweep's
  // sample is a key frame of the same scene), packed in one key; 0 when either link dangles.
  // Computed once: trainval has 2.6 million rows, and the chain checks ask for each several times.
  void GroupSampleData() {
    sample_data_group_.assign(t_.sample_data.size(), 0);
    for (size_t i = 0; i < t_.sample_data.size(); ++i) {
      const SampleData& sd = t_.sample_data[i];
      const Row cs = index_.Find(Table::kCalibratedSensor, sd.calibrated_sensor_token);
      const Row sample = index_.Find(Table::kSample, sd.sample_token);
      if (cs == kNoRow || sample == kNoRow) continue;
      const TokenId sensor = t_.calibrated_sensor[cs].sensor_token, scene = t_.sample[sample].scene_token;
      if (sensor != kEmptyToken && scene != kEmptyToken)
        sample_data_group_[i] = static_cast<uint64_t>(sensor) << 32 | scene;
    }
  }
  uint64_t SampleDataGroup(const SampleData& sd) const { return sample_data_group_[&sd - t_.sample_data.data()]; }

  void Chains() {
    Chain(
        Table::kSample, t_.sample, "scene", [](const Sample& s) { return s.scene_token; },
        [](const Sample& s) { return s.timestamp; });
    Chain(
        Table::kSampleData, t_.sample_data, "sensor or scene",
        [this](const SampleData& sd) { return SampleDataGroup(sd); },
        [](const SampleData& sd) { return sd.timestamp; });
    Chain(
        Table::kSampleAnnotation, t_.sample_annotation, "instance",
        [](const SampleAnnotation& a) { return a.instance_token; },
        [this](const SampleAnnotation& a) {
          const Row s = index_.Find(Table::kSample, a.sample_token);
          return s == kNoRow ? kUnknownTime : t_.sample[s].timestamp;
        });
  }

  // The sample_data of one sensor in one scene, sweeps and key frames alike, form a single
  // chain: the link checks above pass a chain that falls into pieces with consistent links
  // (key frames that skip their sweeps, a run of sweeps whose ends point nowhere), which a
  // reader walking prev/next would cut short. The earliest row with prev "" starts the chain;
  // every other one is reported, on its prev. (A cycle has no start, but cannot increase in
  // time, so the timestamp check reports it.)
  void SampleDataChains() {
    std::unordered_map<uint64_t, Row> first_start;
    for (size_t i = 0; i < t_.sample_data.size(); ++i) {
      const SampleData& sd = t_.sample_data[i];
      const uint64_t group = SampleDataGroup(sd);
      if (sd.token == kEmptyToken || sd.prev != kEmptyToken || group == 0) continue;
      auto [it, inserted] = first_start.emplace(group, static_cast<Row>(i));
      if (!inserted && sd.timestamp < t_.sample_data[it->second].timestamp) it->second = static_cast<Row>(i);
    }
    for (size_t i = 0; i < t_.sample_data.size(); ++i) {
      const SampleData& sd = t_.sample_data[i];
      const uint64_t group = SampleDataGroup(sd);
      if (sd.token == kEmptyToken || sd.prev != kEmptyToken || group == 0) continue;
      const Row first = first_start.at(group);
      if (first == i) continue;
      const Row sample = index_.Find(Table::kSample, sd.sample_token);
      const Row scene = index_.Find(Table::kScene, t_.sample[sample].scene_token);
      const std::string scene_name =
          scene == kNoRow ? std::string(t_.Str(t_.sample[sample].scene_token)) : std::string(t_.scene[scene].name);
      Add(Table::kSampleData, sd.token, i, "prev",
          StrCat() << "empty, so a second chain of its sensor starts here in scene " << scene_name
                   << " (the chain starts at " << t_.Str(t_.sample_data[first].token)
                   << "); a scene's sample_data of one sensor, sweeps included, "
                   << "form one prev/next chain");
    }
  }

  // Walks a first -> next chain as the devkit's users do; Owner(row) must be `owner`.
  template <typename RowT, typename OwnerFn>
  void Walk(Table owner_table, TokenId owner_token, size_t owner_row, Table table, const std::vector<RowT>& rows,
            TokenId first, TokenId last, int64_t expected_count, const char* count_field, const char* first_field,
            const char* last_field, const char* owner_field, OwnerFn owner_of, std::vector<bool>* reached) {
    Row row = index_.Find(table, first);
    if (row == kNoRow) return;  // reported as a foreign key
    if (rows[row].prev != kEmptyToken) {
      Add(owner_table, owner_token, owner_row, first_field,
          StrCat() << "the first row " << t_.Str(first) << " has prev '" << t_.Str(rows[row].prev) << "'");
    }
    int64_t count = 0;
    Row end = kNoRow;
    while (row != kNoRow) {
      if ((*reached)[row]) {
        Add(owner_table, owner_token, owner_row, first_field,
            StrCat() << "the next chain revisits " << t_.Str(rows[row].token) << " (a cycle or a shared chain)");
        break;
      }
      (*reached)[row] = true;
      ++count;
      end = row;
      if (owner_of(rows[row]) != owner_token) {
        Add(table, rows[row].token, row, owner_field,
            StrCat() << "is '" << t_.Str(owner_of(rows[row])) << "' but the row is on the chain of "
                     << t_.Str(owner_token));
      }
      row = index_.Find(table, rows[row].next);
    }
    if (end != kNoRow && rows[end].token != last && index_.Find(table, last) != kNoRow) {
      Add(owner_table, owner_token, owner_row, last_field,
          StrCat() << "is " << t_.Str(last) << " but the chain from " << first_field << " ends at "
                   << t_.Str(rows[end].token));
    }
    if (count != expected_count) {
      Add(owner_table, owner_token, owner_row, count_field,
          StrCat() << "is " << expected_count << " but the chain has " << count);
    }
  }

  void ScenesAndInstances() {
    std::vector<bool> reached(t_.sample.size(), false);
    for (size_t i = 0; i < t_.scene.size(); ++i) {
      const Scene& s = t_.scene[i];
      Walk(
          Table::kScene, s.token, i, Table::kSample, t_.sample, s.first_sample_token, s.last_sample_token,
          s.nbr_samples, "nbr_samples", "first_sample_token", "last_sample_token", "scene_token",
          [](const Sample& x) { return x.scene_token; }, &reached);
    }
    for (size_t i = 0; i < t_.sample.size(); ++i) {
      if (!reached[i] && index_.Find(Table::kScene, t_.sample[i].scene_token) != kNoRow) {
        Add(Table::kSample, t_.sample[i].token, i, "scene_token", "not reachable from its scene's first_sample_token");
      }
    }
    std::vector<bool> reached_ann(t_.sample_annotation.size(), false);
    for (size_t i = 0; i < t_.instance.size(); ++i) {
      const Instance& s = t_.instance[i];
      Walk(
          Table::kInstance, s.token, i, Table::kSampleAnnotation, t_.sample_annotation, s.first_annotation_token,
          s.last_annotation_token, s.nbr_annotations, "nbr_annotations", "first_annotation_token",
          "last_annotation_token", "instance_token", [](const SampleAnnotation& x) { return x.instance_token; },
          &reached_ann);
    }
    for (size_t i = 0; i < t_.sample_annotation.size(); ++i) {
      if (!reached_ann[i] && index_.Find(Table::kInstance, t_.sample_annotation[i].instance_token) != kNoRow) {
        Add(Table::kSampleAnnotation, t_.sample_annotation[i].token, i, "instance_token",
            "not reachable from its instance's first_annotation_token");
      }
    }
  }

  void Quaternion(Table table, TokenId token, size_t row, const QuatWxyz& q) {
    if (auto p = geometry::QuaternionProblem(q)) Add(table, token, row, "rotation", *p);
  }
  template <size_t N>
  void Finite(Table table, TokenId token, size_t row, const char* field, const std::array<double, N>& v) {
    for (double x : v) {
      if (!std::isfinite(x)) {
        Add(table, token, row, field, "not finite (NaN, null or infinite)");
        return;
      }
    }
  }

  void Geometry() {
    for (size_t i = 0; i < t_.calibrated_sensor.size(); ++i) {
      const auto& r = t_.calibrated_sensor[i];
      Quaternion(Table::kCalibratedSensor, r.token, i, r.rotation);
      Finite(Table::kCalibratedSensor, r.token, i, "translation", r.translation);
      const Row sensor = index_.Find(Table::kSensor, r.sensor_token);
      if (sensor == kNoRow || t_.sensor[sensor].modality != "camera") continue;
      const auto& k = r.camera_intrinsic;
      if (!r.has_intrinsic) {
        Add(Table::kCalibratedSensor, r.token, i, "camera_intrinsic", "a camera needs a 3x3 intrinsic");
      } else if (auto problem = IntrinsicProblem(k)) {
        Add(Table::kCalibratedSensor, r.token, i, "camera_intrinsic", *problem);
      }
    }
    for (size_t i = 0; i < t_.ego_pose.size(); ++i) {
      const auto& r = t_.ego_pose[i];
      Quaternion(Table::kEgoPose, r.token, i, r.rotation);
      Finite(Table::kEgoPose, r.token, i, "translation", r.translation);
    }
    for (size_t i = 0; i < t_.sample_annotation.size(); ++i) {
      const auto& r = t_.sample_annotation[i];
      Quaternion(Table::kSampleAnnotation, r.token, i, r.rotation);
      Finite(Table::kSampleAnnotation, r.token, i, "translation", r.translation);
      if (!std::all_of(r.size.begin(), r.size.end(), [](double x) { return std::isfinite(x) && x > 0; })) {
        Add(Table::kSampleAnnotation, r.token, i, "size", "width, length, height must be finite and positive");
      }
    }
    for (size_t i = 0; i < t_.sample_data.size(); ++i) {
      const auto& r = t_.sample_data[i];
      const Row cs = index_.Find(Table::kCalibratedSensor, r.calibrated_sensor_token);
      const Row sensor = cs == kNoRow ? kNoRow : index_.Find(Table::kSensor, t_.calibrated_sensor[cs].sensor_token);
      if (sensor != kNoRow && t_.sensor[sensor].modality == "camera" && (r.width <= 0 || r.height <= 0)) {
        Add(Table::kSampleData, r.token, i, r.width <= 0 ? "width" : "height",
            StrCat() << "a camera image needs a positive size, got " << r.width << "x" << r.height);
      }
    }
  }

  void Enums() {
    for (size_t i = 0; i < t_.sensor.size(); ++i) {
      const auto& m = t_.sensor[i].modality;
      if (m != "camera" && m != "lidar" && m != "radar") {
        Add(Table::kSensor, t_.sensor[i].token, i, "modality",
            StrCat() << "'" << m << "' is not camera, lidar or radar");
      }
    }
    static constexpr std::array<std::string_view, 4> kLocations = {"singapore-onenorth", "singapore-hollandvillage",
                                                                   "singapore-queenstown", "boston-seaport"};
    for (size_t i = 0; i < t_.log.size(); ++i) {
      const auto& loc = t_.log[i].location;
      if (std::find(kLocations.begin(), kLocations.end(), loc) == kLocations.end()) {
        Add(Table::kLog, t_.log[i].token, i, "location",
            StrCat() << "'" << loc << "' is not a nuScenes location (the map expansion has 4)");
      }
    }
  }

  // Splits select scenes by name, so a name must pick one scene.
  void SceneNames() {
    std::unordered_map<std::string_view, size_t> first;
    for (size_t i = 0; i < t_.scene.size(); ++i) {
      const Scene& s = t_.scene[i];
      if (s.name.empty()) continue;  // the parser reported a missing name
      auto [it, inserted] = first.emplace(s.name, i);
      if (!inserted) {
        Add(Table::kScene, s.token, i, "name",
            StrCat() << "'" << s.name << "' is also the name of scene "
                     << RowName(t_, t_.scene[it->second].token, it->second));
      }
    }
  }

  static constexpr int64_t kUnknownTime = INT64_MIN;

 private:
  const Tables& t_;
  const TableIndex& index_;
  std::vector<Problem>* problems_;
  std::vector<uint64_t> sample_data_group_;  // per sample_data row, by GroupSampleData
};

}  // namespace

std::optional<std::string> IntrinsicProblem(const std::array<double, 9>& k) {
  for (double x : k) {
    if (!std::isfinite(x)) return std::string("not finite (NaN, null or infinite)");
  }
  if (k[6] != 0 || k[7] != 0 || k[8] != 1) {
    return std::string(StrCat() << "bottom row must be (0, 0, 1), got (" << k[6] << ", " << k[7] << ", " << k[8]
                                << ")");
  }
  if (!(k[0] > 0 && k[0] <= kMaxFocalPixels && k[4] > 0 && k[4] <= kMaxFocalPixels)) {
    return std::string(StrCat() << "focal lengths must be in (0, " << kMaxFocalPixels << "] pixels, got fx " << k[0]
                                << ", fy " << k[4]);
  }
  if (k[3] != 0 || std::abs(k[1]) > kMaxFocalPixels || std::abs(k[2]) > kMaxFocalPixels ||
      std::abs(k[5]) > kMaxFocalPixels) {
    return std::string(StrCat() << "not a pinhole intrinsic (row 2 must start with 0; skew and principal point within "
                                << kMaxFocalPixels << " pixels)");
  }
  return std::nullopt;
}

std::vector<SampleSensors> CheckConsistency(const Tables& t, const TableIndex& index, std::vector<Problem>* problems) {
  Checker c(t, index, problems);
  c.ForeignKeys();
  c.Maps();
  c.GroupSampleData();  // Chains and SampleDataChains read the groups
  c.Chains();
  c.SampleDataChains();
  c.ScenesAndInstances();
  c.Geometry();
  c.Enums();
  c.SceneNames();
  return CollectKeyFrames(t, index, problems);
}

}  // namespace tbp::nuscenes
