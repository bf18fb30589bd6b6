#!/usr/bin/python3
"""Is the traffic of a nuScenes-format world predictable from the model's 1 s of history?

Reads the tables of a dataroot directly (sample, sample_annotation, instance, category,
sample_data, ego_pose, splits.json) and, for every vehicle annotated at a sample with the full
window (2 past and 4 future key frames in its scene) and within --range metres of the ego on
both axes, predicts its box centre at +0.5 .. +2 s from its annotated past in the global frame:
  copy       it stays where it is now;
  cv_0.5s    constant velocity from its last 0.5 s (now minus one frame back);
  cv_1s      constant velocity from the whole 1 s (now minus two frames back);
  ca_1s      constant acceleration through the three past positions;
  oracle_cv  constant velocity from now to the first FUTURE frame (what
             scripts/motion_headroom.py's "cv" row uses: it reads the future).
The error is the distance to the annotated future centre, in metres. A vehicle missing from a
past frame has no history (counted apart); one missing from a future frame is not scored at
that horizon. Printed per horizon: mean and median error and the share within --hit metres, for
all vehicles and for those moving faster than 1 m/s now (cv_0.5s speed).
Also what the labels do with the same vehicles: of those the present's labels keep (visibility
token other than "1", FIERY's filter), the share that a future frame's labels drop, because
the vehicle is not annotated there or is less than 40 % visible there (token "1"). No model
can foresee that (it depends on where the occluders and the ego will be), so a calibrated one
gives those cells less than certainty. Split into vehicles standing now (with history, at most
1 m/s) and moving ones.
Usage: motion_predictability.py DATAROOT [--version v1.0-mini] [--split val] [--range 25]
       [--hit 1.0] [--json OUT.json]
"""
import argparse
import json
import os
import sys

import numpy as np

PREDICTORS = ("copy", "cv_0.5s", "cv_1s", "ca_1s", "oracle_cv")
FRAME_S = 0.5


def load(root, name):
    path = os.path.join(root, name + ".json")
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        sys.exit(f"motion_predictability: {path}: {e}")


def scene_chains(samples):
    """{sample token: (its scene's key frames in order, its index)}."""
    by_token = {s["token"]: s for s in samples}
    where = {}
    for s in samples:
        if s["prev"]:
            continue
        chain, t = [], s["token"]
        while t:
            chain.append(t)
            t = by_token[t]["next"]
        for i, token in enumerate(chain):
            where[token] = (chain, i)
    return where


def ego_positions(root, samples):
    """{sample token: the ego's global (x, y, yaw) at its key-frame LIDAR_TOP sample_data}."""
    poses = {p["token"]: p for p in load(root, "ego_pose")}
    sensors = {s["token"]: s["channel"] for s in load(root, "sensor")}
    calibrated = {c["token"]: sensors[c["sensor_token"]] for c in load(root, "calibrated_sensor")}
    out = {}
    for d in load(root, "sample_data"):
        if d.get("is_key_frame") and calibrated.get(d["calibrated_sensor_token"]) == "LIDAR_TOP":
            p = poses[d["ego_pose_token"]]
            w, x, y, z = p["rotation"]
            yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
            out[d["sample_token"]] = (p["translation"][0], p["translation"][1], yaw)
    missing = [s["token"] for s in samples if s["token"] not in out]
    if missing:
        sys.exit(f"motion_predictability: sample {missing[0]} has no key-frame LIDAR_TOP sample_data")
    return out


def predict(past2, past1, now, future1, horizon):
    """Every predictor's centre at `horizon` frames ahead (2-vectors; None without history)."""
    k = horizon
    out = {"copy": now, "oracle_cv": now + k * (future1 - now) if future1 is not None else None}
    out["cv_0.5s"] = now + k * (now - past1) if past1 is not None else None
    out["cv_1s"] = now + k * (now - past2) / 2 if past2 is not None else None
    if past1 is not None and past2 is not None:
        v = now - past1  # per frame
        a = (now - past1) - (past1 - past2)
        out["ca_1s"] = now + k * v + 0.5 * a * k * (k + 1)
    else:
        out["ca_1s"] = None
    return out


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("dataroot")
    parser.add_argument("--version", default="v1.0-mini")
    parser.add_argument("--split", default="val")
    parser.add_argument("--range", type=float, default=25.0, help="half-extent of the BEV square in metres")
    parser.add_argument("--hit", type=float, default=1.0, help="an error below this many metres is a hit")
    parser.add_argument("--json", help="also write the numbers here")
    args = parser.parse_args(argv)
    root = os.path.join(args.dataroot, args.version)
    splits = load(root, "splits")
    if args.split not in splits:
        sys.exit(f"motion_predictability: no split '{args.split}' in {root}/splits.json ({', '.join(splits)})")
    scenes = {s["token"]: s["name"] for s in load(root, "scene")}
    wanted = set(splits[args.split])
    samples = load(root, "sample")
    where = scene_chains(samples)
    scene_of = {s["token"]: scenes[s["scene_token"]] for s in samples}
    ego = ego_positions(root, samples)
    categories = {c["token"]: c["name"] for c in load(root, "category")}
    vehicle = {i["token"] for i in load(root, "instance") if categories[i["category_token"]].startswith("vehicle.")}
    at = {}  # (sample, instance) -> centre
    labelled = set()  # (sample, instance) that FIERY's visibility filter keeps
    for a in load(root, "sample_annotation"):
        if a["instance_token"] in vehicle:
            at[(a["sample_token"], a["instance_token"])] = np.array(a["translation"][:2], dtype=float)
            if a.get("visibility_token", "") != "1":
                labelled.add((a["sample_token"], a["instance_token"]))
    per_sample = {}
    for (sample, instance) in at:
        per_sample.setdefault(sample, []).append(instance)

    errors = {(p, k, moving): [] for p in PREDICTORS for k in range(1, 5) for moving in (False, True)}
    dropped = {kind: np.zeros(4) for kind in ("standing", "moving")}
    kept_now = {kind: 0 for kind in ("standing", "moving")}
    scored = no_history = samples_used = 0
    for s in samples:
        token = s["token"]
        chain, i = where[token]
        if scene_of[token] not in wanted or i < 2 or i + 4 >= len(chain):
            continue
        samples_used += 1
        ex, ey, yaw = ego[token]
        c, sn = np.cos(yaw), np.sin(yaw)
        for instance in per_sample.get(token, []):
            now = at[(token, instance)]
            dx, dy = now[0] - ex, now[1] - ey
            fx, fy = c * dx + sn * dy, -sn * dx + c * dy  # in the ego frame
            if abs(fx) > args.range or abs(fy) > args.range:
                continue
            past1, past2 = at.get((chain[i - 1], instance)), at.get((chain[i - 2], instance))
            future = [at.get((chain[i + k], instance)) for k in range(1, 5)]
            if past1 is None or past2 is None:
                no_history += 1
            scored += 1
            moving = past1 is not None and np.linalg.norm(now - past1) / FRAME_S > 1.0
            if past1 is not None and (token, instance) in labelled:
                kind = "moving" if moving else "standing"
                kept_now[kind] += 1
                dropped[kind] += [(chain[i + k], instance) not in labelled for k in range(1, 5)]
            for k in range(1, 5):
                if future[k - 1] is None:
                    continue
                for name, guess in predict(past2, past1, now, future[0], k).items():
                    if guess is None:
                        continue
                    e = float(np.linalg.norm(guess - future[k - 1]))
                    errors[(name, k, False)].append(e)
                    if moving:
                        errors[(name, k, True)].append(e)
    if scored == 0:
        sys.exit(f"motion_predictability: no vehicle within {args.range} m at a full-window sample of "
                 f"split '{args.split}'")
    result = {"samples": samples_used, "vehicles": scored, "without_history": no_history, "hit_m": args.hit,
              "range_m": args.range, "split": args.split, "predictors": {}}
    for moving in (False, True):
        print("vehicles moving faster than 1 m/s" if moving else "all vehicles",
              "(error in m at +0.5 / +1 / +1.5 / +2 s: mean, median, share within %.1f m)" % args.hit)
        for name in PREDICTORS:
            rows = []
            for k in range(1, 5):
                e = np.array(errors[(name, k, moving)])
                rows.append({"n": len(e), "mean": float(e.mean()) if len(e) else None,
                             "median": float(np.median(e)) if len(e) else None,
                             "hit": float((e < args.hit).mean()) if len(e) else None})
            result["predictors"].setdefault(name, {})["moving" if moving else "all"] = rows
            cells = ["%5.2f %5.2f %4.0f%%" % (r["mean"], r["median"], 100 * r["hit"]) if r["n"] else "-" for r in rows]
            print(f"  {name:10s} " + " | ".join(cells))
    result["dropped_from_labels"] = {}
    print("share of the vehicles in the present's labels that the labels drop at +0.5 / +1 / +1.5 / +2 s")
    for kind in ("standing", "moving"):
        n = kept_now[kind]
        shares = [float(d / n) if n else None for d in dropped[kind]]
        result["dropped_from_labels"][kind] = {"n": n, "share": shares}
        print(f"  {kind:8s} ({n}) " + " | ".join("%.3f" % v if v is not None else "-" for v in shares))
    print(f"{samples_used} samples, {scored} vehicles in range ({no_history} without 1 s of history)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1:])
