#!/usr/bin/env python3
"""A sample_data table of trainval's size loads in bounded memory.

nuScenes trainval's sample_data.json is about 1 GB (2.6 M rows, mostly sweeps), and so is
its ego_pose.json. A reader that parsed each table into one JSON document would need several
times that in memory. This test generates a world with sweeps, inflates it by inserting extra
sweep rows into every sensor's prev/next chain (each with its own ego pose, timestamps kept
increasing) until sample_data.json reaches the size asked for, runs `check` on the inflated
and the original world, and compares their peak resident memory: the growth per byte of
table must stay under --max-ratio.

Usage: large_table_test.py --tool TBP_OR_STAND_IN --scratch DIR --megabytes 64 --max-ratio 1.5
The tool must have the `generate` and `check` subcommands (tbp, or the torch-free stand-in).
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import time
import uuid

VERSION = "v1.0-mini"


def run_measured(cmd):
    """Runs cmd; returns (exit code, combined output, seconds, peak RSS in bytes)."""
    start = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    out = proc.stdout.read().decode("utf-8", "replace")
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, out, time.monotonic() - start, usage.ru_maxrss * 1024


def chains(rows):
    """Yields each prev/next chain of sample_data as a list of rows, first to last."""
    by_token = {r["token"]: r for r in rows}
    for r in rows:
        if r["prev"] == "":
            chain = [r]
            while chain[-1]["next"]:
                chain.append(by_token[chain[-1]["next"]])
            yield chain


def inflate(src, dst, megabytes):
    """Copies world src to dst (files hard-linked) with sample_data.json grown to ~megabytes."""
    shutil.rmtree(dst, ignore_errors=True)
    shutil.copytree(src, dst, copy_function=os.link)
    tables = os.path.join(dst, VERSION)
    rows = json.load(open(os.path.join(src, VERSION, "sample_data.json")))
    poses = json.load(open(os.path.join(src, VERSION, "ego_pose.json")))
    pose_of = {p["token"]: p for p in poses}
    row_bytes = len(json.dumps(rows)) / len(rows)
    links = sum(len(c) - 1 for c in chains(rows))
    per_link = max(1, int((megabytes * 1e6 / row_bytes - len(rows)) / links))
    for path in ("sample_data.json", "ego_pose.json"):
        os.unlink(os.path.join(tables, path))  # a hard link to src's: never write through it
    with open(os.path.join(tables, "sample_data.json"), "w") as sd_out, \
         open(os.path.join(tables, "ego_pose.json"), "w") as pose_out:
        sd_out.write("[\n")
        pose_out.write("[\n")
        first = {"sd": True, "pose": True}

        def emit(kind, out, row):
            out.write(("" if first[kind] else ",\n") + json.dumps(row))
            first[kind] = False

        for p in poses:
            emit("pose", pose_out, p)
        for chain in chains(rows):
            for a, b in zip(chain, chain[1:] + [None]):
                if b is None:
                    emit("sd", sd_out, a)
                    break
                gap = b["timestamp"] - a["timestamp"]
                n = min(per_link, gap - 1)  # timestamps must still increase strictly
                tokens = [uuid.uuid4().hex for _ in range(n)]
                a = dict(a, next=tokens[0] if tokens else b["token"])
                emit("sd", sd_out, a)
                prev = a["token"]
                for k, token in enumerate(tokens):
                    t = a["timestamp"] + (k + 1) * gap // (n + 1)
                    pose = dict(pose_of[a["ego_pose_token"]], token=uuid.uuid4().hex, timestamp=t)
                    emit("pose", pose_out, pose)
                    emit("sd", sd_out, dict(a, token=token, prev=prev, next=tokens[k + 1] if k + 1 < n else b["token"],
                                            timestamp=t, is_key_frame=False, ego_pose_token=pose["token"]))
                    prev = token
                if tokens:
                    b["prev"] = prev
        sd_out.write("\n]\n")
        pose_out.write("\n]\n")
    return os.path.getsize(os.path.join(tables, "sample_data.json"))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tool", required=True)
    ap.add_argument("--scratch", required=True)
    ap.add_argument("--megabytes", type=float, default=64)
    ap.add_argument("--max-ratio", type=float, default=1.5)
    args = ap.parse_args()
    os.makedirs(args.scratch, exist_ok=True)
    base, big = os.path.join(args.scratch, "base"), os.path.join(args.scratch, "big")
    shutil.rmtree(base, ignore_errors=True)
    subprocess.run([args.tool, "generate", "--out", base, "--scenes", "2", "--samples-per-scene", "10",
                    "--image-size", "64x36", "--sweeps"], check=True, stdout=subprocess.DEVNULL)
    table_bytes = inflate(base, big, args.megabytes)
    results = {}
    for name, root in (("base", base), ("big", big)):
        code, out, seconds, rss = run_measured([args.tool, "check", "--dataroot", root, "--version", VERSION])
        if code != 0:
            sys.exit(f"FAIL: check of the {name} world exited {code}:\n{out[-3000:]}")
        results[name] = (out.strip().splitlines()[-1], seconds, rss)
    base_bytes = os.path.getsize(os.path.join(base, VERSION, "sample_data.json"))
    growth = results["big"][2] - results["base"][2]
    ratio = growth / (table_bytes - base_bytes)
    print(f"sample_data.json: {base_bytes / 1e6:.2f} MB -> {table_bytes / 1e6:.1f} MB "
          f"(ego_pose.json {os.path.getsize(os.path.join(big, VERSION, 'ego_pose.json')) / 1e6:.1f} MB)")
    for name, (line, seconds, rss) in results.items():
        print(f"  {name}: {seconds:.1f} s, peak RSS {rss / 1e6:.0f} MB: {line}")
    print(f"  memory growth per byte of sample_data.json: {ratio:.2f} (at most {args.max_ratio})")
    if "no problems" not in results["big"][0]:
        sys.exit("FAIL: the inflated world is not clean")
    if ratio > args.max_ratio:
        sys.exit(f"FAIL: {ratio:.2f} bytes of memory per byte of table, more than {args.max_ratio}")


if __name__ == "__main__":
    main()
