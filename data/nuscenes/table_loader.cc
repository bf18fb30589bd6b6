#include "data/nuscenes/table_loader.h"

#include <filesystem>

#include "data/nuscenes/json_reader.h"
#include "data/nuscenes/record_reader.h"

namespace tbp::nuscenes {
namespace {

using json = nlohmann::json;

// One parser per table: reads the fields of docs/data.md into the row struct.
void ParseRow(RecordReader& r, Attribute* row) {
  row->token = r.Token();
  row->name = r.Text("name");
  row->description = r.Text("description");
}

void ParseRow(RecordReader& r, CalibratedSensor* row) {
  row->token = r.Token();
  row->sensor_token = r.Ref("sensor_token");
  row->translation = r.Numbers<3>("translation");
  row->rotation = r.Numbers<4>("rotation");
  row->has_intrinsic = r.Intrinsic("camera_intrinsic", &row->camera_intrinsic);
}

void ParseRow(RecordReader& r, Category* row) {
  row->token = r.Token();
  row->name = r.Text("name");
  row->description = r.Text("description");
  row->has_index = r.Has("index");
  if (row->has_index) row->index = static_cast<int32_t>(r.Int("index"));
}

void ParseRow(RecordReader& r, EgoPose* row) {
  row->token = r.Token();
  row->translation = r.Numbers<3>("translation");
  row->rotation = r.Numbers<4>("rotation");
  row->timestamp = r.Int("timestamp");
}

void ParseRow(RecordReader& r, Instance* row) {
  row->token = r.Token();
  row->category_token = r.Ref("category_token");
  row->nbr_annotations = static_cast<int32_t>(r.Int("nbr_annotations"));
  row->first_annotation_token = r.Ref("first_annotation_token");
  row->last_annotation_token = r.Ref("last_annotation_token");
}

void ParseRow(RecordReader& r, Log* row) {
  row->token = r.Token();
  row->logfile = r.Text("logfile");
  row->vehicle = r.Text("vehicle");
  row->date_captured = r.Text("date_captured");
  row->location = r.Text("location", /*interned=*/true);
}

void ParseRow(RecordReader& r, Map* row) {
  row->token = r.Token();
  row->log_tokens = r.RefList("log_tokens", &row->has_log_tokens);
  row->category = r.Text("category", /*interned=*/true);
  row->filename = r.Text("filename");
}

void ParseRow(RecordReader& r, Sample* row) {
  row->token = r.Token();
  row->timestamp = r.Int("timestamp");
  row->scene_token = r.Ref("scene_token");
  row->prev = r.Ref("prev");
  row->next = r.Ref("next");
}

void ParseRow(RecordReader& r, SampleAnnotation* row) {
  row->token = r.Token();
  row->sample_token = r.Ref("sample_token");
  row->instance_token = r.Ref("instance_token");
  row->attribute_tokens = r.RefList("attribute_tokens");
  row->visibility_token = r.Ref("visibility_token");
  row->translation = r.Numbers<3>("translation");
  row->size = r.Numbers<3>("size");
  row->rotation = r.Numbers<4>("rotation");
  row->num_lidar_pts = static_cast<int32_t>(r.Int("num_lidar_pts"));
  row->num_radar_pts = static_cast<int32_t>(r.Int("num_radar_pts"));
  row->prev = r.Ref("prev");
  row->next = r.Ref("next");
}

void ParseRow(RecordReader& r, SampleData* row) {
  row->token = r.Token();
  row->sample_token = r.Ref("sample_token");
  row->ego_pose_token = r.Ref("ego_pose_token");
  row->calibrated_sensor_token = r.Ref("calibrated_sensor_token");
  row->filename = r.Text("filename");
  row->fileformat = r.Text("fileformat", /*interned=*/true);
  row->width = static_cast<int32_t>(r.Int("width"));
  row->height = static_cast<int32_t>(r.Int("height"));
  row->timestamp = r.Int("timestamp");
  row->is_key_frame = r.Bool("is_key_frame");
  row->prev = r.Ref("prev");
  row->next = r.Ref("next");
}

void ParseRow(RecordReader& r, Scene* row) {
  row->token = r.Token();
  row->name = r.Text("name");
  row->description = r.Text("description");
  row->log_token = r.Ref("log_token");
  row->nbr_samples = static_cast<int32_t>(r.Int("nbr_samples"));
  row->first_sample_token = r.Ref("first_sample_token");
  row->last_sample_token = r.Ref("last_sample_token");
}

void ParseRow(RecordReader& r, Sensor* row) {
  row->token = r.Token();
  row->channel = r.Text("channel", /*interned=*/true);
  row->modality = r.Text("modality", /*interned=*/true);
}

void ParseRow(RecordReader& r, Visibility* row) {
  row->token = r.Token();
  row->level = r.Text("level", /*interned=*/true);
  row->description = r.Text("description");
}

template <typename RowT>
void LoadOne(const std::string& dataroot, const std::string& version, Table table, std::vector<RowT>* rows,
             Tables* tables, std::vector<Problem>* problems) {
  const std::string path = TablePath(dataroot, version, table);
  const char* name = TableName(table);
  Status s = ForEachRecord(path, [&](const json& record, size_t index) {
    RecordReader reader(record, name, index, &tables->tokens, &tables->text, problems);
    RowT row;
    if (reader.is_object()) ParseRow(reader, &row);
    rows->push_back(std::move(row));
  });
  if (!s.ok()) {
    const std::string what =
        s.code() == StatusCode::kNotFound ? std::string(StrCat() << "missing table file " << path) : s.message();
    problems->push_back({name, "", "", what});
  }
  rows->shrink_to_fit();
}

}  // namespace

std::string TablePath(const std::string& dataroot, const std::string& version, Table table) {
  return (std::filesystem::path(dataroot) / version / (std::string(TableName(table)) + ".json")).string();
}

bool LoadTables(const std::string& dataroot, const std::string& version, Tables* t, std::vector<Problem>* problems) {
  const std::filesystem::path dir = std::filesystem::path(dataroot) / version;
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    problems->push_back({version, "", "", StrCat() << "no such version folder: " << dir.string()});
    return false;
  }
  LoadOne(dataroot, version, Table::kAttribute, &t->attribute, t, problems);
  LoadOne(dataroot, version, Table::kCalibratedSensor, &t->calibrated_sensor, t, problems);
  LoadOne(dataroot, version, Table::kCategory, &t->category, t, problems);
  LoadOne(dataroot, version, Table::kEgoPose, &t->ego_pose, t, problems);
  LoadOne(dataroot, version, Table::kInstance, &t->instance, t, problems);
  LoadOne(dataroot, version, Table::kLog, &t->log, t, problems);
  LoadOne(dataroot, version, Table::kMap, &t->map, t, problems);
  LoadOne(dataroot, version, Table::kSample, &t->sample, t, problems);
  LoadOne(dataroot, version, Table::kSampleAnnotation, &t->sample_annotation, t, problems);
  LoadOne(dataroot, version, Table::kSampleData, &t->sample_data, t, problems);
  LoadOne(dataroot, version, Table::kScene, &t->scene, t, problems);
  LoadOne(dataroot, version, Table::kSensor, &t->sensor, t, problems);
  LoadOne(dataroot, version, Table::kVisibility, &t->visibility, t, problems);
  return true;
}

}  // namespace tbp::nuscenes
