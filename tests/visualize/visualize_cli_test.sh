#!/usr/bin/env bash
# `tbp visualize` end to end: generate a world -> `tbp labels` (the ground truth) ->
# predictions fabricated from the labels -> pictures and a video, checked from the files.
# Usage: visualize_cli_test.sh <tbp binary> <scratch dir>
set -uo pipefail
tbp=$1 scratch=$2
rm -rf "$scratch" && mkdir -p "$scratch"
source "$(dirname "${BASH_SOURCE[0]}")/../lib/checks.sh"  # check, contains, exit_code
py=/usr/bin/python3


# One scene of 10 key frames: samples 2..5 have the full 3 + 4 window, so 4 are labelled.
world=$scratch/world
check "generate" exit_code 0 "$scratch/gen.txt" "$tbp" generate --out "$world" --scenes 1 --samples-per-scene 10 \
  --image-size 256x128 --seed 3
check "labels" exit_code 0 "$scratch/labels.txt" "$tbp" labels --dataroot "$world" --version v1.0-mini --split train \
  --out "$scratch/gt" --range 25 --resolution 0.5
mapfile -t tokens < <(grep '"status":"done"' "$scratch/gt/manifest.jsonl" | sed 's/.*"sample_token":"\([0-9a-f]*\)".*/\1/')
check "four labelled samples" test "${#tokens[@]}" -eq 4

# Predictions = the labels' instance ids and flow. The last sample has only raw model
# outputs (no instance.npy); the first has no ground truth in gt_partial.
for t in "${tokens[@]}"; do
  mkdir -p "$scratch/pred/$t"
  cp "$scratch/gt/$t/instance.npy" "$scratch/gt/$t/flow.npy" "$scratch/pred/$t/"
done
first=${tokens[0]} raw=${tokens[3]}
rm "$scratch/pred/$raw/instance.npy"
cp "$scratch/gt/$raw/segmentation.npy" "$scratch/pred/$raw/"
cp -r "$scratch/gt" "$scratch/gt_partial"
rm -r "${scratch:?}/gt_partial/$first"

vis=$scratch/vis
check "visualize" exit_code 0 "$scratch/vis.txt" "$tbp" visualize --dataroot "$world" --version v1.0-mini --split train \
  --pred "$scratch/pred" --gt "$scratch/gt_partial" --out "$vis" --video --flow-arrows
check "visualize counts pictures" contains "$scratch/vis.txt" "3 pictures written"
check "visualize names the raw-output sample" contains "$scratch/vis.txt" "skipped $raw: only raw model outputs"
check "visualize counts samples without GT" contains "$scratch/vis.txt" "1 drawn without ground truth"
check "no picture for the raw sample" test ! -e "$vis/$raw.png"
# 100 x 100 cells -> 4 pixels per cell, 400 x 400 panels; H = 22 + 400 = 422, tiles 211
# high and 422 wide (256x128 images): (3 * 422 + 2 * 400) x (28 + 422) = 2066 x 450.
for t in "${tokens[@]:0:3}"; do
  check "picture $t" test -s "$vis/$t.png"
  check "picture $t size" $py -c "
import struct, sys
b = open('$vis/$t.png', 'rb').read(24)
assert b[:8] == b'\x89PNG\r\n\x1a\n', 'not a PNG'
w, h = struct.unpack('>II', b[16:24])
assert (w, h) == (2066, 450), (w, h)"
done
video=$(ls "$vis"/*.mp4 "$vis"/*.avi 2>/dev/null | head -1)
check "a video per scene" test -n "$video" -a -s "$video"
check "video reported" contains "$scratch/vis.txt" "video .*: 3 frames (avc1)"
check "the video is H.264 (an avc1 sample entry), what browsers play" grep -q avc1 "$video"
check "index.html lists every picture and the video" $py -c "
import sys
html = open('$vis/index.html').read()
for t in '${tokens[*]:0:3}'.split():
    assert 'src=\"%s.png\"' % t in html, t
assert '<video' in html and 'src=\"$(basename "$video")\"' in html
"
# Opened in a real browser (headless Chromium): the page renders the pictures, not a blank page.
# (Chromium's complaints about the missing D-Bus go to a file of their own.)
check "headless Chromium renders index.html" exit_code 0 "$scratch/chromium.txt" chromium --headless --no-sandbox \
  --disable-gpu --hide-scrollbars --virtual-time-budget=5000 --window-size=1200,900 \
  --screenshot="$scratch/index_screenshot.png" "file://$vis/index.html"
check "the screenshot is not blank" $py -c "
import torch, torchvision
img = torchvision.io.read_image('$scratch/index_screenshot.png').float()
assert img.shape[1:] == (900, 1200), img.shape
# A picture's panels: many pixels far from the white page, and more than a few colours.
dark = (img.mean(0) < 200).float().mean().item()
assert dark > 0.05, dark
assert len(torch.unique(img.reshape(img.shape[0], -1), dim=1).T) > 50
"

# One small picture (1 pixel per cell) with the full GT, decoded here: the prediction copies
# the GT's ids, flow and (by fallback) map, so both panels are identical; the ego faces up.
check "visualize --max-samples 1" exit_code 0 "$scratch/vis1.txt" "$tbp" visualize --dataroot "$world" --version v1.0-mini \
  --split train --pred "$scratch/pred" --gt "$scratch/gt" --out "$scratch/vis1" --max-samples 1 --cell-pixels 1
check "one picture" test "$(ls "$scratch/vis1" | grep -c '\.png$')" -eq 1
check "panels decoded" $py -c "
import struct, zlib, numpy as np
data = open('$scratch/vis1/$first.png', 'rb').read()
pos, idat = 8, b''
while pos < len(data):
    n, kind = struct.unpack('>I4s', data[pos:pos + 8])
    body = data[pos + 8:pos + 8 + n]
    if kind == b'IHDR':
        w, h, depth, colour = struct.unpack('>IIBB', body[:10])
    if kind == b'IDAT':
        idat += body
    pos += 12 + n
assert depth == 8 and colour == 2, (depth, colour)
raw = zlib.decompress(idat)
stride, bpp = w * 3, 3
img = np.zeros((h, stride), np.int32)
prev = np.zeros(stride, np.int32)
for y in range(h):
    f = raw[y * (stride + 1)]
    line = np.frombuffer(raw, np.uint8, stride, y * (stride + 1) + 1).astype(np.int32)
    out = np.zeros(stride, np.int32)
    if f == 0: out = line
    elif f == 2: out = (line + prev) & 255
    else:
        for x in range(stride):
            a = out[x - bpp] if x >= bpp else 0
            b = prev[x]; c = prev[x - bpp] if x >= bpp else 0
            if f == 1: p = a
            elif f == 3: p = (a + b) // 2
            else:
                pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            out[x] = (line[x] + p) & 255
    img[y] = out
    prev = out
img = img.reshape(h, w, 3)
# 100 x 100 panels, H = 122, tiles 61 x 122: (366 + 200) x 150; panels from x = 366 and 466, y = 50.
assert (w, h) == (566, 150), (w, h)
gt, pred = img[50:150, 366:466], img[50:150, 466:566]
assert (gt == pred).all(), 'prediction panel differs from the GT panel'
assert (gt != 255).any(axis=2).sum() > 100, 'empty panel'
# Ego at 2 px/m: front rows 46-47, body rows 48-53, columns 48-51 (RGB in the file).
assert tuple(gt[47, 50]) == (220, 40, 40), gt[47, 50]
assert tuple(gt[50, 50]) == (50, 50, 50), gt[50, 50]
"

mkdir -p "$scratch/empty"
check "nothing to draw: exit 1" exit_code 1 "$scratch/none.txt" "$tbp" visualize --dataroot "$world" --version v1.0-mini \
  --split train --pred "$scratch/empty" --out "$scratch/vis_none"
check "nothing to draw: message" contains "$scratch/none.txt" "nothing written"
check "bad --max-samples: exit 2" exit_code 2 "$scratch/bad.txt" "$tbp" visualize --dataroot "$world" --version v1.0-mini \
  --split train --pred "$scratch/pred" --out "$scratch/vis_bad" --max-samples -1
check "missing --pred folder: exit 2" exit_code 2 "$scratch/nopred.txt" "$tbp" visualize --dataroot "$world" \
  --version v1.0-mini --split train --pred "$scratch/nope" --out "$scratch/vis_bad"
check "unknown split: exit 2" exit_code 2 "$scratch/nosplit.txt" "$tbp" visualize --dataroot "$world" \
  --version v1.0-mini --split nope --pred "$scratch/pred" --out "$scratch/vis_bad"

echo "$passed passed, $failures failed"
[ "$failures" -eq 0 ]
