#!/usr/bin/python3
"""How much predicting motion is worth on a labelled split (`tbp labels` output).

Compares two predictions made from the GROUND TRUTH, per future frame, with FIERY's IoU
(intersection and union summed over samples, vehicles only):
  copy  the present mask copied to every future frame (what a model that has learned the
        present perfectly, and no motion, scores);
  cv    every present instance moved at constant velocity: its displacement from the present
        to the first future frame (mask centroids, in cells) times t. An oracle (it reads the
        first future frame), so "cv - copy" bounds what motion adds for a model whose present
        is perfect and whose future is constant velocity.
Usage: motion_headroom.py LABELS_DIR [--resolution 1.0] [--short 30] [--json OUT.json]
LABELS_DIR holds one folder per sample with segmentation.npy and instance.npy [T'+1, X, Y].
"""
import argparse
import json
import os
import sys

import numpy as np


def constant_velocity(instance):
    """[T, X, Y] instance ids -> [T, X, Y] bool: each id of frame 0 moved by t * (its
    centroid in frame 1 - its centroid in frame 0), rounded to cells; an id missing from
    frame 1 stays where it is."""
    frames, rows, cols = instance.shape
    out = np.zeros(instance.shape, dtype=bool)
    for i in np.unique(instance[0]):
        if i == 0:
            continue
        xs, ys = np.nonzero(instance[0] == i)
        nxt = np.nonzero(instance[1] == i)
        step = (np.array(nxt).mean(1) - np.array([xs, ys]).mean(1)) if len(nxt[0]) else np.zeros(2)
        for t in range(frames):
            sx = np.round(xs + step[0] * t).astype(int)
            sy = np.round(ys + step[1] * t).astype(int)
            keep = (sx >= 0) & (sx < rows) & (sy >= 0) & (sy < cols)
            out[t, sx[keep], sy[keep]] = True
    return out


def central(mask, cells):
    """The central cells x cells window of [T, X, Y]."""
    r0 = (mask.shape[1] - cells) // 2
    c0 = (mask.shape[2] - cells) // 2
    return mask[:, r0:r0 + cells, c0:c0 + cells]


def accumulate(totals, segmentation, instance, short_cells):
    """Adds one sample's per-frame intersections and unions to totals[name] = [I, U]."""
    truth = segmentation.astype(bool)
    predictions = {"copy": np.broadcast_to(truth[0], truth.shape), "cv": constant_velocity(instance)}
    for name, pred in predictions.items():
        for area, cells in (("short", short_cells), ("long", truth.shape[1])):
            g, p = central(truth, cells), central(pred, cells)
            inter, union = totals.setdefault((name, area), [np.zeros(len(g)), np.zeros(len(g))])
            inter += (g & p).sum((1, 2))
            union += (g | p).sum((1, 2))


def summarise(totals):
    """{name: {area: {"per_frame": [...], "all": x}}}, IoU as fractions."""
    out = {}
    for (name, area), (inter, union) in sorted(totals.items()):
        per_frame = [float(i / u) if u > 0 else float("nan") for i, u in zip(inter, union)]
        out.setdefault(name, {})[area] = {"per_frame": per_frame, "all": float(inter.sum() / max(union.sum(), 1))}
    return out


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("labels")
    parser.add_argument("--resolution", type=float, default=1.0, help="cell size in metres")
    parser.add_argument("--short", type=float, default=30.0, help="side of the short-range square in metres")
    parser.add_argument("--json", help="also write the numbers here")
    args = parser.parse_args(argv)
    totals, samples = {}, 0
    for token in sorted(os.listdir(args.labels)):
        folder = os.path.join(args.labels, token)
        seg_path = os.path.join(folder, "segmentation.npy")
        if not os.path.isfile(seg_path):
            continue
        seg = np.load(seg_path)
        inst = np.load(os.path.join(folder, "instance.npy"))
        if seg.ndim != 3 or inst.shape != seg.shape or seg.shape[0] < 2:
            sys.exit(f"motion_headroom: {folder}: segmentation {seg.shape} and instance {inst.shape} must be "
                     "the same [T'+1 >= 2, X, Y]")
        accumulate(totals, seg, inst, int(round(args.short / args.resolution)))
        samples += 1
    if samples == 0:
        sys.exit(f"motion_headroom: no sample folders with segmentation.npy under {args.labels}")
    result = summarise(totals)
    result["samples"] = samples
    for name in ("copy", "cv"):
        for area in ("short", "long"):
            r = result[name][area]
            frames = " / ".join(f"{100 * x:.1f}" for x in r["per_frame"])
            print(f"{name:4s} {area:5s} IoU per frame {frames}; all frames {100 * r['all']:.1f}")
    print(f"{samples} samples")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1:])
