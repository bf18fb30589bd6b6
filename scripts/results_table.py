"""Writes a Markdown table of tbp eval results: results_table.py OUT.md "row name=metrics.json"..."""
import json
import sys


def main():
    out, rows = sys.argv[1], sys.argv[2:]
    lines = ["| Model | Samples | IoU Short | IoU Long | VPQ Short | VPQ Long | Drivable IoU | Lane IoU |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for row in rows:
        name, path = row.split("=", 1)
        m = json.load(open(path))
        hd = m.get("hdmap_iou", {})
        cells = [100 * m["iou"]["short"], 100 * m["iou"]["long"], 100 * m["vpq"]["short"], 100 * m["vpq"]["long"],
                 100 * hd.get("drivable", {}).get("long", 0.0), 100 * hd.get("lane", {}).get("long", 0.0)]
        lines.append(f"| {name} | {m['num_samples']} | " + " | ".join(f"{c:.1f}" for c in cells) + " |")
    open(out, "w").write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
