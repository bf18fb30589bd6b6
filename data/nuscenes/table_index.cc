#include "data/nuscenes/table_index.h"

#include "core/status.h"

namespace tbp::nuscenes {
namespace {

template <typename RowT>
void IndexRows(const Tables& t, Table table, const std::vector<RowT>& rows, std::unordered_map<TokenId, Row>* map,
               std::vector<Problem>* problems) {
  map->reserve(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    const TokenId token = rows[i].token;
    // An empty or missing token was already reported by the parser.
    if (token == kEmptyToken) continue;
    auto [it, inserted] = map->emplace(token, static_cast<Row>(i));
    if (!inserted) {
      problems->push_back({TableName(table), std::string(t.Str(token)), "token",
                           StrCat() << "duplicate token (rows " << it->second << " and " << i << ")"});
    }
  }
}

}  // namespace

void TableIndex::Build(const Tables& t, std::vector<Problem>* problems) {
  auto m = [this](Table table) { return &maps_[static_cast<int>(table)]; };
  IndexRows(t, Table::kAttribute, t.attribute, m(Table::kAttribute), problems);
  IndexRows(t, Table::kCalibratedSensor, t.calibrated_sensor, m(Table::kCalibratedSensor), problems);
  IndexRows(t, Table::kCategory, t.category, m(Table::kCategory), problems);
  IndexRows(t, Table::kEgoPose, t.ego_pose, m(Table::kEgoPose), problems);
  IndexRows(t, Table::kInstance, t.instance, m(Table::kInstance), problems);
  IndexRows(t, Table::kLog, t.log, m(Table::kLog), problems);
  IndexRows(t, Table::kMap, t.map, m(Table::kMap), problems);
  IndexRows(t, Table::kSample, t.sample, m(Table::kSample), problems);
  IndexRows(t, Table::kSampleAnnotation, t.sample_annotation, m(Table::kSampleAnnotation), problems);
  IndexRows(t, Table::kSampleData, t.sample_data, m(Table::kSampleData), problems);
  IndexRows(t, Table::kScene, t.scene, m(Table::kScene), problems);
  IndexRows(t, Table::kSensor, t.sensor, m(Table::kSensor), problems);
  IndexRows(t, Table::kVisibility, t.visibility, m(Table::kVisibility), problems);
}

}  // namespace tbp::nuscenes
