// The format checks that need only the tables (no files): the devkit's load-time checks
// plus ours (docs/data.md).
//
// Contract: CheckConsistency appends one Problem per finding and never stops early:
//  - every foreign key resolves ("" only where the format allows none);
//  - the map table is non-empty, each map has log_tokens, every log is in some map;
//  - prev/next chains of sample, sample_data and sample_annotation are symmetric
//    (a.next = b implies b.prev = a and the reverse), stay within their scene / sensor /
//    instance, and timestamps strictly increase along them;
//  - each scene's chain starts at first_sample_token (prev ""), ends at last_sample_token,
//    has nbr_samples samples, all of that scene, and reaches every sample of the scene;
//    likewise each instance's annotation chain (first/last/nbr_annotations);
//  - quaternions finite and unit-norm (geometry/rigid.h), translations and sizes finite, sizes > 0,
//    cameras with a 3x3 intrinsic and positive image size, known modality and location;
//  - scene names are unique (splits select scenes by name);
//  - each sample has exactly one key frame of each of the 6 cameras and of LIDAR_TOP.
// Duplicate tokens are TableIndex's finding; file checks live in file_checks.h.
#pragma once

#include <vector>

#include "data/nuscenes/key_frames.h"
#include "data/nuscenes/problem.h"
#include "data/nuscenes/table_index.h"
#include "data/nuscenes/tables.h"

namespace tbp::nuscenes {

// Returns the per-sample key frames it collected (so the loader does not redo the work).
std::vector<SampleSensors> CheckConsistency(const Tables& t, const TableIndex& index, std::vector<Problem>* problems);

}  // namespace tbp::nuscenes
