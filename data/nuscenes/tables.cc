#include "data/nuscenes/tables.h"

namespace tbp::nuscenes {

const char* TableName(Table t) {
  switch (t) {
    case Table::kAttribute: return "attribute";
    case Table::kCalibratedSensor: return "calibrated_sensor";
    case Table::kCategory: return "category";
    case Table::kEgoPose: return "ego_pose";
    case Table::kInstance: return "instance";
    case Table::kLog: return "log";
    case Table::kMap: return "map";
    case Table::kSample: return "sample";
    case Table::kSampleAnnotation: return "sample_annotation";
    case Table::kSampleData: return "sample_data";
    case Table::kScene: return "scene";
    case Table::kSensor: return "sensor";
    case Table::kVisibility: return "visibility";
  }
  return "?";
}

size_t Tables::RowCount(Table t) const {
  switch (t) {
    case Table::kAttribute: return attribute.size();
    case Table::kCalibratedSensor: return calibrated_sensor.size();
    case Table::kCategory: return category.size();
    case Table::kEgoPose: return ego_pose.size();
    case Table::kInstance: return instance.size();
    case Table::kLog: return log.size();
    case Table::kMap: return map.size();
    case Table::kSample: return sample.size();
    case Table::kSampleAnnotation: return sample_annotation.size();
    case Table::kSampleData: return sample_data.size();
    case Table::kScene: return scene.size();
    case Table::kSensor: return sensor.size();
    case Table::kVisibility: return visibility.size();
  }
  return 0;
}

}  // namespace tbp::nuscenes
