#!/usr/bin/env bash
# Hostile input against the tbp commands, as a user with a damaged or malicious dataset,
# config or command line would give it: 49 cases over file names, tables, tokens, splits, images,
# calibration, checkpoints, graph configs, plugins, options, output paths and command lines. Each case asserts the exit code, that the message
# names the file, token, node or option at fault, and (for batch runs) that the manifest
# accounts for every sample: done, or failed with its reason. None may end in a crash.
# Usage: hostile_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$(dirname "${BASH_SOURCE[0]}")/../lib/checks.sh"  # check, contains, exit_code
cd "$scratch"

"$tbp" generate --out world --scenes 2 --samples-per-scene 9 --image-size 256x144 >gen.txt 2>&1 ||
  { echo "FAIL: generate"; cat gen.txt; exit 1; }
version=(--version v1.0-mini)
decode() {  # decode WORLD OUT [ARGS...]: the image-reading graph over the train split
  "$tbp" run --graph "$root/configs/dataset_decode.pbtxt" --dataroot "$1" "${version[@]}" --split train --out "$2" \
    "${@:3}"
}
check "a clean world decodes" exit_code 0 clean.txt decode world clean
samples=$(wc -l <clean/manifest.jsonl)

# mutate NAME PYTHON [ARGS...]: a copy of the world at NAME, changed by PYTHON (which sees `root`,
# sys.argv[3:] and the helpers table(name) / save(name, rows) / first_camera_row()).
mutate() {
  rm -rf "$1" && cp -r world "$1"
  "$py" - "$1" "$2" "${@:3}" <<'PY'
import json, os, sys
root, code = sys.argv[1], sys.argv[2]
def table(name): return json.load(open(os.path.join(root, "v1.0-mini", name + ".json")))
def save(name, rows): json.dump(rows, open(os.path.join(root, "v1.0-mini", name + ".json"), "w"))
def first_camera_row(rows): return next(r for r in rows if r["filename"].startswith("samples/CAM_"))
exec(code)
PY
}
# manifest OUT FAILED PATTERN: every sample recorded; exactly FAILED failed, each reason matching PATTERN.
manifest() {
  "$py" - "$1/manifest.jsonl" "$samples" "$2" "$3" <<'PY'
import json, re, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
want_rows, want_failed, pattern = int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
failed = [r for r in rows if r["status"] == "failed"]
assert len(rows) == want_rows, f"{len(rows)} samples recorded, expected {want_rows}"
assert all(r["status"] in ("done", "failed") for r in rows), rows
assert len(failed) == want_failed, f"{len(failed)} failed, expected {want_failed}: {failed}"
for r in failed:
    assert re.search(pattern, r["reason"]), r["reason"]
PY
}

# --- file names that lead out of the dataroot -------------------------------------------------
cp "world/samples/CAM_FRONT/$(ls world/samples/CAM_FRONT | head -1)" outside.jpg  # a valid JPEG outside
for spec in "up:../outside.jpg:path escapes the dataroot" "etc:../../../../etc/passwd:path escapes the dataroot" \
            "absolute:/etc/passwd:absolute path" "dotdot:samples/../samples/x.jpg:path has a '..' component"; do
  IFS=: read -r name filename reason <<<"$spec"
  mutate "w_$name" "rows = table('sample_data'); first_camera_row(rows)['filename'] = '$filename'; save('sample_data', rows)"
  check "$name: run exits 3" exit_code 3 "$name.txt" decode "w_$name" "r_$name"
  check "$name: the manifest records the refused sample" manifest "r_$name" 1 "decode.*filename '$filename': $reason"
  check "$name: tbp check flags it" exit_code 1 "check_$name.txt" "$tbp" check --dataroot "w_$name" "${version[@]}"
  check "$name: tbp check names the field" contains "check_$name.txt" "sample_data .* filename: .*$reason"
done
check "escape: eval exits 3" exit_code 3 eval_up.txt "$tbp" eval --graph "$root/configs/tbp_former_tiny.pbtxt" \
  --dataroot w_up "${version[@]}" --split train --checkpoint "$root/models/tiny_tbp_former.pt" --out e_up
check "escape: eval records it" manifest e_up 1 "filename '../outside.jpg': path escapes the dataroot"
check "escape: eval still writes its metrics" test -s e_up/metrics.json
# Links inside the dataroot are followed: samples/ on another disk is a common layout.
rm -rf w_link && cp -r world w_link && mv w_link/samples samples_elsewhere && ln -s "$scratch/samples_elsewhere" w_link/samples
check "symlinked samples/: run exits 0" exit_code 0 link.txt decode w_link r_link
check "symlinked samples/: every sample done" manifest r_link 0 "."

# --- tables and splits ---------------------------------------------------------------------------
table_case() {  # table_case NAME PYTHON-OR-SHELL-MUTATION PATTERN: tbp check exits 1 naming PATTERN
  check "$1: tbp check exits 1" exit_code 1 "t_$1.txt" "$tbp" check --dataroot "t_$1" "${version[@]}"
  check "$1: tbp check names it" contains "t_$1.txt" "$2"
}
mutate t_duplicate "rows = table('sample_data'); rows[1]['token'] = rows[0]['token']; save('sample_data', rows)"
table_case duplicate "sample_data [0-9a-f]* token: duplicate token (rows 0 and 1)"
check "duplicate token: run refuses the root" exit_code 1 t_duplicate_run.txt decode t_duplicate r_duplicate
check "duplicate token: run names it" contains t_duplicate_run.txt "duplicate token"
mutate t_backwards "rows = table('sample'); next(r for r in rows if r['prev'])['timestamp'] = 0; save('sample', rows)"
table_case backwards "sample [0-9a-f]* timestamp: 0 does not increase along the chain"
mutate t_not_json "open(os.path.join(root, 'v1.0-mini', 'scene.json'), 'w').write('[{\"token\": ')"
table_case not_json "scene: .*scene.json:1:[0-9]*: syntax error"
mutate t_missing "os.remove(os.path.join(root, 'v1.0-mini', 'ego_pose.json'))"
table_case missing "ego_pose: missing table file .*ego_pose.json"
mutate t_splits "open(os.path.join(root, 'v1.0-mini', 'splits.json'), 'w').write('{\"train\": [\"scene-0061\"')"
table_case splits "splits.json: .*splits.json:1:[0-9]*: syntax error"
mutate t_split_scene "import json as j; p = os.path.join(root, 'v1.0-mini', 'splits.json'); d = j.load(open(p)); d['train'].append('scene-9999'); j.dump(d, open(p, 'w'))"
table_case split_scene "splits.json train: scene 'scene-9999' is not in the scene table"
mutate t_nan "rows = table('ego_pose'); rows[0]['translation'][0] = None; save('ego_pose', rows)"
table_case nan "ego_pose [0-9a-f]* translation: not finite (NaN, null or infinite)"
mutate t_quaternion "rows = table('ego_pose'); rows[1]['rotation'] = [0, 0, 0, 0]; save('ego_pose', rows)"
table_case quaternion "ego_pose [0-9a-f]* rotation: quaternion has zero norm"
mutate t_size "rows = table('sample_annotation'); rows[0]['size'][0] = -1; save('sample_annotation', rows)"
table_case size "sample_annotation [0-9a-f]* size: width, length, height must be finite and positive"
mutate t_empty_name "rows = table('sample_data'); first_camera_row(rows)['filename'] = ''; save('sample_data', rows)"
table_case empty_name "sample_data [0-9a-f]* filename: empty filename"
# retoken NAME NEW: the world with the third sample of the first train scene renamed NEW in every table.
retoken() {
  mutate "$1" "train = json.load(open(os.path.join(root, 'v1.0-mini', 'splits.json')))['train'][0]
scene = next(s['token'] for s in table('scene') if s['name'] == train)
old = [s['token'] for s in table('sample') if s['scene_token'] == scene][2]
for f in os.listdir(os.path.join(root, 'v1.0-mini')):
    p = os.path.join(root, 'v1.0-mini', f)
    text = open(p, encoding='utf-8').read()
    open(p, 'w', encoding='utf-8').write(text.replace(old, sys.argv[3]))" "$2"
}
retoken t_long "$(printf 'a%.0s' {1..300})"
table_case long "sample #[0-9]* token: token of 300 bytes ('aaaaaaaaaaaaaaaa...'): tokens name output folders"
check "a 300-byte token: labels refuses the root" exit_code 2 t_long_labels.txt "$tbp" labels --dataroot t_long \
  "${version[@]}" --split train --out l_long
check "a 300-byte token: labels names it" contains t_long_labels.txt "token of 300 bytes"
retoken t_slash "../../escaped"
table_case slash "sample #[0-9]* token: token '../../escaped' cannot name a folder: it contains '/'"
check "a token with '/': labels refuses the root" exit_code 2 t_slash_labels.txt "$tbp" labels --dataroot t_slash \
  "${version[@]}" --split train --out l_slash/x
check "a token with '/': nothing written outside --out" test ! -e escaped
retoken t_unicode "échantillon-日本-🚗"
check "a Unicode token: tbp check is clean" exit_code 0 t_unicode.txt "$tbp" check --dataroot t_unicode "${version[@]}"
check "a Unicode token: labels exits 0" exit_code 0 t_unicode_labels.txt "$tbp" labels --dataroot t_unicode \
  "${version[@]}" --split train --out l_unicode
check "a Unicode token: its folder is named by it" test -s "l_unicode/échantillon-日本-🚗/segmentation.npy"
rm -rf t_loop && cp -r world t_loop && ln -s . t_loop/samples/loop
check "a symlink loop in the dataroot: tbp check finishes clean" exit_code 0 t_loop.txt timeout 60 "$tbp" check \
  --dataroot t_loop "${version[@]}"

# --- damaged images -------------------------------------------------------------------------
image_of() { "$py" -c "import json; print(next(r['filename'] for r in json.load(open('$1/v1.0-mini/sample_data.json')) if r['filename'].startswith('samples/CAM_')))"; }
for spec in "empty:is empty \\(0 bytes\\)" "truncated:is truncated" "noise:cannot be decoded" "directory:does not exist"; do
  IFS=: read -r name reason <<<"$spec"
  rm -rf "i_$name" && cp -r world "i_$name"
  img="i_$name/$(image_of "i_$name")"
  case $name in
    empty) : >"$img" ;;
    truncated) head -c 600 "world/$(image_of world)" >"$img" ;;
    noise) head -c 3000 /dev/urandom >"$img" ;;
    directory) rm "$img" && mkdir "$img" ;;
  esac
  check "$name image: run exits 3" exit_code 3 "img_$name.txt" decode "i_$name" "ri_$name"
  check "$name image: named with its path" manifest "ri_$name" 1 "camera image .*$(basename "$img") $reason"
done

check "tbp check alone does not decode images" exit_code 0 img_check.txt "$tbp" check --dataroot i_noise "${version[@]}"
check "tbp check --images: exit 1" exit_code 1 img_check_all.txt "$tbp" check --dataroot i_truncated "${version[@]}" --images
check "tbp check --images: the truncated image named" contains img_check_all.txt \
  "sample_data [0-9a-f]* filename: camera image .* is truncated"
check "tbp check --images: the noise named" exit_code 1 img_check_noise.txt "$tbp" check --dataroot i_noise \
  "${version[@]}" --images --threads 2
check "tbp check --images: cannot be decoded" contains img_check_noise.txt "filename: camera image .* cannot be decoded"

# --- calibration ------------------------------------------------------------------------------
for spec in "bottom:r['camera_intrinsic'][2] = [0, 0, 0]:bottom row must be (0, 0, 1)" \
            "huge:r['camera_intrinsic'][0][0] = 1e300; r['camera_intrinsic'][1][1] = 1e300:focal lengths must be in" \
            "negative:r['camera_intrinsic'][1][1] = -5:focal lengths must be in"; do
  IFS=: read -r name change reason <<<"$spec"
  mutate "k_$name" "rows = table('calibrated_sensor')
r = next(r for r in rows if r['camera_intrinsic'])
$change
save('calibrated_sensor', rows)"
  check "intrinsic $name: tbp check exits 1" exit_code 1 "k_$name.txt" "$tbp" check --dataroot "k_$name" "${version[@]}"
  check "intrinsic $name: tbp check names it" contains "k_$name.txt" "calibrated_sensor [0-9a-f]* camera_intrinsic: $reason"
  check "intrinsic $name: run refuses the root" exit_code 1 "kr_$name.txt" decode "k_$name" "rk_$name"
  check "intrinsic $name: run names the row" contains "kr_$name.txt" "camera_intrinsic: $reason"
done

# --- checkpoints ------------------------------------------------------------------------------
mkdir -p a_directory
eval_with() { "$tbp" eval --graph "$root/configs/tbp_former_tiny.pbtxt" --dataroot world "${version[@]}" --split train "$@"; }
check "checkpoint is a directory: exit 1" exit_code 1 ck_dir.txt eval_with --checkpoint a_directory --out e_ck1
check "checkpoint is a directory: named" contains ck_dir.txt "'a_directory' is a directory, not a state_dict file"
head -c 4000 /dev/urandom >noise.pt
check "checkpoint of noise: exit 1" exit_code 1 ck_noise.txt eval_with --checkpoint noise.pt --out e_ck2
check "checkpoint of noise: named" contains ck_noise.txt "noise.pt.*not a zip-format torch.save file"

# --- options and command lines ------------------------------------------------------------------
for value in 0 -1; do
  check "max_in_flight=$value: exit 2" exit_code 2 "mif$value.txt" decode world "r_mif$value" --set "executor.max_in_flight=$value"
  check "max_in_flight=$value: named" contains "mif$value.txt" "executor.max_in_flight must be at least 1, got $value"
done
check "num_threads=-3: exit 2" exit_code 2 threads.txt decode world r_threads --set executor.num_threads=-3
check "num_threads=-3: named" contains threads.txt "executor.num_threads must be >= 0"
check "an unknown --set field: exit 2" exit_code 2 set.txt decode world r_set --set decode.widht=3
check "an unknown --set field: named" contains set.txt "node 'decode': tbp.ImageDecodeOptions has no field 'widht'"
sed 's/"ImageDecodeNode"/"ImageDecdeNode"/' "$root/configs/dataset_decode.pbtxt" >bad_type.pbtxt
check "an unknown node type: exit 2" exit_code 2 type.txt "$tbp" run --graph bad_type.pbtxt --dataroot world \
  "${version[@]}" --split train --out r_type
check "an unknown node type: named" contains type.txt "node 'decode': unknown node type 'ImageDecdeNode'"
printf 'plugin { path: "libtbp_nothing_here.so" }\n' >plugin.pbtxt
check "a missing plugin: exit 2" exit_code 2 plugin.txt decode world r_plugin --overlay plugin.pbtxt
check "a missing plugin: named" contains plugin.txt "plugin.pbtxt: plugin library 'libtbp_nothing_here.so' not found"
: >a_file
check "--out is a file: exit 2" exit_code 2 out_file.txt decode world a_file
check "--out is a file: named" contains out_file.txt "cannot create output folder a_file"
check "another model's checkpoint: exit 1" exit_code 1 ck_other.txt eval_with \
  --checkpoint "$root/models/tiny_warp_conv3d.pt" --out e_ck3
check "another model's checkpoint: the part named" contains ck_other.txt "part 'encoder': state_dict does not match"
check "intra_op_threads=-2: exit 2" exit_code 2 intra.txt decode world r_intra --set executor.intra_op_threads=-2
check "intra_op_threads=-2: named" contains intra.txt "executor.intra_op_threads must be >= 0"
# Options of two nodes that must agree: refused when the graph is built, naming both nodes.
tiny_run() { "$tbp" run --graph "$root/configs/tbp_former_tiny.pbtxt" --dataroot world "${version[@]}" --split train "$@"; }
for spec in "image size|decode.height=144|'decode' (ImageDecodeNode) and 'posesync' (PoseSyncNode) disagree: the decoder writes 144 x 256 images" \
            "grid|posesync.grid.resolution=0.5|'posesync' (PoseSyncNode) and 'temporal' (TemporalModelNode) disagree: encoder grid" \
            "frames|buffer.frames=2|'buffer' (TemporalBufferNode) and 'temporal' (TemporalModelNode) disagree: frames 2, past_frames 3" \
            "channels|heads.in_channels=16|'temporal' (TemporalModelNode) and 'heads' (HeadsNode) disagree: state_channels 32, in_channels 16"; do
  IFS='|' read -r name set pattern <<<"$spec"
  check "disagreeing $name: exit 2" exit_code 2 "agree_${name// /_}.txt" tiny_run --set "$set" --out "r_agree_${name// /_}"
  check "disagreeing $name: both nodes named" contains "agree_${name// /_}.txt" "$pattern"
  check "disagreeing $name: no sample started" test ! -e "r_agree_${name// /_}/manifest.jsonl"
done
check "an unknown split: exit 1" exit_code 1 split.txt "$tbp" run --graph "$root/configs/dataset_decode.pbtxt" \
  --dataroot world "${version[@]}" --split nope --out r_split
check "an unknown split: named with the known ones" contains split.txt "unknown split 'nope'; known splits: "
check "an unknown option: exit 2" exit_code 2 option.txt "$tbp" run --bogus
# A scene of one sample: it runs, and is not scored for want of a window, with that reason.
"$tbp" generate --out one --scenes 1 --samples-per-scene 1 --image-size 64x36 >one_gen.txt 2>&1
check "a one-sample scene: eval exits 0" exit_code 0 one.txt "$tbp" eval --graph "$root/configs/tbp_former_tiny.pbtxt" \
  --dataroot one "${version[@]}" --split train --checkpoint "$root/models/tiny_tbp_former.pt" --out e_one
check "a one-sample scene: not scored, with the reason" "$py" -c "
import json; m = json.load(open('e_one/metrics.json'))
assert m['num_samples'] == 0 and len(m['not_scored']) == 1, m['not_scored']
assert 'no full window' in m['not_scored'][0]['reason'], m['not_scored']
assert [json.loads(l)['status'] for l in open('e_one/manifest.jsonl')] == ['done']"
labels() { "$tbp" labels --dataroot world "${version[@]}" --split train --out "l_$1" "${@:2}"; }
check "labels --range 50000: exit 2" exit_code 2 range.txt labels range --range 50000 --resolution 0.5
check "labels --range 50000: named" contains range.txt "200000 cells; at most 4096"
check "labels --resolution 0: exit 2" exit_code 2 res.txt labels res --range 50 --resolution 0
check "labels --resolution 0: named" contains res.txt "--resolution 0"
check "labels --warp bogus: exit 2" exit_code 2 warp.txt labels warp --warp bogus
check "labels --warp bogus: named" contains warp.txt "--warp must be fiery or rigid, got 'bogus'"

finish
