#!/usr/bin/env bash
# Renders an SVG to PNG with Debian's headless Chromium and checks that the PNG is not blank,
# the way a person's browser would show the picture.
#
#   scripts/render_svg_chromium.sh IN.svg [OUT.png]
#
# Installs the `chromium` package when it is missing (needs root and the Debian archive).
# The window is the SVG's own width × height. Exit status: 0 rendered and non-blank,
# 1 blank or failed, 2 usage.
set -euo pipefail

if [[ $# -lt 1 || $# -gt 2 ]]; then
  echo "usage: $0 IN.svg [OUT.png]" >&2
  exit 2
fi
svg=$(realpath "$1")
out=${2:-${1%.svg}.png}
out=$(realpath -m "$out")

if ! command -v chromium >/dev/null 2>&1; then
  if [[ $(id -u) -ne 0 ]]; then
    echo "chromium is not installed and this is not root: apt-get install chromium" >&2
    exit 1
  fi
  echo "installing Debian's chromium ..." >&2
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi

# The window size: the width and height attributes of the root <svg> element.
read -r width height < <(python3 - "$svg" <<'PY'
import sys, xml.etree.ElementTree as ET
root = ET.parse(sys.argv[1]).getroot()
def px(v):
    return int(float(v.rstrip("px")))
print(px(root.get("width", "800")), px(root.get("height", "600")))
PY
)

profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
rm -f "$out"
chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync \
  --hide-scrollbars --user-data-dir="$profile" --window-size="$width,$height" \
  --screenshot="$out" "file://$svg" >/dev/null 2>&1 || true

if [[ ! -s "$out" ]]; then
  echo "chromium wrote no screenshot for $svg" >&2
  exit 1
fi

# Non-blank: the PNG decodes, has the SVG's size, and a real share of its pixels are not the
# background colour. Standard library only (zlib + struct).
python3 - "$out" "$width" "$height" <<'PY'
import struct, sys, zlib

path, want_w, want_h = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
data = open(path, "rb").read()
if data[:8] != b"\x89PNG\r\n\x1a\n":
    sys.exit(f"{path}: not a PNG")
pos, idat, ihdr = 8, b"", None
while pos < len(data):
    (n,) = struct.unpack(">I", data[pos:pos + 4])
    kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
    if kind == b"IHDR":
        ihdr = struct.unpack(">IIBBBBB", body)
    elif kind == b"IDAT":
        idat += body
    pos += 12 + n
w, h, depth, colour = ihdr[0], ihdr[1], ihdr[2], ihdr[3]
if (w, h) != (want_w, want_h):
    sys.exit(f"{path}: {w}x{h}, expected {want_w}x{want_h}")
if depth != 8 or colour not in (2, 6):
    sys.exit(f"{path}: unexpected PNG format depth={depth} colour={colour}")
bpp = 3 if colour == 2 else 4
raw = zlib.decompress(idat)
stride = w * bpp
rows, prev, k = [], bytearray(stride), 0
for _ in range(h):
    f, line = raw[k], bytearray(raw[k + 1:k + 1 + stride])
    k += 1 + stride
    for i in range(stride):
        a = line[i - bpp] if i >= bpp else 0
        b, c = prev[i], prev[i - bpp] if i >= bpp else 0
        if f == 1: line[i] = (line[i] + a) & 255
        elif f == 2: line[i] = (line[i] + b) & 255
        elif f == 3: line[i] = (line[i] + ((a + b) >> 1)) & 255
        elif f == 4:
            p = a + b - c
            pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
    rows.append(bytes(line))
    prev = line
background = rows[0][:3]
ink = sum(1 for r in rows for x in range(0, stride, bpp) if r[x:x + 3] != background)
share = ink / (w * h)
print(f"{path}: {w}x{h}, {100 * share:.1f}% of pixels drawn")
if share < 0.01:
    sys.exit(f"{path}: blank (under 1% of pixels differ from the background)")
PY
