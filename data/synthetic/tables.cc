#include "data/synthetic/tables.h"

#include <fstream>

#include "data/synthetic/rng.h"

namespace tbp::synthetic {

const char* const kTableNames[13] = {
    "attribute", "calibrated_sensor", "category",    "ego_pose", "instance", "log",       "map",
    "sample",    "sample_annotation", "sample_data", "scene",    "sensor",   "visibility"};

namespace {

struct Named {
  const char* name;
  const char* description;
};

const Named kCategories[] = {
    {"animal", "All animals, e.g. cats, rats, dogs, deer, birds."},
    {"human.pedestrian.adult", "Adult subcategory."},
    {"human.pedestrian.child", "Child subcategory."},
    {"human.pedestrian.construction_worker", "Construction worker"},
    {"human.pedestrian.personal_mobility", "A small electric or self-propelled vehicle."},
    {"human.pedestrian.police_officer", "Police officer."},
    {"human.pedestrian.stroller", "Strollers."},
    {"human.pedestrian.wheelchair", "Wheelchairs."},
    {"movable_object.barrier", "Temporary road barrier placed in the scene."},
    {"movable_object.debris", "Movable object that is left on the driveable surface."},
    {"movable_object.pushable_pullable", "Objects that a pedestrian may push or pull."},
    {"movable_object.trafficcone", "All types of traffic cone."},
    {"static_object.bicycle_rack", "Area or device intended to park or secure the bicycles."},
    {"vehicle.bicycle", "Human or electric powered 2-wheeled vehicle."},
    {"vehicle.bus.bendy", "Bendy bus subcategory."},
    {"vehicle.bus.rigid", "Rigid bus subcategory."},
    {"vehicle.car", "Vehicle designed primarily for personal use."},
    {"vehicle.construction", "Vehicles primarily designed for construction."},
    {"vehicle.emergency.ambulance", "All types of ambulances."},
    {"vehicle.emergency.police", "All types of police vehicles."},
    {"vehicle.motorcycle", "Gasoline or electric powered 2-wheeled vehicle."},
    {"vehicle.trailer", "Any vehicle trailer."},
    {"vehicle.truck", "Vehicles primarily designed to haul cargo."},
};

const Named kAttributes[] = {
    {"vehicle.moving", "Vehicle is moving."},
    {"vehicle.stopped", "Vehicle, with a driver/rider in/on it, is currently stationary."},
    {"vehicle.parked", "Vehicle is stationary (usually for longer duration) with no immediate intent to move."},
    {"cycle.with_rider", "There is someone riding the bicycle or motorcycle."},
    {"cycle.without_rider", "There is NO one riding the bicycle or motorcycle."},
    {"pedestrian.sitting_lying_down", "The human is sitting or lying down."},
    {"pedestrian.standing", "The human is standing."},
    {"pedestrian.moving", "The human is moving."},
};

const Named kVisibility[] = {
    {"v0-40", "visibility of whole object is between 0 and 40%"},
    {"v40-60", "visibility of whole object is between 40 and 60%"},
    {"v60-80", "visibility of whole object is between 60 and 80%"},
    {"v80-100", "visibility of whole object is between 80 and 100%"},
};

}  // namespace

void NuScenesTables::AddStaticTables(const std::vector<std::string>& sensor_channels) {
  for (const Named& c : kCategories) {
    Add("category", {{"token", CategoryToken(c.name)}, {"name", c.name}, {"description", c.description}});
  }
  for (const Named& a : kAttributes) {
    Add("attribute", {{"token", AttributeToken(a.name)}, {"name", a.name}, {"description", a.description}});
  }
  for (int i = 0; i < 4; ++i) {
    Add("visibility", {{"token", std::to_string(i + 1)},
                       {"level", kVisibility[i].name},
                       {"description", kVisibility[i].description}});
  }
  for (const std::string& ch : sensor_channels) {
    const bool camera = ch.rfind("CAM_", 0) == 0;
    Add("sensor", {{"token", SensorToken(ch)}, {"channel", ch}, {"modality", camera ? "camera" : "lidar"}});
  }
}

void NuScenesTables::Add(const std::string& table, nlohmann::ordered_json record) {
  auto& t = tables_[table];
  if (t.is_null()) t = nlohmann::ordered_json::array();
  t.push_back(std::move(record));
}

const nlohmann::ordered_json& NuScenesTables::Table(const std::string& table) const {
  static const nlohmann::ordered_json kEmpty = nlohmann::ordered_json::array();
  const auto it = tables_.find(table);
  return it == tables_.end() ? kEmpty : it->second;
}

std::string NuScenesTables::CategoryToken(const std::string& name) const {
  return tokens_.Make("category", HashString(name));
}
std::string NuScenesTables::AttributeToken(const std::string& name) const {
  return tokens_.Make("attribute", HashString(name));
}
std::string NuScenesTables::SensorToken(const std::string& channel) const {
  return tokens_.Make("sensor", HashString(channel));
}

Status WriteJsonFile(const std::string& path, const nlohmann::ordered_json& doc) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return NotFoundError(StrCat() << "cannot write " << path);
  f << doc.dump(1) << "\n";
  if (!f) return DataLossError(StrCat() << "short write to " << path);
  return OkStatus();
}

Status NuScenesTables::WriteAll(const std::string& table_root) const {
  for (const char* name : kTableNames) {
    TBP_RETURN_IF_ERROR(WriteJsonFile(table_root + "/" + name + ".json", Table(name)));
  }
  return OkStatus();
}

}  // namespace tbp::synthetic
