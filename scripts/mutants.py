#!/usr/bin/python3
"""The mutation check: do the tests notice when the code quietly computes something else?

  scripts/mutants.py [--work DIR] [--only ID,ID...] [--list]

Each mutant below is a one-line bug of the kind a careless edit or a refactor makes (a strict
comparison made loose, a sign, an axis, an off-by-one, a protocol constant), with the tests
expected to catch it. The script works on a scratch copy of the tree (WORK/tree, default
build/mutants/tree: the tracked and untracked files git does not ignore, synced on every run)
with its own build (WORK/tree/build; ccache makes its first build mostly cache hits), so the
working tree and build/ are never touched. For every mutant it
  1. checks that the original text occurs exactly once in its file;
  2. writes the mutated line into the copy, rebuilds incrementally (cmake --build), runs the
     mutant's tests through ctest, and records which of them failed;
  3. restores the file byte for byte (also on Ctrl-C or an error).
Before the first mutant every listed test must pass on the unmutated copy. It prints, and writes
to WORK/mutants.md and WORK/mutants.json, a table: mutant, caught by, seconds (build + tests). A
mutant is caught when at least one of its tests fails; one that does not build is a problem of
this list, not caught. The goal is at least 90 % caught; a mutant that survives gets a test, or
a line in EQUIVALENT saying why no test can tell it from the original. Exit 0 when every mutant
that builds is caught (or equivalent), 1 otherwise.

Not run by CI: a mutant costs a compile, the relinks and its tests, 6 to 90 seconds on 2 cores;
the whole list about 30 minutes, plus about 10 for the copy's first build (docs/testing.md).
Debian's /usr/bin/python3.
"""
import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class Mutant:
    def __init__(self, id, path, original, mutated, breaks, tests):
        self.id, self.path, self.original, self.mutated, self.breaks, self.tests = (
            id, path, original, mutated, breaks, tests)


PINNED = "tbp_pinned_outputs"

MUTANTS = [
    # --- core: the engine ------------------------------------------------------------------
    Mutant("core-shard-name", "core/shard_outputs.cc", '<< ".shard-" << shard.index << "-of-"',
           '<< ".shard-" << shard.index + 1 << "-of-"', "shard files numbered from 1",
           ["ShardOutputsTest.NamesCarryTheShard"]),
    Mutant("core-merge-sequence", "core/shard_outputs.cc", 'line["sequence"] = sequence++;',
           'line["sequence"] = ++sequence;', "merged manifest's sequence starts at 1",
           ["ManifestMergeTest.EverySampleInSplitOrderWithItsShard"]),
    Mutant("core-journal-cut", "core/run_journal.cc", "if (journal && !complete) break;",
           "if (!complete) break;", "a manifest cut short is silently truncated",
           ["RunJournalTest.AJournalsLastLineCutShortIsDroppedButNotAManifests"]),
    Mutant("core-empty-dim", "core/tensor_proto_checks.cc", "if (dim < 0) return InvalidArgumentError",
           "if (dim <= 0) return InvalidArgumentError", "tensors with a zero dimension refused",
           ["TensorCodecTest.ShapesThatOverflowOrAreNegativeAreRefusedBeforeAllocating",
            "TensorCodecTest.PacketWithMessageAndFailureRoundTrips"]),
    Mutant("core-allocator-fit", "core/caching_cpu_allocator.cc",
           "const auto it = std::prev(c.by_size.upper_bound(fit->first));", "const auto it = fit;",
           "the cache hands back the coldest block of a size",
           ["CachingCpuAllocatorTest.OfTwoFreedBlocksOfASizeTheLastFreedComesBackFirst"]),
    # --- geometry ----------------------------------------------------------------------------
    Mutant("geometry-yaw", "geometry/rigid.cc", "const double yaw = std::atan2(pose(1, 0), pose(0, 0));",
           "const double yaw = std::atan2(-pose(0, 1), pose(0, 0));", "yaw-only frame wrong under pitch or roll",
           ["RigidTest.YawOnlyDropsPitchAndRollAndKeepsTranslation", "EgoMotionTest.YawOnlyDropsPitchAndRoll"]),
    Mutant("geometry-yaw-only-z", "geometry/rigid.cc", "m.topRightCorner<3, 1>() = pose.topRightCorner<3, 1>();",
           "m.topRightCorner<2, 1>() = pose.topRightCorner<2, 1>();", "the BEV frame loses the ego's height",
           ["RigidTest.YawOnlyDropsPitchAndRollAndKeepsTranslation", "EgoMotionTest.YawOnlyDropsPitchAndRoll",
            "LiftSplatNodeTest.CameraToBevMatricesUseEachImagesEgoPoseAndAYawOnlyBevFrame"]),
    Mutant("geometry-wxyz", "geometry/rigid.cc", "q(/*w=*/wxyz[0], /*x=*/wxyz[1], /*y=*/wxyz[2], /*z=*/wxyz[3])",
           "q(/*w=*/wxyz[3], /*x=*/wxyz[0], /*y=*/wxyz[1], /*z=*/wxyz[2])", "nuScenes quaternions read as x, y, z, w",
           ["PoseTest.WxyzOrderIsScalarFirst", "DatasetLabelsTest.FixtureCarLandsWhereTheHandComputationSays", PINNED]),
    # --- data: labels, nuScenes reader, camera images ------------------------------------------
    Mutant("data-box-wlh", "data/labels/box_raster.cc", "half_w = box.wlh.x() / 2, half_l = box.wlh.y() / 2",
           "half_w = box.wlh.y() / 2, half_l = box.wlh.x() / 2", "boxes rasterised turned by 90 degrees",
           ["RasterTest.ABoxFromZeroToFourMetresFillsNineRows",
            "DatasetLabelsTest.FixtureCarLandsWhereTheHandComputationSays", PINNED]),
    Mutant("data-centre-gaussian", "data/labels/instance_targets.cc", "std::exp(-d2 / s2)",
           "std::exp(-d2 / (2.0 * s2))", "centre heatmap divides by 2 sigma^2, not FIERY's sigma^2",
           ["TargetsTest.TC14CentreHeatmapAndOffset", "ProtocolConstants.CentreSigmaIsThreePixelsInBuiltLabels"]),
    Mutant("data-centre-sigma", "data/labels/label_builder.cc",
           "heat[k] = CentreHeatmap(instance[t], centres, options.centre_sigma);",
           "heat[k] = CentreHeatmap(instance[t], centres, 2.0);", "built labels use sigma 2, not 3",
           ["ProtocolConstants.CentreSigmaIsThreePixelsInBuiltLabels"]),
    Mutant("data-visibility-level", "data/labels/dataset_labels.cc", 'if (level == "v60-80") return 3;',
           'if (level == "v60-80") return 2;', "visibility 60-80 % read as level 2",
           ["ProtocolConstants.VisibilityLevelOfEveryNuScenesLevel",
            "DatasetLabelsTest.FixtureCarLandsWhereTheHandComputationSays"]),
    Mutant("data-visibility-cut", "data/labels/box_raster.cc", "return !(filter_invisible && box.visibility == 1);",
           "return !(filter_invisible && box.visibility <= 2);", "the filter drops level 2 too",
           ["ProtocolConstants.InvisibleFilterDropsLevelOneAndKeepsTwoThreeAndFour",
            "RasterTest.OnlyVisibleVehiclesCountAndIdsFollowFirstAppearance", PINNED]),
    Mutant("data-ego-motion-yaw", "data/labels/ego_motion.cc", "const double rz = std::atan2(-m(0, 1), m(0, 0));",
           "const double rz = std::atan2(m(1, 0), m(0, 0));", "ego-motion yaw off the XYZ-Euler convention",
           ["EgoMotionTest.Pose6RoundTripAndEulerConvention"]),
    Mutant("data-fiery-warp-sign", "data/labels/grid_warp.cc", "tu = m[1] / ey;", "tu = -m[1] / ey;",
           "FIERY's lateral-sign quirk 'fixed' in the FIERY warp",
           ["WarpTest.FieryWarpMatchesTC17", "GridWarpTest.NearestWarpMatchesTC17",
            "WarpTest.FieryWarpEqualsPythonTorchOnARandomMap", PINNED]),
    Mutant("data-window-end", "data/nuscenes/windows.cc", "if (n - 1 - pos < spec.future) {",
           "if (n - 1 - pos <= spec.future) {", "the last sample with a full future window dropped",
           ["DatabaseTest.WindowsAtSceneStartAndEnd", "DatabaseTest.SceneShorterThanTheWindowIsSaidSo"]),
    Mutant("data-image-crop", "data/images/image_ops.cc", "p.crop_top = p.resized_height - height;",
           "p.crop_top = (p.resized_height - height) / 2;", "centre crop instead of FIERY's bottom crop",
           ["ImageOpsTest.FieryResizeAndCropOfA1600x900Image", PINNED]),
    Mutant("data-intrinsics-scale", "data/images/image_ops.cc", "for (int i = 0; i < 6; ++i) k[i] *= s;",
           "for (int i = 0; i < 5; ++i) k[i] *= s;",
           "c_y not rescaled when an image file's size differs from its calibration",
           ["ImageOpsTest.IntrinsicsFollowTheFilesOwnSize", "ImageOpsTest.AdjustedIntrinsicsProjectToTheResizedCroppedPixel",
            "TrainerTest.CameraZoomMovesTheIntrinsicsWithTheCrop"]),
    # --- model: LibTorch modules and kernels ---------------------------------------------------
    Mutant("model-pillar-heights", "model/posesync/posesync_ops.cc", "o.z_min + 0.5 + k * (span - 1.0) / (d - 1)",
           "o.z_min + k * span / (d - 1)", "pillar anchors over the whole z range, not BEVFormer's inset",
           ["PillarPointsTest.AnchorsAndCellCentres", "ArchitectureConstants.PillarHeightsOfThePaperGraph", PINNED]),
    Mutant("model-sa-queue", "model/posesync/posesync_inference.cc", "d.heads * kQueue, d.sa_points, 1.0f / kQueue);",
           "d.heads * kQueue, d.sa_points, 1.0f);", "fused self-attention weights sum to 2",
           ["PoseSyncInference.PaperWidthsEqualTheModule", PINNED]),
    Mutant("model-hit-cameras", "model/posesync/posesync_inference.cc",
           "const float inv_count = 1.0f / static_cast<float>(std::max(1, s.count[r]));",
           "const float inv_count = 1.0f / static_cast<float>(d.cameras);",
           "PoseSync averages over all cameras, not the ones that see the cell",
           ["PoseSyncInference.PaperWidthsEqualTheModule",
            "PoseSyncInference.PaperWidthsEqualTheModuleSamplingThroughGridSample", PINNED]),
    Mutant("model-fiery-upsample", "model/heads/bev_decoder.cc", ".align_corners(false));", ".align_corners(true));",
           "FIERY decoder upsamples on the wrong grid", ["UpsamplingAddTest.ResizesToTheSkipSizeBilinearlyThenAdds"]),
    Mutant("model-frustum-centres", "model/lift_splat/lift_splat.cc",
           "const torch::Tensor u = (torch::arange(w, torch::kDouble) + 0.5)",
           "const torch::Tensor u = torch::arange(w, torch::kDouble)", "lift-splat rays through pixel edges",
           ["LiftSplatTest.DepthBinsAndFrustumFollowTheDocumentedConventions",
            "LiftSplatTest.HandWorkedForwardCameraLandsInTheComputedCells", PINNED]),
    Mutant("model-deform-backward-axis", "model/attention/ms_deform_attn_fused.cc", "weight * gy * static_cast<T>(lh)",
           "weight * gy * static_cast<T>(lw)", "deformable attention's location gradient on the wrong axis",
           ["MsDeformAttnTest.FusedBackwardMatchesFiniteDifferences", "MsDeformAttnTest.FusedGradientsMatchReference"]),
    Mutant("model-frozen-stages", "model/backbone/resnet.cc", "for (int s = 1; s <= options_.frozen_stages; ++s)",
           "for (int s = 1; s < options_.frozen_stages; ++s)", "one ResNet stage too few frozen",
           ["BackboneTest.FrozenStagesAndNormEval"]),
    Mutant("model-layernorm-variance", "model/kernels/vector_kernels.cc", "std::sqrt(sq * inv_dim + eps)",
           "std::sqrt(sq / static_cast<float>(dim - 1) + eps)", "fused LayerNorm with the unbiased variance",
           ["LayerNormRows.EqualsLayerNorm", "SwinBlockInference.EqualsTheBlockOnEveryGeometry", PINNED]),
    # --- plugins: the temporal models ----------------------------------------------------------
    Mutant("plugins-swin-shift-parity", "plugins/temporal_stpt/swin.cc", "o.shift = (i % 2 == 1) ? o.window / 2 : 0;",
           "o.shift = (i % 2 == 0) ? o.window / 2 : 0;", "Swin shifts the even blocks, not the odd ones",
           ["ArchitectureConstants.SwinShiftsEveryOddBlockByHalfAWindow",
            "ArchitectureConstants.PaperStptLevelsHaveTheirDepthsHeadsAndQueries", PINNED]),
    Mutant("plugins-swin-single-window", "plugins/temporal_stpt/swin.cc", "g.shift_h = g.Hp > ws ? shift : 0;",
           "g.shift_h = g.Hp >= ws ? shift : 0;", "a map one window tall is shifted onto itself",
           ["WindowGeometry.PaddingAndShiftRules"]),
    Mutant("plugins-swin-fused-roll", "plugins/temporal_stpt/swin_inference.cc", "t / ws + g.shift_h) % g.Hp",
           "t / ws + g.Hp - g.shift_h) % g.Hp", "fused Swin rolls the rows the wrong way",
           ["SwinBlockInference.EqualsTheBlockOnEveryGeometry", PINNED]),
    Mutant("plugins-stpt-drop-path", "plugins/temporal_stpt/stpt.cc", "Linspace(config.drop_path, 0.0, dec_total)",
           "Linspace(0.0, config.drop_path, dec_total)", "decoder's stochastic depth schedule reversed",
           ["StptModel.StochasticDepthRisesOverTheEncoderAndFallsOverTheDecoder", "StptModel.TinyShape",
            "StptModel.GradientsReachEveryParameter"]),
    Mutant("plugins-gru-causal", "plugins/temporal_gru/fiery_temporal.cc", "{pw, pw, ph, ph, pt, 0}",
           "{pw, pw, ph, ph, 0, pt}", "FIERY's causal 3D conv looks ahead in time",
           ["CausalConv3dTest.MatchesPerFrameConv2dWithLeftPaddedTime",
            "TemporalBlockTest.OutputAtTimeKIgnoresLaterInputs"]),
    Mutant("plugins-gru-gate", "plugins/temporal_gru/spatial_gru.cc", "return (1.0 - u) * h + u * h_tilde;",
           "return u * h + (1.0 - u) * h_tilde;", "GRU update gate convention flipped",
           ["SpatialGruTest.CellMatchesHandWorkedFormula"]),
    Mutant("plugins-stpn-min-size", "plugins/temporal_conv3d/stpn.cc", "if (halved >= min_size) n = halved;",
           "if (halved > min_size) n = halved;", "3D-conv stage at the minimum size not halved",
           ["Conv3dStageSizes.HalvesWithCeilAndClampsAtMinSize"]),
    Mutant("plugins-stpn-time-max", "plugins/temporal_conv3d/stpn.cc", "return std::get<0>(x.max(2));",
           "return x.mean(2);", "3D-conv skips average over time instead of MotionNet's max",
           ["Conv3dMaxOverTime.HandWorked", PINNED]),
    # --- eval: post-processing and metrics ----------------------------------------------------
    Mutant("eval-centre-threshold", "eval/postprocess/instance_postprocess.cc",
           "heat[i] = src[i] > threshold ? src[i] : -1.0f;", "heat[i] = src[i] >= threshold ? src[i] : -1.0f;",
           "a centre of exactly 0.1 survives", ["ExtractInstances.ThresholdIsStrictInFloat32"]),
    Mutant("eval-flow-sign", "eval/postprocess/instance_postprocess.cc", "static_cast<double>(p / cols) + flow_row[p];",
           "static_cast<double>(p / cols) - flow_row[p];", "temporal matching moves instances against the flow",
           ["TemporalConsistency.TC13", "Postprocess.HandCase",
            "ProtocolConstants.TemporalMatchNeedsLessThanThreePixelsByDefault", PINNED]),
    Mutant("eval-flow-warp-frame", "eval/postprocess/flow_warp_instances.cc", "fl + (t - 1) * 2 * plane;",
           "fl + t * 2 * plane;", "flow-warped futures read the flow one frame late",
           ["FlowWarpInstancesTest.MeanFlowOverTheCellsWhereTheInstanceIs"]),
    Mutant("eval-vpq-strict", "eval/metrics/bev_metrics.cc", "if (2 * in > uni)", "if (2 * in >= uni)",
           "an IoU of exactly 0.5 matches", ["BevMetricsTest.TC3IoUExactlyHalfIsNotAMatch",
                                             "ProtocolConstants.VpqMatchNeedsIoUStrictlyAboveOneHalf"]),
    Mutant("eval-vpq-denominator", "eval/metrics/bev_metrics.cc", "+ 0.5 * static_cast<double>(c.pq_fn), 1.0);",
           ", 1.0);", "VPQ's denominator drops FN/2",
           ["BevMetricsTest.TC5OneMatchOneMissOneFalsePositive", "BevMetricsTest.RandomMapsMatchNaiveReference"]),
    Mutant("eval-hdmap-threshold", "eval/metrics/tensor_metrics.cc", "map > 0.5 : map != 0", "map >= 0.5 : map != 0",
           "an HD-map probability of exactly 0.5 is on", ["BevMetricsTest.HdMapIoU"]),
    Mutant("eval-short-range-columns", "eval/metrics/bev_metrics.cc", "w.col0 = (cols - w.cols) / 2;",
           "w.col0 = (rows - w.rows) / 2;", "the short range's columns centred by the row count",
           ["BevMetricsTest.ShortRangeCrop", "ProtocolConstants.ShortRangeIsTheCentralThirtyMetres"]),
    # --- train ---------------------------------------------------------------------------------
    Mutant("train-discount-offset", "train/losses.cc", "torch::arange(frames, options.dtype(torch::kDouble))",
           "torch::arange(1, frames + 1, options.dtype(torch::kDouble))", "the present frame discounted by 0.95",
           ["LossesTest.Tc16aTopKSegmentation", "LossesTest.CentreIsDiscountedMeanSquaredError"]),
    Mutant("train-uncertainty-regulariser", "train/losses.cc",
           "total = total + 0.5 * torch::exp(-s) * term + 0.5 * s;",
           "total = total + 0.5 * torch::exp(-s) * term + s;", "regression terms' uncertainty regulariser not halved",
           ["LossesTest.UncertaintyWeightingByHand"]),
    Mutant("train-rotation-pivot", "train/training_example.cc", "geometry::YawOnly(lidar_pose * turn)",
           "geometry::YawOnly(turn * lidar_pose)", "BEV rotation augmentation turns about the global origin",
           ["TrainerTest.BevRotationTurnsLabelsAndTheBevFrameTogether"]),
    Mutant("train-warmup-start", "train/trainer.cc", "return static_cast<double>(step + 1) / o.warmup_steps();",
           "return static_cast<double>(step) / o.warmup_steps();", "warm-up's first step at a learning rate of 0",
           ["tbp_train_command"]),
    Mutant("train-class-weights", "train/trainer.cc",
           "if (options.segmentation_class_weight_size() == 0) return {1.0, 2.0};",
           "if (options.segmentation_class_weight_size() == 0) return {2.0, 1.0};",
           "background weighted over vehicles", ["TrainingConstants.LossDefaultsAreFieryS",
                                                "TrainingConstants.LossTermsOfABatchUseTheDefaults"]),
    # --- stages: the nodes ---------------------------------------------------------------------
    Mutant("stages-centre-sigmoid", "stages/heads/heads_node.cc", "torch::sigmoid(raw.centerness.squeeze(0))",
           "raw.centerness.squeeze(0)", "the centre head's logits passed on as probabilities",
           ["HeadsNodeTest.TinyOutputsAreProbabilitiesAndRawRegressions", PINNED]),
]

# Mutants no test can tell from the original, with the reason (none at present).
EQUIVALENT = {}


def run(cmd, cwd=ROOT):
    """The command's output; in a session of its own, so that an interrupt stops every process
    it started (ninja's compilers, ctest's tests), not just the first."""
    p = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         start_new_session=True)
    try:
        out, _ = p.communicate()
    except BaseException:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
        raise
    return subprocess.CompletedProcess(cmd, p.returncode, out)


def sync_tree(tree):
    """Copies every file git tracks or would track into `tree` where the bytes differ (so the
    copy's build stays incremental), stamped now, so its build sees it as new even when the
    source file is older than an earlier build of the copy (a mutant left by a killed run, an
    edit during a run); removes files of an earlier sync that are gone from the source."""
    listed = run(["git", "ls-files", "-co", "--exclude-standard", "-z"]).stdout.split("\0")
    wanted = {f for f in listed if f and os.path.isfile(os.path.join(ROOT, f))}
    for f in sorted(wanted):
        src, dst = os.path.join(ROOT, f), os.path.join(tree, f)
        if os.path.exists(dst):
            with open(src, "rb") as a, open(dst, "rb") as b:
                if a.read() == b.read():
                    continue
        os.makedirs(os.path.dirname(dst), exist_ok=True)
        shutil.copyfile(src, dst)
        shutil.copymode(src, dst)
    record = os.path.join(tree, ".mutants_files")
    if os.path.exists(record):
        for f in open(record).read().split("\n"):
            if f and f not in wanted and os.path.isfile(os.path.join(tree, f)):
                os.remove(os.path.join(tree, f))
    with open(record, "w") as out:
        out.write("\n".join(sorted(wanted)))


def registered_tests(build):
    out = run(["ctest", "--test-dir", build, "-N"]).stdout
    return set(re.findall(r"Test\s+#\d+: (\S+)", out))


def test_regex(names):
    return "^(" + "|".join(re.escape(n) for n in names) + ")$"


def ctest(build, names):
    """-> (failed test names, output). A test that times out counts as failed."""
    out = run(["ctest", "--test-dir", build, "-j", os.environ.get("TBP_JOBS", "2"), "--timeout", "300",
               "-R", test_regex(names)]).stdout
    failed = re.findall(r"^\s*\d+ - (\S+) \(", out.split("The following tests FAILED:")[-1], re.M) \
        if "The following tests FAILED:" in out else []
    ran = len(re.findall(r"Test\s+#\d+: ", out))
    if ran != len(names):
        raise SystemExit("ctest ran %d of the %d tests %s:\n%s" % (ran, len(names), names, out[-2000:]))
    return failed, out


def build(tree, build_dir):
    if not os.path.exists(os.path.join(build_dir, "CMakeCache.txt")):
        c = run(["cmake", "-S", tree, "-B", build_dir, "-G", "Ninja", "-DCMAKE_BUILD_TYPE=RelWithDebInfo"])
        if c.returncode != 0:
            return c
    return run(["cmake", "--build", build_dir, "-j", os.environ.get("TBP_JOBS", "2")])


class Restore:
    """Writes the original bytes back however the block is left (main() turns SIGTERM and SIGHUP
    into KeyboardInterrupt, as SIGINT already is)."""

    def __init__(self, path, data):
        self.path, self.data = path, data

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        with open(self.path, "wb") as f:
            f.write(self.data)
        return False


def interrupt(signum, frame):
    raise KeyboardInterrupt("signal %d" % signum)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--work", default=os.path.join(ROOT, "build", "mutants"),
                        help="scratch folder: the tree's copy, its build, the report (default build/mutants)")
    parser.add_argument("--only", default="", help="comma-separated mutant ids")
    parser.add_argument("--list", action="store_true", help="print the mutants and exit")
    args = parser.parse_args()
    for s in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, interrupt)
    mutants = MUTANTS
    if args.only:
        wanted = args.only.split(",")
        unknown = [w for w in wanted if w not in {m.id for m in MUTANTS}]
        if unknown:
            raise SystemExit("unknown mutant ids: %s (--list shows them)" % ", ".join(unknown))
        mutants = [m for m in MUTANTS if m.id in wanted]
    if args.list:
        for m in mutants:
            print("%-30s %-45s %s\n%32s tests: %s" % (m.id, m.path, m.breaks, "", ", ".join(m.tests)))
        return 0
    out_dir = args.work
    tree = os.path.join(out_dir, "tree")
    build_dir = os.path.join(tree, "build")
    os.makedirs(tree, exist_ok=True)
    started = time.time()
    sync_tree(tree)
    # The list must apply to this tree: each original once, every test registered.
    for m in mutants:
        with open(os.path.join(tree, m.path), encoding="utf-8") as f:
            count = f.read().count(m.original)
        if count != 1:
            raise SystemExit("%s: the original text occurs %d times in %s: %r" % (m.id, count, m.path, m.original))
    b = build(tree, build_dir)
    if b.returncode != 0:
        raise SystemExit("the unmutated copy does not build:\n" + b.stdout[-3000:])
    known = registered_tests(build_dir)
    for m in mutants:
        missing = [t for t in m.tests if t not in known]
        if missing:
            raise SystemExit("%s: no such test registered: %s" % (m.id, ", ".join(missing)))
    every_test = sorted({t for m in mutants for t in m.tests})
    failed, out = ctest(build_dir, every_test)
    if failed:
        raise SystemExit("these tests fail on the unmutated copy, so they cannot judge mutants: %s" % failed)
    print("baseline: %d tests pass on the unmutated copy (%.0f s)" % (len(every_test), time.time() - started))

    rows = []
    try:
        for i, m in enumerate(mutants, 1):
            path = os.path.join(tree, m.path)
            with open(path, "rb") as f:
                original = f.read()
            t0 = time.time()
            with Restore(path, original):
                with open(path, "wb") as f:
                    f.write(original.replace(m.original.encode(), m.mutated.encode(), 1))
                b = build(tree, build_dir)
                if b.returncode != 0:
                    status, caught_by = "did not build", []
                else:
                    caught_by, _ = ctest(build_dir, m.tests)
                    status = "caught" if caught_by else ("equivalent" if m.id in EQUIVALENT else "SURVIVED")
            seconds = time.time() - t0
            rows.append({"id": m.id, "file": m.path, "breaks": m.breaks, "status": status, "caught_by": caught_by,
                         "tests": m.tests, "seconds": round(seconds, 1), "equivalent": EQUIVALENT.get(m.id)})
            print("[%d/%d] %-30s %-13s %5.0f s  %s" % (i, len(mutants), m.id, status, seconds, ", ".join(caught_by)),
                  flush=True)
    finally:
        build(tree, build_dir)  # the copy's build back to the unmutated copy
    caught = sum(r["status"] == "caught" for r in rows)
    valid = sum(r["status"] != "did not build" for r in rows)
    lines = ["| mutant | file | breaks | caught by | s |", "|---|---|---|---|---:|"]
    for r in rows:
        by = ", ".join(r["caught_by"]) if r["caught_by"] else "**%s**" % r["status"]
        lines.append("| %s | %s | %s | %s | %.0f |" % (r["id"], r["file"], r["breaks"], by, r["seconds"]))
    summary = "%d of %d mutants caught (%.0f %%), %d equivalent, %d did not build; %.0f minutes in all" % (
        caught, valid, 100.0 * caught / max(valid, 1), sum(r["status"] == "equivalent" for r in rows),
        len(rows) - valid, (time.time() - started) / 60)
    report = "\n".join(lines + ["", summary]) + "\n"
    with open(os.path.join(out_dir, "mutants.md"), "w") as f:
        f.write(report)
    with open(os.path.join(out_dir, "mutants.json"), "w") as f:
        json.dump({"mutants": rows, "summary": summary}, f, indent=1)
    print("\n" + report + "report: %s/mutants.md" % out_dir)
    survived = [r for r in rows if r["status"] in ("SURVIVED", "did not build")]
    return 1 if survived or caught < 0.9 * valid else 0


if __name__ == "__main__":
    sys.exit(main())
