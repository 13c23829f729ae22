#!/usr/bin/env bash
# Playing 4D activity against niivue (the WebGL2 NIfTI viewer), same machine,
# same run, both on the X server's GL (Mesa llvmpipe under xvfb-run): niivue in
# headless Chromium (ANGLE over GL), and boldcast's GL player (offscreen) and CPU
# renderer.
#
#   bench/render_vs_niivue.sh BUILD_DIR [FRAMES]   (default 20 frames; after ./run demo)
#
# Two scenes, each a 360-degree orbit over FRAMES frames at 512x512 (niivue's
# peer page has a fixed 512x512 canvas): the demo's structural alone (Colin27,
# build/demo/sim/struct.nii.gz), and the same with the demo's activity
# (build/demo/activity.nii.gz, 64x64x24 x 126, the volume prep exports) stepping
# one time step per frame, as a player does during playback. niivue gets the
# NIfTI files; boldcast the .bcv that prep made of them (build/demo/run.bcv).
# Each side shows its own default look (niivue: gray, the overlay in `warm` over
# 2..6; boldcast: its default preset and thresholds). For ROUNDS rounds (env,
# default 2) it runs niivue, then ours, interleaved, and prints a markdown table
# of the medians over rounds with the ratios ours/niivue.
#
# niivue comes from npm (@niivue/niivue 0.69.0 and playwright-core, as in
# bench/peers/README.md), installed once into NIIVUE_DIR (env, default
# ~/.cache/boldcast-niivue; needs the network the first time). Needs node, npm,
# chromium and xvfb (apt-get install -y nodejs npm chromium xvfb).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
source "$here/script_common.sh"
bench_usage 23 "$@"
bench_build_dir "$1"
frames=${2:-20}
rounds=${ROUNDS:-2}
bench_positive frames rounds
peer=${NIIVUE_PEER:-"$here/peers/niivue"}
nvdir=${NIIVUE_DIR:-"${XDG_CACHE_HOME:-$HOME/.cache}/boldcast-niivue"}
demo="$build/demo"
player="$build/cmd/boldcast-player"
boldcast="$build/cmd/boldcast"

bench_need_demo "$demo" "$boldcast" "$player"
[[ -f "$peer/run.mjs" && -f "$peer/index.html" ]] || { echo "error: niivue peer not found: $peer (set NIIVUE_PEER)" >&2; exit 1; }
missing=()
command -v node > /dev/null 2>&1 || missing+=(nodejs)
command -v npm > /dev/null 2>&1 || missing+=(npm)
[[ -x /usr/bin/chromium ]] || missing+=(chromium)
command -v xvfb-run > /dev/null 2>&1 || missing+=(xvfb)
bench_missing "${missing[@]}"

# niivue's page and packages, once (into a temporary name, renamed when complete).
if [[ ! -f "$nvdir/niivue.umd.js" ]]; then
  echo "installing niivue 0.69.0 and playwright-core into $nvdir (npm)" >&2
  mkdir -p "$(dirname "$nvdir")"
  staging=$(mktemp -d "$nvdir.partial.XXXXXX")
  if ! (cd "$staging" && npm init -y > /dev/null && npm install --no-audit --no-fund @niivue/niivue@0.69.0 playwright-core > npm.log 2>&1); then
    echo "error: npm install of @niivue/niivue@0.69.0 playwright-core failed (network?); its log: $staging/npm.log" >&2
    exit 1
  fi
  cp "$staging/node_modules/@niivue/niivue/dist/niivue.umd.js" "$staging/"
  rm -rf "$nvdir"
  mv "$staging" "$nvdir"
fi

tmp=$(mktemp -d "${TMPDIR:-/tmp}/boldcast-render-niivue.XXXXXX")
server=""
cleanup() {
  [[ -n "$server" ]] && kill "$server" 2> /dev/null || true
  rm -rf "$tmp"
}
trap cleanup EXIT
# The page, the packages (linked) and the data, served on a free port.
cp "$peer/index.html" "$peer/run.mjs" "$tmp/"
ln -s "$nvdir/node_modules" "$tmp/node_modules"
cp "$nvdir/niivue.umd.js" "$tmp/"
cp "$demo/sim/struct.nii.gz" "$tmp/struct.nii.gz"
cp "$demo/activity.nii.gz" "$tmp/activity4d.nii.gz"
port=$(/usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
(cd "$tmp" && exec /usr/bin/python3 -m http.server "$port" --bind 127.0.0.1 > "$tmp/http.log" 2>&1) &
server=$!
sed -i "s|127.0.0.1:8765|127.0.0.1:$port|" "$tmp/run.mjs"
for _ in $(seq 50); do
  /usr/bin/python3 -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:$port/index.html')" 2> /dev/null && break
  sleep 0.1
done

# Prints the fps of one niivue run (its JSON's "fps").
niivue_fps() {
  local out
  if ! out=$(cd "$tmp" && NIIVUE_GL=llvmpipe xvfb-run -a node run.mjs "$@" --frames "$frames" 2> "$tmp/niivue.err"); then
    echo "error: niivue run failed ($*):" >&2
    cat "$tmp/niivue.err" >&2
    exit 1
  fi
  echo "$out" | /usr/bin/python3 -c 'import json, sys; d = json.loads(sys.stdin.read().strip().splitlines()[-1]); print(d["fps"])'
}
# Prints fps_median of one boldcast run: `gl` (the player, offscreen) or `cpu` (boldcast render).
ours_fps() {
  local backend=$1
  shift
  local stats="$tmp/stats.json" common=(--frames "$frames" --orbit 360 --size 512x512 --stats-json "$tmp/stats.json" "$@")
  if [[ $backend == gl ]]; then
    xvfb-run -a "$player" "$demo/run.bcv" --offscreen "${common[@]}" > "$tmp/ours.log" 2>&1 ||
      { echo "error: boldcast-player failed:" >&2; cat "$tmp/ours.log" >&2; exit 1; }
  else
    "$boldcast" render "$demo/run.bcv" -o "$tmp/frame_%04d.png" "${common[@]}" > "$tmp/ours.log" 2>&1 ||
      { echo "error: boldcast render failed:" >&2; cat "$tmp/ours.log" >&2; exit 1; }
  fi
  /usr/bin/python3 -c 'import json, sys; print(round(json.load(open(sys.argv[1]))["fps_median"], 2))' "$stats"
}

declare -A runs
for r in $(seq "$rounds"); do
  echo "  round $r/$rounds" >&2
  runs[nv_static]+=" $(niivue_fps struct.nii.gz)"
  runs[nv_play]+=" $(niivue_fps struct.nii.gz activity4d.nii.gz --animate --cal 2,6)"
  runs[gl_static]+=" $(ours_fps gl --mode structural)"
  runs[gl_play]+=" $(ours_fps gl --time-step 1)"
  runs[cpu_static]+=" $(ours_fps cpu --mode structural)"
  runs[cpu_play]+=" $(ours_fps cpu --time-step 1)"
  echo "    niivue:${runs[nv_static]##* } static, ${runs[nv_play]##* } playing; GL ${runs[gl_static]##* } / ${runs[gl_play]##* }; CPU ${runs[cpu_static]##* } / ${runs[cpu_play]##* }" >&2
done
median() { printf '%s\n' $1 | sort -g | awk '{a[NR] = $1} END {printf "%.3g\n", (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
ratio() { awk -v a="$1" -v b="$2" 'BEGIN {printf "%.1fx", a / b}'; }
row() {
  local nv gl cpu
  nv=$(median "${runs[nv_$2]}")
  gl=$(median "${runs[gl_$2]}")
  cpu=$(median "${runs[cpu_$2]}")
  echo "| $1 | $nv | $gl | $(ratio "$gl" "$nv") | $cpu | $(ratio "$cpu" "$nv") |"
}
echo "| scene | niivue fps | boldcast GL fps | GL / niivue | boldcast CPU fps | CPU / niivue |"
echo "|---|---:|---:|---:|---:|---:|"
row "Colin27 alone, orbit" static
row "Colin27 + 4D activity, one time step per frame" play
echo
echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //'); GL: Mesa llvmpipe under Xvfb (niivue through ANGLE)."
echo "niivue 0.69.0 in $(/usr/bin/chromium --version 2> /dev/null | head -1); 512x512, 360-degree orbit over $frames frames; medians over $rounds interleaved round(s)."
