#!/usr/bin/python3
"""Training curves of `tbp train` / `tbp ablate` runs as one PNG: the training loss (the plain
sum of its terms, as the validation loss is; a moving average over the steps), the validation
loss at each epoch end, and the vehicle IoU and VPQ (short range) of every evaluation the run
folder holds (the metrics of val/epoch_<e>/ at each epoch end, and of eval/ after an ablation
run).

Usage: plot_training.py --out curves.png [--title T] RUN[=LABEL] [RUN[=LABEL] ...]
A RUN is a folder tbp train wrote (train_log.jsonl, val_log.jsonl); LABEL names it in the legend
(default: the folder's name). Runs that share a LABEL prefix before '/' share a colour, so the
seeds of one ablation variant ("gru/seed_1", "gru/seed_2") read as one.
"""
import argparse
import glob
import json
import os
import re
import sys


def read_jsonl(path):
    if not os.path.exists(path):
        raise SystemExit("plot_training: %s does not exist (not a tbp train folder?)" % path)
    rows = []
    with open(path) as f:
        for number, line in enumerate(f, 1):
            if not line.strip():
                continue
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError as e:
                raise SystemExit("plot_training: %s line %d is not JSON: %s" % (path, number, e))
    return rows


def read_run(folder):
    """{'train': [(step, loss)], 'val': [(step, loss)], 'evals': [(step, iou_short, vpq_short)]}."""
    # train_log's "loss" is the learned (uncertainty) weighting the optimiser saw; the plain sum
    # of the terms is what val_log's "loss" is, so that is what the two panels compare.
    weight = hdmap_weight(folder)
    train_path = os.path.join(folder, "train_log.jsonl")
    train = [(field(r, "step", train_path), plain_sum(r, weight, train_path)) for r in read_jsonl(train_path)]
    val_path = os.path.join(folder, "val_log.jsonl")
    val_rows = read_jsonl(val_path) if os.path.exists(val_path) else []
    val = [(field(r, "step", val_path), field(r, "loss", val_path)) for r in val_rows]
    evals = []
    # val/epoch_<e>/ holds epoch e's evaluation; its step is that epoch's line in val_log.jsonl.
    step_of_epoch = {field(r, "epoch", val_path) + 1: r["step"] for r in val_rows}
    for path in glob.glob(os.path.join(folder, "val", "epoch_*", "metrics.json")):
        epoch = int(re.search(r"epoch_(\d+)", path).group(1))
        if epoch in step_of_epoch:
            evals.append((step_of_epoch[epoch],) + scores(path))
        else:
            print("plot_training: %s: %s has no line for epoch %d, so it is not drawn" % (path, val_path, epoch),
                  file=sys.stderr)
    final = os.path.join(folder, "eval", "metrics.json")
    if os.path.exists(final) and train:
        evals.append((train[-1][0],) + scores(final))
    return {"train": train, "val": sorted(val), "evals": sorted(evals)}


def hdmap_weight(folder):
    """loss.hdmap_weight of the run's train_options.pbtxt (1 where it does not say)."""
    path = os.path.join(folder, "train_options.pbtxt")
    if os.path.exists(path):
        with open(path) as f:
            found = re.search(r"hdmap_weight:\s*([-+0-9.eE]+)", f.read())
        if found:
            return float(found.group(1))
    return 1.0


def field(row, name, path):
    if name not in row:
        raise SystemExit("plot_training: %s: a line has no '%s' (%s)" % (path, name, json.dumps(row)[:200]))
    return row[name]


def plain_sum(row, hdmap_weight, path):
    terms = [field(row, k, path) for k in ("segmentation", "centerness", "offset", "flow")]
    return sum(terms) + hdmap_weight * row.get("hdmap", 0.0)


def scores(metrics_path):
    with open(metrics_path) as f:
        m = json.load(f)
    return 100 * m["iou"]["short"], 100 * m["vpq"]["short"]


def moving_average(values, window):
    """Mean of the last `window` values at each position (fewer at the start)."""
    out, total = [], 0.0
    for i, v in enumerate(values):
        total += v
        if i >= window:
            total -= values[i - window]
        out.append(total / min(i + 1, window))
    return out


def plot(runs, out, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.6))
    colours = {}
    palette = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for label, run in runs:
        group = label.split("/")[0]
        colour = colours.setdefault(group, palette[len(colours) % len(palette)])
        steps = [s for s, _ in run["train"]]
        losses = [l for _, l in run["train"]]
        window = max(1, len(losses) // 40)
        axes[0].plot(steps, moving_average(losses, window), color=colour, lw=1, label=label)
        if run["val"]:
            axes[1].plot(*zip(*run["val"]), "o-", color=colour, ms=3, label=label)
        if run["evals"]:
            s, iou, vpq = zip(*run["evals"])
            axes[2].plot(s, iou, "o-", color=colour, ms=3, label=label + " IoU")
            axes[2].plot(s, vpq, "s--", color=colour, ms=3, label=label + " VPQ")
    axes[0].set_title("training loss, sum of the terms (moving average)")
    axes[1].set_title("validation loss, each epoch end")
    axes[2].set_title("val vehicle IoU (solid) / VPQ (dashed), short, x100")
    for ax in axes[1:]:
        ax.set_xlim(axes[0].get_xlim())  # one step axis, so a lone final evaluation sits at its step
    for ax in axes:
        ax.set_xlabel("step")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--title", default="")
    parser.add_argument("runs", nargs="+")
    args = parser.parse_args(argv)
    runs = []
    for spec in args.runs:
        folder, _, label = spec.partition("=")
        runs.append((label or os.path.basename(os.path.normpath(folder)), read_run(folder)))
    plot(runs, args.out, args.title)
    print("plot_training: %s (%d runs)" % (args.out, len(runs)))


if __name__ == "__main__":
    main(sys.argv[1:])
