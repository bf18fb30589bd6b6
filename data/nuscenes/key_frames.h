// Per sample, the key-frame sample_data row of each camera (in kCameraChannels order) and
// of LIDAR_TOP: what the devkit builds as sample['data'][channel].
//
// Contract: CollectKeyFrames returns one SampleSensors per sample row; sweeps (is_key_frame
// false), which share their sample_token with key frames, are not collected. A key-frame
// sample_data reaches its channel through calibrated_sensor -> sensor; rows whose links
// dangle are skipped here (the foreign-key check reports them). Reported: a second key
// frame for the same sample and channel (on the later sample_data, field is_key_frame),
// and a sample without one of the 6 cameras or LIDAR_TOP (on the sample, field
// "data[<CHANNEL>]"). Missing entries stay kNoRow.
#pragma once

#include <array>
#include <vector>

#include "data/nuscenes/channels.h"
#include "data/nuscenes/problem.h"
#include "data/nuscenes/table_index.h"
#include "data/nuscenes/tables.h"

namespace tbp::nuscenes {

struct SampleSensors {
  std::array<Row, kNumCameras> cameras;  // sample_data rows
  Row lidar = kNoRow;                    // sample_data row of LIDAR_TOP
  SampleSensors() { cameras.fill(kNoRow); }
};

std::vector<SampleSensors> CollectKeyFrames(const Tables& t, const TableIndex& index, std::vector<Problem>* problems);

// The channel of a sample_data row ("" when its calibrated_sensor or sensor dangles).
std::string_view ChannelOf(const Tables& t, const TableIndex& index, const SampleData& sd);

}  // namespace tbp::nuscenes
