// The two nuScenes links as rigid transforms (geometry/rigid.h holds the maths):
// SensorToEgo(calibrated_sensor) maps a sensor's points into the ego frame, EgoToGlobal(ego_pose)
// the ego frame into the global (map) frame. Both read the records' [w, x, y, z] quaternions
// through geometry::QuaternionFromWxyz, so call them on records the checker accepts.
#pragma once

#include "data/nuscenes/tables.h"
#include "geometry/rigid.h"

namespace tbp::nuscenes {

geometry::Rigid SensorToEgo(const CalibratedSensor& cs);
geometry::Rigid EgoToGlobal(const EgoPose& pose);

}  // namespace tbp::nuscenes
