"""scripts/motion_headroom.py on hand-worked cases: a 2x2 car moving one cell per frame and
a parked 1x1 one, the central window, a model's prediction (--pred), the folder reader and
its errors."""
import json
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np

SCRIPT = os.path.join(os.path.dirname(__file__), "..", "..", "scripts", "motion_headroom.py")
sys.path.insert(0, os.path.dirname(SCRIPT))
import motion_headroom as mh  # noqa: E402


def moving_and_parked(frames=5, size=10):
    """Instance 1: rows 2+t..3+t, cols 2..3 (one cell per frame); instance 2 parked at (8, 8)."""
    inst = np.zeros((frames, size, size), dtype=np.int32)
    for t in range(frames):
        inst[t, 2 + t:4 + t, 2:4] = 1
        inst[t, 8, 8] = 2
    return (inst > 0).astype(np.uint8), inst


def read_json(path):
    with open(path) as f:
        return json.load(f)


def logits_of(mask):
    """[T, X, Y] bool -> [T, 2, X, Y] logits whose argmax is the mask."""
    return np.stack([~mask, mask], axis=1).astype(np.float32)


class MotionHeadroomTest(unittest.TestCase):
    def test_constant_velocity_moves_each_instance(self):
        _, inst = moving_and_parked()
        np.testing.assert_array_equal(mh.constant_velocity(inst), inst > 0)

    def test_an_instance_gone_from_frame_one_stays(self):
        inst = np.zeros((3, 6, 6), dtype=np.int32)
        inst[0, 1, 1] = 7
        cv = mh.constant_velocity(inst)
        self.assertTrue(cv[:, 1, 1].all())
        self.assertEqual(cv.sum(), 3)

    def test_copy_and_cv_by_hand(self):
        seg, inst = moving_and_parked()
        totals = {}
        mh.accumulate(totals, seg, inst, short_cells=10)
        r = mh.summarise(totals)
        # copy: t0 5/5; t1 car I 2 U 6 + parked 1/1 -> 3/7; t2..t4 car I 0 U 8 + parked -> 1/9.
        np.testing.assert_allclose(r["copy"]["short"]["per_frame"], [1, 3 / 7, 1 / 9, 1 / 9, 1 / 9])
        self.assertAlmostEqual(r["copy"]["short"]["all"], 11 / 39)
        np.testing.assert_allclose(r["cv"]["long"]["per_frame"], [1] * 5)

    def test_true_motion_moves_the_cells_on_a_vehicle_and_leaves_the_others(self):
        _, inst = moving_and_parked()
        present = np.zeros((10, 10), dtype=bool)
        present[2, 2] = present[3, 3] = True  # half of the car
        present[0, 9] = True                  # a false positive
        moved = mh.moved_by_truth(present, inst)
        for t in range(5):
            self.assertEqual(sorted(zip(*np.nonzero(moved[t]))), [(0, 9), (2 + t, 2), (3 + t, 3)])

    def test_a_model_that_knows_the_present_and_no_future(self):
        seg, inst = moving_and_parked()
        model = np.zeros(seg.shape, dtype=bool)
        model[0] = seg[0] > 0
        model[1:, 8, 8] = True  # it keeps the parked car only
        totals = {}
        mh.accumulate(totals, seg, inst, short_cells=10, logits=logits_of(model))
        r = mh.summarise(totals)
        # model: t0 5/5; later only the parked car: I 1, U 5 (car 4 + parked 1).
        np.testing.assert_allclose(r["model"]["long"]["per_frame"], [1, 1 / 5, 1 / 5, 1 / 5, 1 / 5])
        self.assertEqual(r["model"]["long"]["predicted_cells"], [5, 1, 1, 1, 1])
        np.testing.assert_allclose(r["model"]["long"]["precision"], [1] * 5)
        np.testing.assert_allclose(r["model"]["long"]["recall"], [1, 1 / 5, 1 / 5, 1 / 5, 1 / 5])
        # Its present is perfect, so its copy is the truth's copy and true motion is exact.
        self.assertEqual(r["model_copy"], r["copy"])
        np.testing.assert_allclose(r["model_cv"]["long"]["per_frame"], [1] * 5)
        np.testing.assert_allclose(r["copy"]["long"]["precision"], [1, 3 / 5, 1 / 5, 1 / 5, 1 / 5])

    def test_a_model_that_marks_nothing_has_no_precision(self):
        seg, inst = moving_and_parked()
        totals = {}
        mh.accumulate(totals, seg, inst, short_cells=10, logits=logits_of(np.zeros(seg.shape, dtype=bool)))
        r = mh.summarise(totals)["model"]["short"]
        self.assertEqual(r["precision"], [None] * 5)
        self.assertEqual(r["recall"], [0.0] * 5)
        self.assertEqual(r["per_frame"], [0.0] * 5)
        self.assertEqual(mh.percent(r["precision"]), "- / - / - / - / -")

    def test_flow_error_counts_moving_vehicles_only(self):
        # 3 frames of 4x4: a car at (1, 1..2) moving one row per frame, a parked car at (3, 3),
        # background 255, and the last frame unknown everywhere.
        truth = np.full((3, 2, 4, 4), 255, dtype=np.float32)
        for t in range(2):
            truth[t, :, 1, 1:3] = [[1], [0]]  # moving: flow (1, 0)
            truth[t, :, 3, 3] = 0             # parked: flow (0, 0), not counted
        pred = np.zeros_like(truth)
        pred[0, 0, 1, 1] = 0.5                # half way on one cell of frame 0
        with tempfile.TemporaryDirectory() as labels, tempfile.TemporaryDirectory() as model:
            np.save(os.path.join(labels, "flow.npy"), truth)
            np.save(os.path.join(model, "flow.npy"), pred)
            sums = {}
            mh.accumulate_flow(sums, labels, model)
            mh.accumulate_flow(sums, labels, model)  # a second sample, the same
        np.testing.assert_array_equal(sums["cells"], [4, 4, 0])
        # frame 0: errors 0.5 + 1 per sample; zero flow: 1 + 1. Frame 1: 1 + 1 both.
        self.assertEqual(mh.ratios(sums["model"], sums["cells"]), [0.75, 1.0, None])
        self.assertEqual(mh.ratios(sums["zero"], sums["cells"]), [1.0, 1.0, None])

    def test_long_range_is_the_whole_grid_even_when_not_square(self):
        inst = np.zeros((2, 6, 12), dtype=np.int32)
        inst[:, 0, 11] = 1  # a parked car in a corner, outside any central square
        totals = {}
        mh.accumulate(totals, (inst > 0).astype(np.uint8), inst, short_cells=4)
        r = mh.summarise(totals)
        self.assertEqual(r["copy"]["long"]["per_frame"], [1.0, 1.0])
        self.assertEqual(r["copy"]["short"]["per_frame"], [None, None])  # no vehicle in the short square

    def test_short_range_is_the_central_window(self):
        mask = np.zeros((1, 10, 10), dtype=bool)
        mask[0, 3, 3] = mask[0, 6, 6] = mask[0, 2, 2] = True
        w = mh.central(mask, 4)  # rows and cols 3..6
        self.assertEqual(w.shape, (1, 4, 4))
        self.assertEqual(w.sum(), 2)

    def test_folder_run_writes_json_and_reports_bad_files(self):
        seg, inst = moving_and_parked()
        with tempfile.TemporaryDirectory() as d:
            for token in ("a", "b"):
                os.makedirs(os.path.join(d, token))
                np.save(os.path.join(d, token, "segmentation.npy"), seg)
                np.save(os.path.join(d, token, "instance.npy"), inst)
            out = os.path.join(d, "headroom.json")
            run = subprocess.run([sys.executable, SCRIPT, d, "--short", "10", "--json", out],
                                 capture_output=True, text=True)
            self.assertEqual(run.returncode, 0, run.stderr)
            # Per sample: the car (1 cell per 0.5 s at 1 m = 2 m/s) and the parked one.
            self.assertIn("2 samples; 4 present vehicles, 2 faster than 1 m/s", run.stdout)
            r = read_json(out)
            self.assertEqual(r["samples"], 2)
            self.assertEqual(r["faster_than_1_m_s"], 2)
            too_big = subprocess.run([sys.executable, SCRIPT, d, "--short", "30"], capture_output=True, text=True)
            self.assertNotEqual(too_big.returncode, 0)
            self.assertIn("larger than the 10x10 grid", too_big.stderr)
            self.assertAlmostEqual(r["copy"]["short"]["all"], 11 / 39)
            np.save(os.path.join(d, "b", "instance.npy"), inst[:, :5])
            bad = subprocess.run([sys.executable, SCRIPT, d, "--short", "10"], capture_output=True, text=True)
            self.assertNotEqual(bad.returncode, 0)
            self.assertIn(os.path.join(d, "b"), bad.stderr)
            self.assertIn("must be the same", bad.stderr)
            os.remove(os.path.join(d, "b", "instance.npy"))
            missing = subprocess.run([sys.executable, SCRIPT, d, "--short", "10"], capture_output=True, text=True)
            self.assertIn("no instance.npy", missing.stderr)
        with tempfile.TemporaryDirectory() as labels, tempfile.TemporaryDirectory() as pred:
            for token in ("a", "b"):
                os.makedirs(os.path.join(labels, token))
                np.save(os.path.join(labels, token, "segmentation.npy"), seg)
                np.save(os.path.join(labels, token, "instance.npy"), inst)
            os.makedirs(os.path.join(pred, "a"))  # the model predicted sample a only
            np.save(os.path.join(pred, "a", "segmentation.npy"), logits_of(seg > 0))
            out = os.path.join(pred, "headroom.json")
            run = subprocess.run([sys.executable, SCRIPT, labels, "--pred", pred, "--short", "10", "--json", out],
                                 capture_output=True, text=True)
            self.assertEqual(run.returncode, 0, run.stderr)
            self.assertIn("1 samples; 2 present vehicles", run.stdout)
            self.assertIn("model_copy short IoU per frame 100.0 / 42.9 / 11.1 / 11.1 / 11.1", run.stdout)
            self.assertIn("model      short cells 5 / 5 / 5 / 5 / 5 (truth 5 / 5 / 5 / 5 / 5)", run.stdout)
            r = read_json(out)
            self.assertEqual(r["model"]["short"]["per_frame"], [1.0] * 5)
            np.save(os.path.join(pred, "a", "segmentation.npy"), logits_of(seg > 0)[:, :, :5])
            bad = subprocess.run([sys.executable, SCRIPT, labels, "--pred", pred, "--short", "10"],
                                 capture_output=True, text=True)
            self.assertNotEqual(bad.returncode, 0)
            self.assertIn(os.path.join(pred, "a", "segmentation.npy"), bad.stderr)
            self.assertIn("do not match the labels", bad.stderr)
            os.remove(os.path.join(pred, "a", "segmentation.npy"))  # labels, but no prediction for them
            unpredicted = subprocess.run([sys.executable, SCRIPT, labels, "--pred", pred, "--short", "10"],
                                         capture_output=True, text=True)
            self.assertNotEqual(unpredicted.returncode, 0)
            self.assertIn(f"no sample folders with segmentation.npy in both {labels} and {pred}", unpredicted.stderr)
        with tempfile.TemporaryDirectory() as empty:
            none = subprocess.run([sys.executable, SCRIPT, empty], capture_output=True, text=True)
            self.assertNotEqual(none.returncode, 0)
            self.assertIn(f"no sample folders with segmentation.npy in {empty}", none.stderr)


if __name__ == "__main__":
    unittest.main()
