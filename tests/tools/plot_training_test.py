"""scripts/plot_training.py: the run folder reader on hand-written logs (the plain sum of the
training terms, validation losses, evaluations placed at their epoch's step), the moving
average by hand, the PNG it writes, and its errors naming the file."""
import json
import os
import subprocess
import sys
import tempfile
import unittest

SCRIPT = os.path.join(os.path.dirname(__file__), "..", "..", "scripts", "plot_training.py")
sys.path.insert(0, os.path.dirname(SCRIPT))
import plot_training as pt  # noqa: E402


def write_jsonl(path, rows):
    with open(path, "w") as f:
        for r in rows:
            f.write(json.dumps(r) + "\n")


def write_metrics(path, iou, vpq):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        json.dump({"iou": {"short": iou, "long": 0.0}, "vpq": {"short": vpq, "long": 0.0}}, f)


def terms(step, epoch, seg, hdmap, weighted):
    return {"step": step, "epoch": epoch, "loss": weighted, "segmentation": seg, "centerness": 0.5,
            "offset": 1.0, "flow": 2.0, "hdmap": hdmap}


def make_run(folder, hdmap_weight=None, final_eval=False):
    os.makedirs(folder)
    write_jsonl(os.path.join(folder, "train_log.jsonl"),
                [terms(1, 0, 1.0, 0.5, -7.0), terms(2, 0, 0.5, 0.25, -8.0), terms(3, 1, 0.25, 0.0, -9.0)])
    write_jsonl(os.path.join(folder, "val_log.jsonl"),
                [{"step": 2, "epoch": 0, "loss": 6.0}, {"step": 3, "epoch": 1, "loss": 5.0}])
    if hdmap_weight is not None:
        with open(os.path.join(folder, "train_options.pbtxt"), "w") as f:
            f.write("epochs: 2\nloss {\n  hdmap_weight: %g\n}\n" % hdmap_weight)
    write_metrics(os.path.join(folder, "val", "epoch_1", "metrics.json"), 0.25, 0.125)
    write_metrics(os.path.join(folder, "val", "epoch_2", "metrics.json"), 0.5, 0.375)
    if final_eval:
        write_metrics(os.path.join(folder, "eval", "metrics.json"), 0.75, 0.5)


class ReaderTest(unittest.TestCase):
    def test_plain_sum_of_the_terms_not_the_weighted_loss(self):
        with tempfile.TemporaryDirectory() as d:
            make_run(os.path.join(d, "run"))
            run = pt.read_run(os.path.join(d, "run"))
            # seg + 0.5 + 1 + 2 + hdmap (weight 1 without a train_options.pbtxt)
            self.assertEqual(run["train"], [(1, 5.0), (2, 4.25), (3, 3.75)])
            self.assertEqual(run["val"], [(2, 6.0), (3, 5.0)])

    def test_hdmap_weight_from_the_run_options(self):
        with tempfile.TemporaryDirectory() as d:
            make_run(os.path.join(d, "run"), hdmap_weight=2.0)
            run = pt.read_run(os.path.join(d, "run"))
            self.assertEqual(run["train"], [(1, 5.5), (2, 4.5), (3, 3.75)])

    def test_evaluations_at_their_epoch_steps_and_the_final_one(self):
        with tempfile.TemporaryDirectory() as d:
            make_run(os.path.join(d, "run"), final_eval=True)
            run = pt.read_run(os.path.join(d, "run"))
            # epoch_1 ended at step 2, epoch_2 at step 3; eval/ after the last step (3).
            self.assertEqual(run["evals"], [(2, 25.0, 12.5), (3, 50.0, 37.5), (3, 75.0, 50.0)])

    def test_moving_average_by_hand(self):
        self.assertEqual(pt.moving_average([1, 2, 3, 4, 5], 2), [1, 1.5, 2.5, 3.5, 4.5])
        self.assertEqual(pt.moving_average([4, 8], 5), [4, 6])

    def test_missing_log_names_the_file(self):
        with tempfile.TemporaryDirectory() as d:
            with self.assertRaises(SystemExit) as e:
                pt.read_run(d)
            self.assertIn(os.path.join(d, "train_log.jsonl"), str(e.exception))

    def test_missing_term_names_the_file_and_the_term(self):
        with tempfile.TemporaryDirectory() as d:
            make_run(os.path.join(d, "run"))
            write_jsonl(os.path.join(d, "run", "train_log.jsonl"), [{"step": 1, "loss": 2.0}])
            with self.assertRaises(SystemExit) as e:
                pt.read_run(os.path.join(d, "run"))
            self.assertIn("train_log.jsonl: a line has no 'segmentation'", str(e.exception))

    def test_bad_line_names_file_and_line(self):
        with tempfile.TemporaryDirectory() as d:
            make_run(os.path.join(d, "run"))
            with open(os.path.join(d, "run", "val_log.jsonl"), "a") as f:
                f.write("{not json\n")
            with self.assertRaises(SystemExit) as e:
                pt.read_run(os.path.join(d, "run"))
            self.assertIn("val_log.jsonl line 3 is not JSON", str(e.exception))


class PlotTest(unittest.TestCase):
    def test_writes_a_png_of_several_runs(self):
        with tempfile.TemporaryDirectory() as d:
            make_run(os.path.join(d, "a"))
            make_run(os.path.join(d, "b"), final_eval=True)
            out = os.path.join(d, "curves.png")
            r = subprocess.run([sys.executable, SCRIPT, "--out", out, "--title", "t", os.path.join(d, "a") + "=x/seed_1",
                                os.path.join(d, "b") + "=x/seed_2"], capture_output=True, text=True)
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertIn("(2 runs)", r.stdout)
            with open(out, "rb") as f:
                self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")
            self.assertGreater(os.path.getsize(out), 10000)


if __name__ == "__main__":
    unittest.main()
