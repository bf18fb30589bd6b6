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

}  // namespace tbp::nuscenes
