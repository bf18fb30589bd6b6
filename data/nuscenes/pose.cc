#include "data/nuscenes/pose.h"

namespace tbp::nuscenes {

geometry::Rigid SensorToEgo(const CalibratedSensor& cs) { return geometry::MakeRigid(cs.translation, cs.rotation); }

geometry::Rigid EgoToGlobal(const EgoPose& pose) { return geometry::MakeRigid(pose.translation, pose.rotation); }

}  // namespace tbp::nuscenes
