#!/usr/bin/env python3
"""Times torchvision's eager ResNet-101 on a batch of camera images, for tbp's `paper` benchmark.

Prints one JSON line: {"median_s": ..., "threads": ..., "runs": [...]}. Exit 3 when torchvision is
missing (the benchmark then reports the comparison as not measured).
Usage: bench_torchvision_resnet.py --threads 2 --images 6 --height 224 --width 480 --runs 5
"""
import argparse
import json
import sys
import time


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--images", type=int, default=6)
    p.add_argument("--height", type=int, default=224)
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--runs", type=int, default=5)
    a = p.parse_args()
    try:
        import torch
        import torchvision
    except ImportError as e:
        print(json.dumps({"error": str(e)}))
        return 3
    torch.set_num_threads(a.threads)
    model = torchvision.models.resnet101().eval()
    x = torch.randn(a.images, 3, a.height, a.width)
    runs = []
    with torch.inference_mode():
        model(x)  # warm-up
        for _ in range(a.runs):
            start = time.perf_counter()
            model(x)
            runs.append(time.perf_counter() - start)
    print(json.dumps({"median_s": sorted(runs)[len(runs) // 2], "threads": a.threads, "runs": runs}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
