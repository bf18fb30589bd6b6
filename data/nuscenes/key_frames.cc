#include "data/nuscenes/key_frames.h"

#include "core/status.h"

namespace tbp::nuscenes {

std::string_view ChannelOf(const Tables& t, const TableIndex& index, const SampleData& sd) {
  const Row cs = index.Find(Table::kCalibratedSensor, sd.calibrated_sensor_token);
  if (cs == kNoRow) return {};
  const Row sensor = index.Find(Table::kSensor, t.calibrated_sensor[cs].sensor_token);
  if (sensor == kNoRow) return {};
  return t.sensor[sensor].channel;
}

std::vector<SampleSensors> CollectKeyFrames(const Tables& t, const TableIndex& index, std::vector<Problem>* problems) {
  std::vector<SampleSensors> out(t.sample.size());
  for (size_t i = 0; i < t.sample_data.size(); ++i) {
    const SampleData& sd = t.sample_data[i];
    if (!sd.is_key_frame) continue;
    const Row sample = index.Find(Table::kSample, sd.sample_token);
    const std::string_view channel = ChannelOf(t, index, sd);
    if (sample == kNoRow || channel.empty()) continue;
    const int cam = CameraIndex(channel);
    Row* slot = cam >= 0 ? &out[sample].cameras[cam] : (channel == kLidarChannel ? &out[sample].lidar : nullptr);
    if (slot == nullptr) continue;  // radars and other channels are not used
    if (*slot != kNoRow) {
      problems->push_back({"sample_data", std::string(t.Str(sd.token)), "is_key_frame",
                           StrCat() << "second key frame of " << channel << " for sample " << t.Str(sd.sample_token)
                                    << " (the first is " << t.Str(t.sample_data[*slot].token) << ")"});
      continue;
    }
    *slot = static_cast<Row>(i);
  }
  for (size_t s = 0; s < out.size(); ++s) {
    const std::string token(t.Str(t.sample[s].token));
    for (int c = 0; c < kNumCameras; ++c) {
      if (out[s].cameras[c] == kNoRow) {
        problems->push_back({"sample", token, StrCat() << "data[" << kCameraChannels[c] << "]",
                             StrCat() << "no key-frame sample_data for " << kCameraChannels[c]});
      }
    }
    if (out[s].lidar == kNoRow) {
      problems->push_back(
          {"sample", token, StrCat() << "data[" << kLidarChannel << "]",
           StrCat() << "no key-frame sample_data for " << kLidarChannel << " (its ego pose defines the BEV frame)"});
    }
  }
  return out;
}

}  // namespace tbp::nuscenes
