"""scripts/results_table.py: one row per metrics.json, the protocol's numbers x100 and the
short-range IoU of frames 0, 2 and 4 (now, +1 s, +2 s) from per_frame."""
import json
import os
import subprocess
import sys
import tempfile
import unittest

SCRIPT = os.path.join(os.path.dirname(__file__), "..", "..", "scripts", "results_table.py")


class ResultsTableTest(unittest.TestCase):
    def test_row_from_metrics(self):
        metrics = {
            "num_samples": 272,
            "iou": {"short": 0.329, "long": 0.261},
            "vpq": {"short": 0.163, "long": 0.114},
            "per_frame": {"iou": {"short": [0.524, 0.384, 0.274, 0.212, 0.171], "long": [0, 0, 0, 0, 0]}},
            "hdmap_iou": {"drivable": {"long": 0.88}, "lane": {"long": 0.802}},
        }
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "metrics.json")
            json.dump(metrics, open(path, "w"))
            out = os.path.join(d, "t.md")
            run = subprocess.run([sys.executable, SCRIPT, out, f"trained, 2400 steps={path}"], capture_output=True, text=True)
            self.assertEqual(run.returncode, 0, run.stderr)
            lines = open(out).read().splitlines()
        self.assertEqual(len(lines), 3)
        self.assertTrue(lines[0].startswith("| Model | Samples | IoU Short"))
        self.assertEqual(lines[2], "| trained, 2400 steps | 272 | 32.9 | 26.1 | 16.3 | 11.4 | 52.4 / 27.4 / 17.1 | 88.0 | 80.2 |")


if __name__ == "__main__":
    unittest.main()
