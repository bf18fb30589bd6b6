#!/usr/bin/env bash
# A world with sweeps (non-key camera and lidar frames between the key frames, as real
# nuScenes has) through the commands, against the same world without them: `tbp check`
# passes it, and `tbp labels` and `tbp eval` give the same bytes and the same metrics, since
# the readers use key frames only. A third world also takes each camera's key frame when the
# spinning lidar passes it (0 to 42 ms late, with its own ego pose, as in nuScenes): it passes
# `tbp check`, every sample of `tbp eval` is done, and the shipped model scores about as on the
# world whose cameras fire together.
# Usage: sweeps_eval_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$(dirname "${BASH_SOURCE[0]}")/../lib/checks.sh"  # check, contains, exit_code
cd "$scratch"

world=(--scenes 2 --samples-per-scene 8 --image-size 256x144 --seed 5)
check "generate without sweeps" exit_code 0 gen_plain.txt "$tbp" generate --out plain "${world[@]}"
check "generate with sweeps" exit_code 0 gen_sweeps.txt "$tbp" generate --out sweeps "${world[@]}" --sweeps
check "the sweeps world has sweeps" test -d sweeps/sweeps/CAM_FRONT -a -d sweeps/sweeps/LIDAR_TOP
check "tbp check passes it" exit_code 0 check.txt "$tbp" check --dataroot sweeps --version v1.0-mini --images
check "tbp check counts them apart" contains check.txt "key-frame and [1-9][0-9]* sweep sample_data"

same_tree() {  # same_tree A B SUBDIR: the .npy files under A/SUBDIR and B/SUBDIR are byte-identical
  "$py" - "$1/$3" "$2/$3" <<'PY'
import filecmp, os, sys
a, b = sys.argv[1:]
files = lambda d: sorted(os.path.relpath(os.path.join(r, f), d) for r, _, fs in os.walk(d) for f in fs if f.endswith(".npy"))
assert files(a) and files(a) == files(b), (len(files(a)), len(files(b)))
different = [f for f in files(a) if not filecmp.cmp(os.path.join(a, f), os.path.join(b, f), shallow=False)]
assert not different, different[:5]
PY
}
for w in plain sweeps; do
  check "labels: $w" exit_code 0 "labels_$w.txt" "$tbp" labels --dataroot "$w" --version v1.0-mini --split train \
    --out "labels_$w"
  check "eval: $w" exit_code 0 "eval_$w.txt" "$tbp" eval --graph "$root/configs/tbp_former_tiny.pbtxt" --dataroot "$w" \
    --version v1.0-mini --split train --checkpoint "$root/models/tiny_tbp_former.pt" --set executor.deterministic=true \
    --out "eval_$w"
done
check "labels are the same" same_tree labels_plain labels_sweeps .
check "predictions are the same" same_tree eval_plain eval_sweeps instances
check "metrics are the same" cmp eval_plain/metrics.json eval_sweeps/metrics.json

check "generate with camera delays" exit_code 0 gen_delays.txt "$tbp" generate --out delays "${world[@]}" --sweeps \
  --camera-delays
check "camera delays: tbp check passes it" exit_code 0 check_delays.txt "$tbp" check --dataroot delays \
  --version v1.0-mini --images
check "camera delays: the cameras of a sample are up to 42 ms apart" "$py" -c "
import json
t = lambda n: json.load(open('delays/v1.0-mini/' + n + '.json'))
samples = {s['token']: s['timestamp'] for s in t('sample')}
late = [sd['timestamp'] - samples[sd['sample_token']] for sd in t('sample_data')
        if sd['is_key_frame'] and sd['filename'].startswith('samples/CAM_')]
assert min(late) == 0 and 40000 < max(late) < 50000 and len(set(late)) == 6, sorted(set(late))"
check "camera delays: eval exits 0" exit_code 0 eval_delays.txt "$tbp" eval --graph "$root/configs/tbp_former_tiny.pbtxt" \
  --dataroot delays --version v1.0-mini --split train --checkpoint "$root/models/tiny_tbp_former.pt" --out eval_delays
check "camera delays: every sample done, scored about as without" "$py" -c "
import json
rows = [json.loads(l) for l in open('eval_delays/manifest.jsonl')]
assert rows and all(r['status'] == 'done' for r in rows), rows
a, b = json.load(open('eval_plain/metrics.json')), json.load(open('eval_delays/metrics.json'))
assert a['num_samples'] == b['num_samples'] > 0
for k in ('short', 'long'):
    assert abs(a['iou'][k] - b['iou'][k]) < 0.05, (k, a['iou'], b['iou'])"
finish
