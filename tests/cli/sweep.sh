#!/usr/bin/env bash
# Replays the bad-input sweep of issue #23 against a built `vdbscan`: builds the issue's
# fixtures, runs every case under /usr/bin/time -v with a timeout, and checks per case the exit
# status, the peak memory (< 1 GB), that it did not hang, and that stderr is short (one line
# for a refusal). Not part of ctest (it takes minutes); run it by hand or in CI:
#
#   bash tests/cli/sweep.sh build/vdbscan [WORKDIR]        # VDBSCAN_DATA=../shared/data for the real-data cases
#
# Prints one line per case and a summary; exit status 0 when every case passed.
set -u
VDBSCAN=$(realpath "${1:?usage: sweep.sh PATH/TO/vdbscan [WORKDIR]}")
WORK=${2:-$(mktemp -d /tmp/vdbscan-sweep.XXXXXX)}
TIMEOUT=${SWEEP_TIMEOUT:-120}     # a generous bound: every case ends in seconds
MAX_KB=$((1024 * 1024))           # 1 GB
mkdir -p "$WORK" && cd "$WORK" || exit 1
pass=0
fail=0

# case EXPECTED-STATUSES NAME -- COMMAND...   (EXPECTED like "2" or "0|2")
case_() {
  local expect=$1 name=$2
  shift 3
  local err=$WORK/log/$name.err tv=$WORK/log/$name.time
  mkdir -p "$WORK/log"
  timeout -s KILL "$TIMEOUT" /usr/bin/time -v -o "$tv" "$VDBSCAN" "$@" </dev/null >"$WORK/log/$name.out" 2>"$err"
  local status=$?
  local kb
  kb=$(awk -F: '/Maximum resident set size/ {gsub(/ /, "", $2); print $2}' "$tv" 2>/dev/null)
  kb=${kb:-0}
  local lines
  # CLI11's usage errors add "Run with --help for more information." after the reason.
  lines=$(grep -vc '^Run with --help for more information.$' "$err")
  local verdict=ok why=""
  if [ "$status" -eq 137 ] && [ ! -s "$tv" ]; then
    verdict=FAIL why="timed out after ${TIMEOUT}s"
  elif ! [[ "|$expect|" == *"|$status|"* ]]; then
    verdict=FAIL why="exit $status, expected $expect"
  elif [ "$kb" -ge "$MAX_KB" ]; then
    verdict=FAIL why="peak memory ${kb} kB"
  elif [ "$status" -eq 2 ] && [ "$lines" -ne 1 ]; then
    verdict=FAIL why="$lines lines on stderr"
  fi
  if [ "$verdict" = ok ]; then pass=$((pass + 1)); else fail=$((fail + 1)); fi
  printf '%-4s %-28s exit %3s  %7d kB  %s\n' "$verdict" "$name" "$status" "$kb" "$why"
  if [ "$verdict" != ok ]; then head -c 300 "$err" | sed 's/^/       /'; fi
}

# expect_absent NAME PATH...: the outputs a failed case must not have left
expect_absent() {
  local name=$1
  shift
  for p in "$@"; do
    if [ -e "$p" ]; then
      fail=$((fail + 1))
      echo "FAIL $name: $p exists"
    fi
  done
}

# ---- Fixtures (the issue's) -------------------------------------------------------------
echo "fixtures in $WORK"
mkdir -p in/ct o big
[ -d in/ds_ok ] || "$VDBSCAN" simulate turntable --scene sphere --views 8 --width 160 --height 120 \
  --focal 200 --out in/ds_ok --quiet || exit 1
[ -f o/ok_recon/workspace.vdb ] || "$VDBSCAN" reconstruct in/ds_ok --resolution 64 --out o/ok_recon --quiet || exit 1
[ -f in/ok_hull.ply ] || "$VDBSCAN" mesh o/ok_recon/workspace.vdb --grid solid --out in/ok_hull.ply --quiet || exit 1
python3 - <<'EOF'
import math
n = 32
data = bytearray(n * n * n)
for k in range(n):
    for j in range(n):
        for i in range(n):
            r = math.sqrt((i - 15.5) ** 2 + (j - 15.5) ** 2 + (k - 15.5) ** 2)
            data[(k * n + j) * n + i] = 200 if r <= 10 else 10
open("in/ct/ok32.raw", "wb").write(data)
ws = open("o/ok_recon/workspace.vdb", "rb").read()
open("t.vdb", "wb").write(ws[: len(ws) // 2])
flipped = bytearray(ws)
for i in range(200, len(flipped), 97):
    flipped[i] ^= 0xFF
open("flipped.vdb", "wb").write(bytes(flipped))
open("text.obj", "w").write("this is a text file, not a mesh\n")
EOF
rm -f f.ply && mkfifo f.ply
mkdir -p o/isdir.ply
cp -r in/ds_ok in/ds_inf
python3 - <<'EOF'
import json, re
p = "in/ds_inf/cameras.json"
t = open(p).read()
t = re.sub(r'"fx"\s*:\s*[-0-9.eE+]+', '"fx": 1e999', t, count=1)
open(p, "w").write(t)
EOF
if [ -n "${VDBSCAN_DATA:-}" ] && [ -d "$VDBSCAN_DATA/ct/CThead" ] && [ ! -f big/head8.raw ]; then
  for r in 1 2 3 4 5 6 7 8; do for i in $(seq 1 113); do cat "$VDBSCAN_DATA/ct/CThead/CThead.$i"; done; done >big/head8.raw
fi

# ---- The table's rows -------------------------------------------------------------------
CT32=(in/ct/ok32.raw --raw-dims 32,32,32 --raw-type uint8 --spacing 1,1,1 --background 5)
case_ 2 r01-info-truncated -- info t.vdb
case_ 2 r01-mesh-truncated -- mesh t.vdb --out o/r01.ply
case_ 2 r01-inspect-ct-truncated -- inspect --ct t.vdb sphere --out o/r01i
expect_absent r01 o/r01.ply o/r01i/report.json
case_ "0|2" r02-info-flipped -- info flipped.vdb
case_ "0|2" r03-gaussian-1e6 -- ct "${CT32[@]}" --gaussian 1e6 --threshold 100 --out o/r03.ply
case_ 2 r04-inspect-samples -- inspect in/ok_hull.ply sphere --samples 1e-9 --out o/r04
expect_absent r04 o/r04/report.json
case_ 2 r05-simulate-ct-tiny -- simulate ct --scene sphere --spacing 2e-5,2e-5,2e-5 --out o/y.nrrd
expect_absent r05 o/y.nrrd
case_ 2 r07-histogram-isdir -- ct "${CT32[@]}" --threshold 100 --histogram o/isdir.ply --out o/z05.ply
expect_absent r07 o/z05.ply
# The working box of ds_ok is 0.139 wide since the box search of #17, so 8192 voxels (edges of
# 1.7e-5) are legal there, and slow; a 0.1 box at 8192 gives 1.2e-5, below OpenVDB's minimum.
case_ 2 r10-hull-8192 -- hull in/ds_ok --resolution 8192 --box -0.05,-0.05,-0.05,0.05,0.05,0.05 --out o/r10.vdb
case_ 2 r10-voxel-1e-6 -- reconstruct in/ds_ok --voxel-size 1e-6 --out o/r10r
expect_absent r10 o/r10.vdb o/r10r/mesh.ply
case_ 2 r11-hull-fx-inf -- hull in/ds_inf --resolution 32 --out o/r11.vdb
case_ 2 r12-bench-filter -- bench --filter "(" --no-peers --out o/x04
expect_absent r12 o/x04
case_ 2 r13-info-fifo -- info f.ply
case_ 2 r13-mesh-fifo -- mesh f.ply --out o/r13.ply
case_ 2 r13-inspect-fifo -- inspect f.ply sphere --out o/r13i
case_ 2 r13-ct-fifo -- ct f.ply --raw-dims 4,4,4 --raw-type uint8 --spacing 1,1,1 --out o/r13c.ply
case_ 2 r13-out-fifo -- mesh o/ok_recon/workspace.vdb --grid solid --out f.ply

# ---- The smaller list -------------------------------------------------------------------
case_ 2 s-unknown-command -- no-such-command
case_ 2 s-no-command --
case_ 2 s-no-grid -- mesh o/ok_recon/workspace.vdb --grid x --out o/s1.ply
case_ 2 s-raw-dims-zero -- ct "${CT32[0]}" --raw-dims 0,0,0 --raw-type uint8 --spacing 1,1,1 --out o/s2.ply
case_ 2 s-threads-negative -- info in/ok_hull.ply --threads -1

# ---- Contract cases that held and must keep holding -------------------------------------
case_ 2 c-missing-input -- info /nonexistent/x.vdb
echo "this is not a vdb" >g.vdb
case_ 2 c-garbage-vdb -- info g.vdb
case_ 2 c-text-obj -- info text.obj
case_ 0 c-good-info -- info o/ok_recon/workspace.vdb
case_ 0 c-good-mesh -- mesh o/ok_recon/workspace.vdb --grid solid --out o/good.ply

# ---- Real data (VDBSCAN_DATA) -----------------------------------------------------------
if [ -f big/head8.raw ]; then
  case_ 0 big-ct-head8 -- ct big/head8.raw --raw-dims 256,256,904 --raw-type int16be --spacing 1,1,2 \
    --background 900 --threshold iso50 --out o/k.ply
fi

echo "sweep: $pass passed, $fail failed (work folder $WORK)"
[ "$fail" -eq 0 ]
