#!/usr/bin/python3
"""Pinned outputs of the shipped models: summarise a `tbp eval` folder, compare it with the
pinned expectation, and (for scripts/pin_outputs.sh) measure tolerances and write a new one.

  pinned_outputs.py compare EXPECTED.json EVAL_DIR WORLD_DIR
      exit 0 when every pinned number is within its tolerance; else exit 1 and print each
      number that moved, pinned and now side by side.
  pinned_outputs.py pin --tbp TBP --resolution R --world WORLD_DIR --base EVAL_DIR
                        --variant NAME=EVAL_DIR [...] --why TEXT --out EXPECTED.json [--describe JSON]
      measures each number's variation and writes EXPECTED.json (see `measure_tolerances`).

What is pinned, per model:
  * the metrics as `tbp eval` reports them (x100): vehicle IoU and VPQ at short and long range,
    pooled and at each of the 5 frames (present, +0.5 s .. +2 s), and the HD-map IoU (drivable,
    lane) at both ranges;
  * statistics of the raw heads, pooled over the samples in token order: per head, frame and
    channel the mean, the root mean square and the two first moments along rows and columns
    (mean of value * (i + 0.5) / n - 0.5), so a map that is shifted, flipped or transposed moves
    them even where the mean stays. The metrics are quantised (an argmax, a threshold); these
    move with any change of the computation larger than float rounding.
Python with numpy, for tests and tools only (Debian's /usr/bin/python3).
"""
import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

HEADS = ("segmentation", "centerness", "offset", "flow", "hdmap")
FRAMES = 5
# Floors of the tolerances: float summation noise of the statistics (absolute), and of the
# metrics in reported points.
STAT_FLOOR = 1e-6
METRIC_FLOOR = 1e-4
NOISE_FACTOR = 100  # noise trials perturb by this many times the measured deviation
TRIALS = 8


def tokens(eval_dir):
    return sorted(t for t in os.listdir(eval_dir)
                  if len(t) == 32 and os.path.isfile(os.path.join(eval_dir, t, "segmentation.npy")))


def load_heads(eval_dir):
    return {t: {h: np.load(os.path.join(eval_dir, t, h + ".npy")) for h in HEADS} for t in tokens(eval_dir)}


def channels_of(head, array):
    """(name suffix, [frames..., rows, cols] float64 view) per channel that is pinned."""
    a = array.astype(np.float64)
    if head == "segmentation":  # softmax over 2 classes: channel 0 is 1 - channel 1
        return [("", a[:, 1])]
    if head == "centerness":
        return [("", a[:, 0])]
    if head in ("offset", "flow"):
        return [(".row", a[:, 0]), (".col", a[:, 1])]
    return [(".drivable", a[0][None]), (".lane", a[1][None])]  # hdmap [2, rows, cols]: no time axis


def raw_statistics(heads):
    """Pooled statistics over every sample: name -> value."""
    sums = {}
    for t in sorted(heads):
        for head in HEADS:
            for suffix, maps in channels_of(head, heads[t][head]):
                rows, cols = maps.shape[-2:]
                r = (np.arange(rows) + 0.5) / rows - 0.5
                c = (np.arange(cols) + 0.5) / cols - 0.5
                for f in range(maps.shape[0]):
                    m = maps[f]
                    key = head + suffix + ("" if head == "hdmap" else ".t%d" % f)
                    acc = sums.setdefault(key, np.zeros(5))
                    acc += [m.sum(), (m * m).sum(), (m * r[:, None]).sum(), (m * c[None, :]).sum(), m.size]
    stats = {}
    for key, (s, s2, sr, sc, n) in sums.items():
        stats[key + ".mean"] = s / n
        stats[key + ".rms"] = float(np.sqrt(s2 / n))
        stats[key + ".row_moment"] = sr / n
        stats[key + ".col_moment"] = sc / n
    return stats


def metric_values(metrics):
    """The reported metrics (x100): name -> value."""
    out = {}
    for kind in ("iou", "vpq"):
        for r in ("short", "long"):
            out["%s.%s" % (kind, r)] = 100 * metrics[kind][r]
            frames = metrics["per_frame"][kind][r]
            if len(frames) != FRAMES:
                raise SystemExit("per_frame %s %s has %d frames, expected %d" % (kind, r, len(frames), FRAMES))
            for f, v in enumerate(frames):
                out["%s.%s.t%d" % (kind, r, f)] = 100 * v
    for cls in ("drivable", "lane"):
        for r in ("short", "long"):
            out["hdmap.%s.%s" % (cls, r)] = 100 * metrics["hdmap_iou"][cls][r]
    return out


def pixel_quanta(metrics):
    """What one cell changing class moves each IoU by (x100, about 100 / union): name -> value.
    VPQ has no such unit (one instance's match moves it by a whole IoU)."""
    out = {}
    for r in ("short", "long"):
        c = metrics["counts"][r]
        out["iou.%s" % r] = 100.0 / max(1, c["iou_tp"] + c["iou_fp"] + c["iou_fn"])
        for f, frame in enumerate(c["per_frame"]):
            out["iou.%s.t%d" % (r, f)] = 100.0 / max(1, frame["iou_tp"] + frame["iou_fp"] + frame["iou_fn"])
        for cls, layer in zip(("drivable", "lane"), c["hdmap"]):
            out["hdmap.%s.%s" % (cls, r)] = 100.0 / max(1, layer["tp"] + layer["fp"] + layer["fn"])
    return out


def summarise(eval_dir, metrics_file=None):
    with open(metrics_file or os.path.join(eval_dir, "metrics.json")) as f:
        metrics = json.load(f)
    heads = load_heads(eval_dir)
    return {"samples": len(heads), "scored": metrics["num_samples"], "metrics": metric_values(metrics),
            "raw": raw_statistics(heads), "quanta": pixel_quanta(metrics)}


def world_digest(world_dir):
    """sha256 over every file of the generated world, by relative path."""
    h = hashlib.sha256()
    for base, dirs, files in os.walk(world_dir):
        dirs.sort()
        for name in sorted(files):
            path = os.path.join(base, name)
            h.update(os.path.relpath(path, world_dir).encode() + b"\0")
            with open(path, "rb") as f:
                h.update(f.read())
    return h.hexdigest()


def generator_version(world_dir):
    with open(os.path.join(world_dir, "synthetic_manifest.json")) as f:
        return json.load(f).get("generator_version")


# --- compare -----------------------------------------------------------------------------------

def compare(expected_file, eval_dir, world_dir):
    if not os.path.exists(expected_file):
        print("%s: no pinned outputs; pin them with scripts/pin_outputs.sh --why \"...\"" % expected_file)
        return 1
    with open(expected_file) as f:
        expected = json.load(f)
    name = expected["model"]
    problems = []
    version = generator_version(world_dir)
    if version != expected["world"]["generator_version"]:
        print("%s: the world generator is version %s, the outputs were pinned on version %s; the world "
              "itself changed, so re-pin (scripts/pin_outputs.sh --why ...)"
              % (name, version, expected["world"]["generator_version"]))
        return 1
    digest = world_digest(world_dir)
    if digest != expected["world"]["digest"]:
        print("%s: note: the generated world's files differ from the pinned world's (digest %s, pinned %s): "
              "the generator changed without a version bump, or this machine's libm or libjpeg rounds "
              "differently; the numbers below are compared anyway" % (name, digest[:12], expected["world"]["digest"][:12]))
    now = summarise(eval_dir)
    for what in ("samples", "scored"):
        if now[what] != expected[what]:
            problems.append((what, expected[what], now[what], 0))
    for group in ("metrics", "raw"):
        for key, pinned in expected[group].items():
            value = now[group].get(key)
            if value is None:
                problems.append((key, pinned["value"], float("nan"), pinned["tolerance"]))
            elif not abs(value - pinned["value"]) <= pinned["tolerance"]:
                problems.append((key, pinned["value"], value, pinned["tolerance"]))
        for key in sorted(set(now[group]) - set(expected[group])):
            problems.append((key + " (not pinned)", float("nan"), now[group][key], 0))
    checked = len(expected["metrics"]) + len(expected["raw"])
    if not problems:
        print("%s: %d pinned numbers within tolerance (%d samples, %d scored)"
              % (name, checked, now["samples"], now["scored"]))
        return 0
    print("%s: %d of %d pinned numbers moved (metrics x100; pinned %s: %s)"
          % (name, len(problems), checked, expected["pinned_on"], expected["why"]))
    print("  %-34s %14s %14s %12s %10s" % ("number", "pinned", "now", "change", "tolerance"))
    for key, old, new, tol in problems:
        print("  %-34s %14.6g %14.6g %+12.4g %10.3g" % (key, old, new, new - old, tol))
    print("  if the change is intended, re-pin with scripts/pin_outputs.sh --why \"...\" and say why in the commit")
    return 1


# --- pin ---------------------------------------------------------------------------------------

def perturbed_copy(heads, amplitude, rng, out_dir):
    """Writes the raw heads plus uniform noise of +-amplitude[head] into out_dir."""
    noisy = {}
    for t, per_head in heads.items():
        os.makedirs(os.path.join(out_dir, t))
        noisy[t] = {}
        for h, a in per_head.items():
            x = (a + rng.uniform(-amplitude[h], amplitude[h], a.shape)).astype(np.float32)
            np.save(os.path.join(out_dir, t, h + ".npy"), x)
            noisy[t][h] = x
    return noisy


def measure_tolerances(tbp, resolution, base_dir, variants):
    """Tolerance of each number = 2 x the largest change it showed over
      (a) the variant runs: the same eval under other numeric configurations standing for other
          runs and machines (the same run again; 2 intra-op threads, which reorder LibTorch's
          sums; ATen, oneDNN and OpenBLAS limited to AVX2, and to AVX without FMA); and
      (b) TRIALS re-scorings of the base run's raw heads perturbed by uniform noise of NOISE_FACTOR
          times the largest per-element deviation any variant showed for that head (at least
          STAT_FLOOR), through `tbp metrics` and FIERY's post-processing;
    and at least STAT_FLOOR (raw statistics), METRIC_FLOOR (metrics, points), and for an IoU one
    cell's worth (100 / its union): a cell whose two class scores tie within rounding may flip on
    another machine even where none flipped here."""
    base = summarise(base_dir)
    base_heads = load_heads(base_dir)
    groups = ("metrics", "raw")
    spread = {g: {k: 0.0 for k in base[g]} for g in groups}
    by_source = {}  # evidence: the largest change of any metric and statistic, per source

    def widen(source, summary):
        worst = by_source.setdefault(source, {g: 0.0 for g in groups})
        for g in groups:
            for k in spread[g]:
                change = abs(summary[g][k] - base[g][k])
                spread[g][k] = max(spread[g][k], change)
                worst[g] = max(worst[g], change)

    deviation = {h: 0.0 for h in HEADS}
    for name, vdir in variants:
        v = summarise(vdir)
        if v["samples"] != base["samples"] or v["scored"] != base["scored"]:
            raise SystemExit("variant %s scored %d of %d samples, the base %d of %d"
                             % (name, v["scored"], v["samples"], base["scored"], base["samples"]))
        widen(name, v)
        vheads = load_heads(vdir)
        for t in base_heads:
            for h in HEADS:
                deviation[h] = max(deviation[h], float(np.abs(vheads[t][h] - base_heads[t][h]).max()))
    amplitude = {h: NOISE_FACTOR * max(deviation[h], STAT_FLOOR) for h in HEADS}
    rng = np.random.default_rng(0)
    scratch = tempfile.mkdtemp(prefix="pin_noise_")
    try:
        for trial in range(TRIALS):
            out = os.path.join(scratch, "trial_%d" % trial)
            noisy = perturbed_copy(base_heads, amplitude, rng, out)
            metrics_file = os.path.join(out, "metrics.json")
            subprocess.run([tbp, "metrics", "--pred", out, "--gt", os.path.join(base_dir, "labels"),
                            "--out", metrics_file, "--resolution", str(resolution)],
                           check=True, stdout=subprocess.DEVNULL)
            with open(metrics_file) as f:
                widen("noise x%d" % NOISE_FACTOR, {"metrics": metric_values(json.load(f)), "raw": raw_statistics(noisy)})
    finally:
        shutil.rmtree(scratch)

    def tolerance(group, key):
        floor = STAT_FLOOR if group == "raw" else max(METRIC_FLOOR, base["quanta"].get(key, 0.0))
        return max(2 * spread[group][key], floor)

    pinned = {g: {k: {"value": base[g][k], "tolerance": tolerance(g, k)} for k in sorted(base[g])} for g in groups}
    evidence = {"variants": [n for n, _ in variants], "max_abs_deviation_per_head": deviation,
                "noise_amplitude_per_head": amplitude, "noise_trials": TRIALS,
                "largest_change_per_source": {s: {"metric_points": w["metrics"], "statistic": w["raw"]}
                                              for s, w in by_source.items()}}
    return base, pinned, evidence


def pin(args):
    variants = [tuple(v.rsplit("=", 1)) for v in args.variant]  # NAME=DIR; NAME may hold "="
    base, pinned, evidence = measure_tolerances(args.tbp, args.resolution, args.base, variants)
    expected = {
        "model": args.model,
        "describe": json.loads(args.describe),
        "why": args.why,
        "pinned_on": args.date,
        "world": {"generator_version": generator_version(args.world), "digest": world_digest(args.world)},
        "samples": base["samples"], "scored": base["scored"],
        "tolerance_rule": measure_tolerances.__doc__.strip(),
        "evidence": evidence,
        "metrics": pinned["metrics"], "raw": pinned["raw"],
    }
    old = None
    if os.path.exists(args.out):
        with open(args.out) as f:
            old = json.load(f)
    with open(args.out + ".tmp", "w") as f:
        json.dump(expected, f, indent=1, sort_keys=True)
        f.write("\n")
    os.replace(args.out + ".tmp", args.out)
    print("%s: pinned %d metrics and %d raw statistics into %s" % (args.model, len(pinned["metrics"]), len(pinned["raw"]),
                                                                   args.out))
    for source, worst in evidence["largest_change_per_source"].items():
        print("  %-28s largest metric change %.4g points, statistic %.3g" % (source, worst["metric_points"],
                                                                               worst["statistic"]))
    if old:
        moved = [(k, old["metrics"][k]["value"], v["value"]) for k, v in pinned["metrics"].items()
                 if k in old["metrics"] and abs(old["metrics"][k]["value"] - v["value"]) > old["metrics"][k]["tolerance"]]
        for k, a, b in moved:
            print("  %-22s %9.3f -> %9.3f" % (k, a, b))
        if not moved:
            print("  no metric moved beyond its old tolerance")
    return 0


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    c = sub.add_parser("compare")
    c.add_argument("expected")
    c.add_argument("eval_dir")
    c.add_argument("world_dir")
    p = sub.add_parser("pin")
    p.add_argument("--tbp", required=True)
    p.add_argument("--model", required=True)
    p.add_argument("--resolution", type=float, required=True)
    p.add_argument("--world", required=True)
    p.add_argument("--base", required=True)
    p.add_argument("--variant", action="append", default=[], required=True)
    p.add_argument("--why", required=True)
    p.add_argument("--date", required=True)
    p.add_argument("--describe", default="{}")
    p.add_argument("--out", required=True)
    args = parser.parse_args()
    if args.command == "compare":
        return compare(args.expected, args.eval_dir, args.world_dir)
    return pin(args)


if __name__ == "__main__":
    sys.exit(main())
