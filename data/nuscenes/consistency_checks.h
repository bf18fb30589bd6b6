// The format checks that need only the tables (no files): the devkit's load-time checks
// plus ours (docs/data.md).
//
// Contract: CheckConsistency appends one Problem per finding and never stops early:
//  - every foreign key resolves ("" only where the format allows none);
//  - the map table is non-empty, each map has log_tokens, every log is in some map;
//  - prev/next chains of sample, sample_data and sample_annotation are symmetric
//    (a.next = b implies b.prev = a and the reverse), stay within their scene / sensor and
//    scene / instance, and timestamps strictly increase along them;
//  - a scene's sample_data of one sensor, key frames and sweeps (is_key_frame false) alike,
//    form one chain: one row with prev "" (any later one is reported on its prev). A sweep
//    belongs to the scene of its sample_token's sample; nothing else is asked of sweeps;
//  - each scene's chain starts at first_sample_token (prev ""), ends at last_sample_token,
//    has nbr_samples samples, all of that scene, and reaches every sample of the scene;
//    likewise each instance's annotation chain (first/last/nbr_annotations), which may skip
//    samples (an object that leaves the annotated area and comes back, as in nuScenes);
//  - quaternions finite and unit-norm (geometry/rigid.h), translations and sizes finite, sizes > 0,
//    cameras with a 3x3 intrinsic that IntrinsicProblem accepts and positive image size,
//    known modality and location;
//  - scene names are unique (splits select scenes by name);
//  - each sample has exactly one key frame of each of the 6 cameras and of LIDAR_TOP (the
//    sweeps that point to it are not key frames and do not count).
// Duplicate tokens are TableIndex's finding; file checks live in file_checks.h.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "data/nuscenes/key_frames.h"
#include "data/nuscenes/problem.h"
#include "data/nuscenes/table_index.h"
#include "data/nuscenes/tables.h"

namespace tbp::nuscenes {

// What is wrong with a pinhole intrinsic [fx, s, cx; 0, fy, cy; 0, 0, 1] (row-major), or
// nothing: every entry finite, the bottom row exactly (0, 0, 1), focal lengths in
// (0, kMaxFocalPixels], skew and principal point within kMaxFocalPixels. Such a matrix is
// invertible; a zero bottom row, which makes the model's linalg.inv fail, or fx = 1e300,
// which makes every projection collapse, is refused by name. The image decode node and the
// trainer apply it to each camera they read, `tbp check` to every camera row.
inline constexpr double kMaxFocalPixels = 1e5;
std::optional<std::string> IntrinsicProblem(const std::array<double, 9>& k);

// Returns the per-sample key frames it collected (so the loader does not redo the work).
std::vector<SampleSensors> CheckConsistency(const Tables& t, const TableIndex& index, std::vector<Problem>* problems);

}  // namespace tbp::nuscenes
