#!/usr/bin/python3
"""How much predicting motion is worth on a labelled split (`tbp labels` output).

Compares two predictions made from the GROUND TRUTH, per future frame, with FIERY's IoU
(intersection and union summed over samples, vehicles only):
  copy  the present mask copied to every future frame (what a model that has learned the
        present perfectly, and no motion, scores);
  cv    every present instance moved at constant velocity: its displacement from the present
        to the first future frame (mask centroids, in cells) times t. An oracle (it reads the
        first future frame), so "cv - copy" bounds what motion adds for a model whose present
        is perfect and whose future is constant velocity. A vehicle cut by the grid's edge
        gets a centroid step biased by the cut.
Also counts the present vehicles and those faster than 1 m/s (step x resolution / 0.5 s).

With --pred (a `tbp eval` output folder: <token>/segmentation.npy [T'+1, 2, X, Y], background
and vehicle scores; only their argmax counts), the same for a model, on the samples it
predicted:
  model       its prediction (argmax, as FIERY evaluates);
  model_copy  its present copied to every future frame (the baseline of docs/results.md);
  model_cv    its present moved by the TRUE motion: each predicted cell on a present vehicle
              moves with that vehicle's centroid step (as cv), other cells stay. What perfect
              constant-velocity motion would add to this model's own perception.
and, per frame, the predicted area, precision and recall of these three (printed for the short
range, all in --json; a model that hedges predicts futures with fewer cells than the truth
has). When both folders hold flow.npy [T'+1, 2, X, Y], also the flow head's mean L1 error
(both channels, cells per frame) on the labels' known-flow cells of moving vehicles (flow of at
least half a cell per frame), against predicting zero flow there: a flow head no better than
zero has learned no motion.
Usage: motion_headroom.py LABELS_DIR [--pred EVAL_DIR] [--resolution 1.0] [--short 30]
       [--json OUT.json]
LABELS_DIR holds one folder per sample with segmentation.npy and instance.npy [T'+1, X, Y].
"""
import argparse
import json
import os
import sys

import numpy as np


def centroid_steps(instance):
    """{id: its centroid in frame 1 - its centroid in frame 0, in cells} for every id of
    frame 0 ([T, X, Y] instance ids, 0 = none); (0, 0) for an id missing from frame 1."""
    steps = {}
    for i in np.unique(instance[0]):
        if i == 0:
            continue
        now = np.array(np.nonzero(instance[0] == i)).mean(1)
        nxt = np.nonzero(instance[1] == i)
        steps[int(i)] = np.array(nxt).mean(1) - now if len(nxt[0]) else np.zeros(2)
    return steps


def constant_velocity(instance):
    """[T, X, Y] instance ids -> [T, X, Y] bool: each id of frame 0 moved by t times its
    centroid step (centroid_steps), rounded to cells."""
    return moved_by_truth(instance[0] != 0, instance)


def moved_by_truth(present, instance):
    """[X, Y] bool cells -> [T, X, Y] bool: cells on an instance of frame 0 move with its
    centroid step times t (centroid_steps), the others stay."""
    frames, rows, cols = instance.shape
    out = np.zeros(instance.shape, dtype=bool)
    xs, ys = np.nonzero(present)
    step = np.zeros((len(xs), 2))
    for i, d in centroid_steps(instance).items():
        step[instance[0, xs, ys] == i] = d
    for t in range(frames):
        sx = np.round(xs + step[:, 0] * t).astype(int)
        sy = np.round(ys + step[:, 1] * t).astype(int)
        keep = (sx >= 0) & (sx < rows) & (sy >= 0) & (sy < cols)
        out[t, sx[keep], sy[keep]] = True
    return out


def central(mask, cells):
    """The central cells x cells window of [T, X, Y] (cells <= min(X, Y))."""
    r0 = (mask.shape[1] - cells) // 2
    c0 = (mask.shape[2] - cells) // 2
    return mask[:, r0:r0 + cells, c0:c0 + cells]


def accumulate(totals, segmentation, instance, short_cells, logits=None):
    """Adds one sample's per-frame intersections, unions, predicted and true cells to
    totals[(name, area)] = [I, U, P, G]; logits [T, 2, X, Y] adds the model's three."""
    truth = segmentation.astype(bool)
    predictions = {"copy": np.broadcast_to(truth[0], truth.shape), "cv": constant_velocity(instance)}
    if logits is not None:
        model = logits[:, 1] > logits[:, 0]
        predictions.update(model=model, model_copy=np.broadcast_to(model[0], model.shape),
                           model_cv=moved_by_truth(model[0], instance))
    for name, pred in predictions.items():
        for area in ("short", "long"):
            g, p = (central(truth, short_cells), central(pred, short_cells)) if area == "short" else (truth, pred)
            sums = totals.setdefault((name, area), [np.zeros(len(g)) for _ in range(4)])
            sums[0] += (g & p).sum((1, 2))
            sums[1] += (g | p).sum((1, 2))
            sums[2] += p.sum((1, 2))
            sums[3] += g.sum((1, 2))


def accumulate_flow(sums, label_folder, pred_folder):
    """Adds one sample's flow errors: sums["model"], sums["zero"] and sums["cells"] per frame,
    over the known-flow cells (not 255) of vehicles moving at least 0.5 cell per frame."""
    label_path, pred_path = os.path.join(label_folder, "flow.npy"), os.path.join(pred_folder, "flow.npy")
    if not (os.path.isfile(label_path) and os.path.isfile(pred_path)):
        return
    truth, pred = np.load(label_path), np.load(pred_path)
    if truth.shape != pred.shape:
        sys.exit(f"motion_headroom: {pred_path}: flow {pred.shape} does not match the labels {truth.shape}")
    moving = (truth[:, 0] != 255) & (np.hypot(truth[:, 0], truth[:, 1]) >= 0.5)  # [T, X, Y]
    error = np.abs(pred - truth).sum(1)
    for name, values in (("model", error), ("zero", np.abs(truth).sum(1))):
        sums.setdefault(name, np.zeros(len(truth)))
        sums[name] += np.where(moving, values, 0).sum((1, 2))
    sums.setdefault("cells", np.zeros(len(truth)))
    sums["cells"] += moving.sum((1, 2))


def ratios(num, den):
    return [float(n / d) if d > 0 else None for n, d in zip(num, den)]  # None: nothing to divide by


def summarise(totals):
    """{name: {area: {"per_frame": IoU per frame, "all": IoU over all frames, "precision",
    "recall": per frame, "predicted_cells", "true_cells": per frame}}}, fractions."""
    out = {}
    for (name, area), (inter, union, predicted, true) in sorted(totals.items()):
        out.setdefault(name, {})[area] = {
            "per_frame": ratios(inter, union), "all": float(inter.sum() / max(union.sum(), 1)),
            "precision": ratios(inter, predicted), "recall": ratios(inter, true),
            "predicted_cells": [int(x) for x in predicted], "true_cells": [int(x) for x in true]}
    return out


def percent(values):
    return " / ".join("-" if x is None else f"{100 * x:.1f}" for x in values)


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("labels")
    parser.add_argument("--pred", help="a tbp eval output folder: also score its model (see above)")
    parser.add_argument("--resolution", type=float, default=1.0, help="cell size in metres")
    parser.add_argument("--short", type=float, default=30.0, help="side of the short-range square in metres")
    parser.add_argument("--frame-interval", type=float, default=0.5, help="seconds between label frames")
    parser.add_argument("--json", help="also write the numbers here")
    args = parser.parse_args(argv)
    totals, flow_sums, samples, vehicles, moving = {}, {}, 0, 0, 0
    short_cells = int(round(args.short / args.resolution))
    for token in sorted(os.listdir(args.labels)):
        folder = os.path.join(args.labels, token)
        seg_path = os.path.join(folder, "segmentation.npy")
        if not os.path.isfile(seg_path):
            continue
        inst_path = os.path.join(folder, "instance.npy")
        if not os.path.isfile(inst_path):
            sys.exit(f"motion_headroom: {folder}: has segmentation.npy but no instance.npy")
        seg, inst = np.load(seg_path), np.load(inst_path)
        if seg.ndim != 3 or inst.shape != seg.shape or seg.shape[0] < 2:
            sys.exit(f"motion_headroom: {folder}: segmentation {seg.shape} and instance {inst.shape} must be "
                     "the same [T'+1 >= 2, X, Y]")
        if short_cells > min(seg.shape[1:]):
            sys.exit(f"motion_headroom: --short {args.short} m is {short_cells} cells, larger than the "
                     f"{seg.shape[1]}x{seg.shape[2]} grid of {folder}")
        logits = None
        if args.pred:
            pred_path = os.path.join(args.pred, token, "segmentation.npy")
            if not os.path.isfile(pred_path):
                continue  # the model's samples only, so every row counts the same samples
            logits = np.load(pred_path)
            if logits.shape != (seg.shape[0], 2) + seg.shape[1:]:
                sys.exit(f"motion_headroom: {pred_path}: logits {logits.shape} do not match the labels "
                         f"{seg.shape} (want [T'+1, 2, X, Y])")
        accumulate(totals, seg, inst, short_cells, logits)
        if logits is not None:
            accumulate_flow(flow_sums, folder, os.path.join(args.pred, token))
        steps = centroid_steps(inst)
        vehicles += len(steps)
        moving += sum(np.hypot(*d) * args.resolution / args.frame_interval > 1.0 for d in steps.values())
        samples += 1
    if samples == 0:
        where = f"both {args.labels} and {args.pred}" if args.pred else args.labels
        sys.exit(f"motion_headroom: no sample folders with segmentation.npy in {where}")
    result = summarise(totals)
    result.update(samples=samples, vehicles=vehicles, faster_than_1_m_s=int(moving))
    names = ("copy", "cv") + (("model", "model_copy", "model_cv") if args.pred else ())
    for name in names:
        for area in ("short", "long"):
            r = result[name][area]
            print(f"{name:10s} {area:5s} IoU per frame {percent(r['per_frame'])}; all frames {100 * r['all']:.1f}")
    for name in names[2:]:
        r = result[name]["short"]
        print(f"{name:10s} short cells {' / '.join(map(str, r['predicted_cells']))} (truth "
              f"{' / '.join(map(str, r['true_cells']))}); precision {percent(r['precision'])}; "
              f"recall {percent(r['recall'])}")
    if flow_sums:
        cells = flow_sums["cells"]
        result["flow_l1_moving"] = {name: ratios(flow_sums[name], cells) for name in ("model", "zero")}
        result["flow_l1_moving"]["cells"] = [int(c) for c in cells]
        fmt = lambda xs: " / ".join("-" if x is None else f"{x:.2f}" for x in xs)
        print(f"flow L1 on moving vehicles per frame (cells): model {fmt(result['flow_l1_moving']['model'])}; "
              f"zero flow {fmt(result['flow_l1_moving']['zero'])}")
    print(f"{samples} samples; {vehicles} present vehicles, {moving} faster than 1 m/s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1:])
