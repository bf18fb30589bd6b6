"""Checks a `tbp run` of the tiny TBP-Former graph: the manifest lists the expected number of
samples, and each sample's segmentation is [5, 2, 50, 50] (present + 4 futures, background and
vehicle, the 50 x 50 grid) with the class axis summing to 1 (a softmax).
Usage: tiny_run_outputs.py <run folder> <samples>"""
import json
import os
import sys

import numpy as np

out, want = sys.argv[1], int(sys.argv[2])
tokens = [json.loads(line)["sample_token"] for line in open(os.path.join(out, "manifest.jsonl"))]
assert len(tokens) == want, (len(tokens), want, tokens)
for t in tokens:
    seg = np.load(os.path.join(out, t, "segmentation.npy"))
    assert seg.shape == (5, 2, 50, 50) and np.allclose(seg.sum(1), 1, atol=1e-5), (t, seg.shape)
