"""scripts/motion_predictability.py on a hand-made nuScenes root: one scene of 8 key frames with
a car at constant velocity, a car accelerating, a parked car, a pedestrian (not a vehicle), a
car beyond the range and one that appears late (no history); the predictors by hand, the split
and range filters, and the errors. With occlusions, the share of vehicles the labels drop."""
import json
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np

SCRIPT = os.path.join(os.path.dirname(__file__), "..", "..", "scripts", "motion_predictability.py")
sys.path.insert(0, os.path.dirname(SCRIPT))
import motion_predictability as mp  # noqa: E402

FRAMES = 8


def centre(name, t):
    """The global (x, y) of each agent at key frame t (0.5 s apart)."""
    return {"steady": (10 + 2 * t, 5),         # 4 m/s along x
            "speeding": (-10 + 0.5 * t * t, 0),  # from rest, +1 m per frame per frame
            "parked": (0, -10),
            "walker": (3 + t, 3),              # a pedestrian: not scored
            "far": (40 + 2 * t, 0),            # beyond --range 25 of the ego at (0, 0)
            "late": (5, 5 + 2 * t)}[name]


def visibility(name, t, occlusion):
    """The visibility token: with `occlusion`, the parked car is hidden (token "1") from frame 5
    on and the speeding one at frame 3 only; every other annotation is fully visible."""
    if occlusion and ((name == "parked" and t >= 5) or (name == "speeding" and t == 3)):
        return "1"
    return "4"


def write_root(root, late_from=4, occlusion=False):
    v = os.path.join(root, "v1.0-mini")
    os.makedirs(v)
    tables = {"scene": [{"token": "sc", "name": "scene-0001"}],
              "category": [{"token": "car", "name": "vehicle.car"},
                           {"token": "ped", "name": "human.pedestrian.adult"}],
              "sensor": [{"token": "lidar", "channel": "LIDAR_TOP"}, {"token": "cam", "channel": "CAM_FRONT"}],
              "calibrated_sensor": [{"token": "cs_l", "sensor_token": "lidar"},
                                    {"token": "cs_c", "sensor_token": "cam"}],
              "splits": {"val": ["scene-0001"], "train": []}}
    names = ["steady", "speeding", "parked", "walker", "far", "late"]
    tables["instance"] = [{"token": n, "category_token": "ped" if n == "walker" else "car"} for n in names]
    samples, annotations, data, poses = [], [], [], []
    for t in range(FRAMES):
        token = f"s{t}"
        samples.append({"token": token, "scene_token": "sc", "prev": f"s{t - 1}" if t else "",
                        "next": f"s{t + 1}" if t + 1 < FRAMES else ""})
        poses.append({"token": f"p{t}", "translation": [0, 0, 0], "rotation": [1, 0, 0, 0]})
        data.append({"token": f"dl{t}", "sample_token": token, "is_key_frame": True,
                     "calibrated_sensor_token": "cs_l", "ego_pose_token": f"p{t}"})
        data.append({"token": f"dc{t}", "sample_token": token, "is_key_frame": True,
                     "calibrated_sensor_token": "cs_c", "ego_pose_token": "far_away"})
        for n in names:
            if n == "late" and t < late_from:
                continue
            if occlusion and n == "steady" and t == 7:
                continue  # leaves the annotated area
            x, y = centre(n, t)
            annotations.append({"token": f"a{t}{n}", "sample_token": token, "instance_token": n,
                                "translation": [x, y, 1], "visibility_token": visibility(n, t, occlusion)})
    tables.update(sample=samples, sample_annotation=annotations, sample_data=data, ego_pose=poses)
    for name, rows in tables.items():
        with open(os.path.join(v, name + ".json"), "w") as f:
            json.dump(rows, f)


def run(*args):
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True)


class MotionPredictabilityTest(unittest.TestCase):
    def test_predictors_by_hand(self):
        past2, past1, now, future1 = (np.array(p, dtype=float) for p in ((0, 0), (1, 0), (3, 0), (6, 0)))
        p = mp.predict(past2, past1, now, future1, horizon=2)
        np.testing.assert_allclose(p["copy"], (3, 0))
        np.testing.assert_allclose(p["cv_0.5s"], (7, 0))    # 2 per frame
        np.testing.assert_allclose(p["cv_1s"], (6, 0))      # 1.5 per frame
        np.testing.assert_allclose(p["ca_1s"], (10, 0))     # v 2, a 1: 3 + 2*2 + 1*(1 + 2)
        np.testing.assert_allclose(p["oracle_cv"], (9, 0))  # 3 per frame
        self.assertIsNone(mp.predict(None, past1, now, None, 1)["oracle_cv"])
        self.assertIsNone(mp.predict(None, past1, now, None, 1)["cv_1s"])

    def test_a_hand_made_scene(self):
        with tempfile.TemporaryDirectory() as root:
            write_root(root)
            out = os.path.join(root, "p.json")
            r = run(root, "--json", out)
            self.assertEqual(r.returncode, 0, r.stderr)
            with open(out) as f:
                res = json.load(f)
        # Full windows at key frames 2 and 3 (2 past, 4 future of 8). Scored per sample: steady,
        # speeding, parked; "late" at 4 misses both; walker is no vehicle; far is out of range.
        self.assertEqual((res["samples"], res["vehicles"], res["without_history"]), (2, 6, 0))
        pred = res["predictors"]
        # Copy: steady is off by 2k m, parked by 0, speeding (from frame n) by x(n+k) - x(n)
        # = k n + k^2 / 2: n = 2, 3 -> mean over the 6 of (2k + 0 + (2k + k^2/2 + 3k + k^2/2) / 2) / 3.
        for k in range(1, 5):
            want = (2 * k + (5 * k + k * k) / 2) / 3
            self.assertAlmostEqual(pred["copy"]["all"][k - 1]["mean"], want, msg=k)
            self.assertEqual(pred["copy"]["all"][k - 1]["n"], 6)
        # Constant acceleration through 3 exact points of a parabola is exact for everyone.
        for k in range(4):
            self.assertAlmostEqual(pred["ca_1s"]["all"][k]["mean"], 0.0)
            self.assertEqual(pred["ca_1s"]["all"][k]["hit"], 1.0)
        # cv from the last 0.5 s: steady and parked exact; speeding (v = n - 0.5 per frame) is off
        # by k (k + 1) / 2, 3 m at +1 s; with the median of six (four zeros) it is 0.
        self.assertAlmostEqual(pred["cv_0.5s"]["all"][1]["mean"], (3 + 3) / 6)
        self.assertEqual(pred["cv_0.5s"]["all"][1]["median"], 0.0)
        # Moving faster than 1 m/s now: steady (4 m/s) and speeding (3 and 5 m/s), not parked.
        self.assertEqual(pred["copy"]["moving"][0]["n"], 4)

    def test_the_labels_drop_vehicles_that_become_hidden(self):
        with tempfile.TemporaryDirectory() as root:
            write_root(root, occlusion=True)
            out = os.path.join(root, "p.json")
            r = run(root, "--json", out)
            self.assertEqual(r.returncode, 0, r.stderr)
            with open(out) as f:
                dropped = json.load(f)["dropped_from_labels"]
        # Samples at frames 2 and 3. Standing: parked at both, hidden at frames 5-7, so dropped
        # at +1.5 and +2 s from frame 2 and at +1 .. +2 s from frame 3.
        self.assertEqual(dropped["standing"]["n"], 2)
        np.testing.assert_allclose(dropped["standing"]["share"], [0, 0.5, 1, 1])
        # Moving: steady at both and speeding at frame 2 only (hidden at 3, so not in the
        # present's labels there); speeding is hidden at +0.5 s from frame 2, steady is not
        # annotated at +2 s from frame 3.
        self.assertEqual(dropped["moving"]["n"], 3)
        np.testing.assert_allclose(dropped["moving"]["share"], [1 / 3, 0, 0, 1 / 3])
        self.assertIn("standing (2) 0.000 | 0.500 | 1.000 | 1.000", r.stdout)

    def test_range_split_and_history(self):
        with tempfile.TemporaryDirectory() as root:
            write_root(root, late_from=1)  # "late" appears at frame 1: no 1 s of history at 2
            out = os.path.join(root, "p.json")
            r = run(root, "--range", "60", "--json", out)
            self.assertEqual(r.returncode, 0, r.stderr)
            with open(out) as f:
                res = json.load(f)
            # far is in range now; late counts at both samples, without history at the first.
            self.assertEqual((res["vehicles"], res["without_history"]), (10, 1))
            self.assertEqual(res["predictors"]["cv_1s"]["all"][0]["n"], 9)
            self.assertEqual(res["predictors"]["copy"]["all"][0]["n"], 10)
            none = run(root, "--split", "train")
            self.assertNotEqual(none.returncode, 0)
            self.assertIn("no vehicle within 25.0 m", none.stderr)
            bad = run(root, "--split", "nosuch")
            self.assertIn("no split 'nosuch'", bad.stderr)
            os.remove(os.path.join(root, "v1.0-mini", "ego_pose.json"))
            missing = run(root)
            self.assertNotEqual(missing.returncode, 0)
            self.assertIn("ego_pose.json", missing.stderr)


if __name__ == "__main__":
    unittest.main()
