"""Writes a Markdown table of tbp eval results: results_table.py OUT.md "row name=metrics.json"...

Besides the protocol's numbers over all five frames (present + 4 future), it shows the
short-range IoU of the present frame, +1 s and +2 s (metrics.json per_frame), where a model
that predicts motion separates from the present frame copied forward."""
import json
import sys


def main():
    out, rows = sys.argv[1], sys.argv[2:]
    lines = ["| Model | Samples | IoU Short | IoU Long | VPQ Short | VPQ Long | IoU now / +1 s / +2 s (short) "
             "| Drivable IoU | Lane IoU |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for row in rows:
        name, path = row.split("=", 1)
        m = json.load(open(path))
        hd = m.get("hdmap_iou", {})
        cells = [100 * m["iou"]["short"], 100 * m["iou"]["long"], 100 * m["vpq"]["short"], 100 * m["vpq"]["long"]]
        per_frame = m["per_frame"]["iou"]["short"]  # frames 0 (present) .. 4 (+2 s), 0.5 s apart
        frames = " / ".join(f"{100 * per_frame[t]:.1f}" for t in (0, 2, 4))
        tail = [100 * hd.get("drivable", {}).get("long", 0.0), 100 * hd.get("lane", {}).get("long", 0.0)]
        lines.append(f"| {name} | {m['num_samples']} | " + " | ".join(f"{c:.1f}" for c in cells) + f" | {frames} | "
                     + " | ".join(f"{c:.1f}" for c in tail) + " |")
    open(out, "w").write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
