#!/usr/bin/env bash
# Memory benchmark for image bombs: replays 3 frames of the rm scene, then the same 3 frames with a
# 420 KB PNG that declares 12000x12000 pixels (a valid, whole image of zeros) after each, and
# reports both peak resident sizes. The bombs must be refused as too_large (counted) and the peak
# must stay within 32 MB of the bomb-free replay (before the input limits, one such PNG took replay
# to 927 MB).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
cargo build --release -p smoke_seg_node
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/ok" "$tmp/bombs" out/bench
python3 - "$tmp" ../shared/data/figlib/20180728_FIRE_rm-w-mobo-c <<'PY'
import glob, shutil, struct, sys, zlib
tmp, scene = sys.argv[1], sys.argv[2]
def chunk(kind, body):
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
w = h = 12000
z = zlib.compressobj(9)
row = b"\0" * (w * 3 + 1)
idat = b"".join(z.compress(row) for _ in range(h)) + z.flush()
png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")
for i, f in enumerate(sorted(glob.glob(scene + "/*.jpg"))[:3]):
    shutil.copy(f, f"{tmp}/ok/{i:02d}_a.jpg")
    shutil.copy(f, f"{tmp}/bombs/{i:02d}_a.jpg")
    open(f"{tmp}/bombs/{i:02d}_b.png", "wb").write(png)
print(f"bomb: {len(png)} bytes declaring {w}x{h}")
PY
peak() { /usr/bin/time -f %M "$@" 2>&1 >/dev/null | tail -n 1; }
for set in ok bombs; do
  ./target/release/smoke_seg bag from-images "$tmp/$set" --out "$tmp/${set}_bag" --compressed --fps 1 >/dev/null
done
ok=$(peak ./target/release/smoke_seg replay "$tmp/ok_bag" --out "$tmp/ok_out" --quiet)
bombs=$(peak ./target/release/smoke_seg replay "$tmp/bombs_bag" --out "$tmp/bombs_out" --quiet)
refused=$(./target/release/smoke_seg replay "$tmp/bombs_bag" --out "$tmp/bombs_out2" 2>/dev/null | grep -o 'too_large): [0-9]*' | grep -o '[0-9]*$' || true)
{
  echo "peak RSS, 3 frames:            $ok KB"
  echo "peak RSS, 3 frames + 3 bombs:  $bombs KB (bombs refused: ${refused:-none})"
  echo "difference:                    $((bombs - ok)) KB (bound: 32768 KB)"
} | tee out/bench/bombs.txt
[ "$((bombs - ok))" -le 32768 ] && [ -n "$refused" ]
