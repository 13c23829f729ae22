#!/usr/bin/env bash
# The web player against the native renderers and niivue, in the same Chromium on the same
# machine, at 512x512 on the demo (after ./run demo and ./run web).
#
#   bench/render_web.sh BUILD_DIR SITE_DIR [FRAMES]   (default 20 frames; e.g. build build-web/site)
#
# Three scenes, each a 360-degree orbit over FRAMES frames: the demo's combined view with the
# time advancing one step per frame (as during playback), the structural alone, and the
# combined one again with empty-space skipping off. Rows: our page (web/serve.py, scripted mode
# ?frames=..) on WebGL2 over Mesa llvmpipe (ANGLE gl-egl) and over SwiftShader, its wasm CPU
# fallback cross-origin isolated (pthreads) and not isolated (single-threaded), the native CPU
# renderer (boldcast render) and GL player (boldcast-player --offscreen under xvfb-run), and
# niivue 0.69.0 (bench/peers/niivue/index.html, driven by bench/peers/niivue_web/run.mjs) on
# the same llvmpipe ANGLE in the same browser, given the NIfTI files prep made the .bcv of
# (build/demo/sim/struct.nii.gz, build/demo/activity.nii.gz). For ROUNDS rounds (env, default 2)
# every row runs once per round, interleaved; the tables show medians over rounds (ratios: per
# round, then the median). ours: the
# stats JSON's fps_median (median frame time); niivue: frames / the orbit's wall time.
# It prints the fps table, the goals (measured beside each) and the page weight (html + css +
# js + wasm gzip -9, single-threaded and threaded sets), and writes all values as JSON to
# RESULTS (env, default SITE_DIR/../render_web.json). Real time only: no virtual time budget.
# Needs node, /usr/bin/chromium, xvfb-run and web/node_modules (cd web && npm ci).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
source "$here/script_common.sh"
bench_usage 22 "$@"
[[ $# -ge 2 ]] || { echo "error: SITE_DIR missing (usage: bench/render_web.sh BUILD_DIR SITE_DIR [FRAMES])" >&2; exit 2; }
bench_build_dir "$1"
[[ -d "$2" ]] || { echo "error: SITE_DIR '$2' is not a directory: build the site with ./run web" >&2; exit 1; }
site=$(cd "$2" && pwd)
frames=${3:-20}
rounds=${ROUNDS:-2}
bench_positive frames rounds
repo=$(cd "$here/.." && pwd)
results=${RESULTS:-"$(dirname "$site")/render_web.json"}
demo="$build/demo"
boldcast="$build/cmd/boldcast"
player="$build/cmd/boldcast-player"
driver="$here/peers/niivue_web/run.mjs"
nvdist="$repo/web/node_modules/@niivue/niivue/dist/niivue.umd.js"

bench_need_demo "$demo" "$boldcast" "$player"
for f in index.html boldcast.js boldcast.wasm boldcast-mt.js boldcast-mt.wasm; do
  [[ -f "$site/$f" ]] || { echo "error: $site/$f not found: build the site with ./run web" >&2; exit 1; }
done
[[ -f "$nvdist" && -d "$repo/web/node_modules/puppeteer-core" ]] ||
  { echo "error: web/node_modules lacks @niivue/niivue or puppeteer-core: cd web && npm ci" >&2; exit 1; }
missing=()
command -v node > /dev/null 2>&1 || missing+=(nodejs)
[[ -x /usr/bin/chromium ]] || missing+=(chromium)
command -v xvfb-run > /dev/null 2>&1 || missing+=(xvfb)
bench_missing "${missing[@]}"

tmp=$(mktemp -d "${TMPDIR:-/tmp}/boldcast-render-web.XXXXXX")
servers=()
cleanup() {
  local p
  for p in "${servers[@]}"; do kill -INT "$p" 2> /dev/null || true; done
  rm -rf "$tmp"
}
trap cleanup EXIT
# One served folder: the site's files (linked), the demo as demo.bcv, niivue's page and data.
www="$tmp/www"
mkdir "$www"
for e in "$site"/*; do ln -s "$e" "$www/$(basename "$e")"; done
rm -f "$www/demo.bcv"
ln -s "$demo/run.bcv" "$www/demo.bcv"
mkdir "$www/nv"
cp "$here/peers/niivue/index.html" "$nvdist" "$www/nv/"
cp "$demo/sim/struct.nii.gz" "$www/nv/struct.nii.gz"
cp "$demo/activity.nii.gz" "$www/nv/activity4d.nii.gz"
# Starts web/serve.py on a free port; sets `url` to its address.
serve() {
  local log="$tmp/serve.$#.log"
  /usr/bin/python3 "$repo/web/serve.py" "$www" --port 0 "$@" > "$log" 2>&1 &
  servers+=($!)
  url=""
  for _ in $(seq 100); do
    url=$(sed -n 's/^serving .* at \(http:[^ ]*\)$/\1/p' "$log")
    [[ -n "$url" ]] && return
    sleep 0.05
  done
  echo "error: web/serve.py did not start:" >&2
  cat "$log" >&2
  exit 1
}
serve
isolated=$url
serve --no-isolation
plain=$url

# One scripted run of our page; keeps its stats as $tmp/KEY.R.json and its last frame as
# $tmp/KEY.R.png, prints fps_median. Args: KEY GL BASE_URL [extra query].
web_run() {
  local key=$1 gl=$2 base=$3 extra=${4:-}
  local q="frames=$frames&orbit=360&size=512&shot=1$extra"
  if ! node "$driver" boldcast "${base}index.html?$q" --gl "$gl" --shot "$tmp/$key.$r.png" > "$tmp/$key.$r.json" 2> "$tmp/$key.err"; then
    echo "error: our page failed ($key: ${base}index.html?$q, --gl $gl):" >&2
    cat "$tmp/$key.err" >&2
    exit 1
  fi
  /usr/bin/python3 -c 'import json, sys; print(round(json.load(open(sys.argv[1]))["fps_median"], 3))' "$tmp/$key.$r.json"
}
# One native run: KEY cpu|gl [options]; the last frame is kept as $tmp/KEY.R.png.
native_run() {
  local key=$1 backend=$2
  shift 2
  local out="$tmp/$key.frames" common=(--frames "$frames" --orbit 360 --size 512x512 --stats-json "$tmp/$key.$r.json" "$@")
  rm -rf "$out" && mkdir "$out"
  if [[ $backend == gl ]]; then
    xvfb-run -a "$player" "$demo/run.bcv" --offscreen --out "$out" "${common[@]}" > "$tmp/$key.log" 2>&1 ||
      { echo "error: boldcast-player failed ($key):" >&2; cat "$tmp/$key.log" >&2; exit 1; }
  else
    "$boldcast" render "$demo/run.bcv" -o "$out/frame_%04d.png" "${common[@]}" > "$tmp/$key.log" 2>&1 ||
      { echo "error: boldcast render failed ($key):" >&2; cat "$tmp/$key.log" >&2; exit 1; }
  fi
  cp "$(ls "$out"/*.png | sort | tail -1)" "$tmp/$key.$r.png"
  /usr/bin/python3 -c 'import json, sys; print(round(json.load(open(sys.argv[1]))["fps_median"], 3))' "$tmp/$key.$r.json"
}
niivue_run() {
  local key=$1
  shift
  if ! node "$driver" niivue "${isolated}nv/" "$@" --frames "$frames" --gl llvmpipe > "$tmp/$key.$r.json" 2> "$tmp/$key.err"; then
    echo "error: niivue run failed ($*):" >&2
    cat "$tmp/$key.err" >&2
    exit 1
  fi
  /usr/bin/python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["fps"])' "$tmp/$key.$r.json"
}

# Rows (labels in the report below); scenes: play = combined with time advancing, struct, noskip.
rows=(llvm swift wcpu wcpu1 ncpu ngl)
run_row() {
  local row=$1 scene=$2 q
  case $scene in
    play) q="&timestep=1" ;;
    struct) q="&mode=structural" ;;
    noskip) q="&timestep=1&skip=0" ;;
  esac
  case $row in
    llvm) web_run "$row-$scene" llvmpipe "$isolated" "&backend=webgl2$q" ;;
    swift) web_run "$row-$scene" swiftshader "$isolated" "&backend=webgl2$q" ;;
    wcpu) web_run "$row-$scene" llvmpipe "$isolated" "&backend=cpu$q" ;;
    wcpu1) web_run "$row-$scene" llvmpipe "$plain" "&backend=cpu$q" ;;
    ncpu | ngl)
      local b=cpu o=()
      [[ $row == ngl ]] && b=gl
      case $scene in play) o=(--time-step 1) ;; struct) o=(--mode structural) ;; noskip) o=(--time-step 1 --no-skip) ;; esac
      native_run "$row-$scene" "$b" "${o[@]}" ;;
  esac
}

declare -A runs
for r in $(seq "$rounds"); do
  echo "  round $r/$rounds" >&2
  runs[nv-struct]+=" $(niivue_run nv-struct struct.nii.gz)"
  runs[nv-play]+=" $(niivue_run nv-play struct.nii.gz activity4d.nii.gz --animate --cal 2,6)"
  line="    niivue ${runs[nv-struct]##* } / ${runs[nv-play]##* }"
  for row in "${rows[@]}"; do
    for scene in play struct noskip; do
      runs[$row-$scene]+=" $(run_row "$row" "$scene")"
    done
    line+="; $row ${runs[$row-play]##* } / ${runs[$row-struct]##* } / ${runs[$row-noskip]##* }"
  done
  echo "$line" >&2
done

# Everything else is computed from the kept files in one place.
/usr/bin/python3 - "$tmp" "$rounds" "$frames" "$site" "$results" "$(/usr/bin/chromium --version 2> /dev/null | head -1)" \
  "$(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //')" "${rows[@]}" <<'PY'
import filecmp, glob, gzip, json, os, statistics, sys

tmp, rounds, frames, site, results, chromium, machine = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5], sys.argv[6], sys.argv[7]
rows = sys.argv[8:]
label = {"llvm": "our WebGL2, llvmpipe (ANGLE gl-egl)", "swift": "our WebGL2, SwiftShader",
         "wcpu": "our wasm CPU, isolated (threads)", "wcpu1": "our wasm CPU, not isolated (1 thread)",
         "ncpu": "native CPU (boldcast render)", "ngl": "native GL player (llvmpipe, Xvfb)", "nv": "niivue 0.69.0, llvmpipe (ANGLE gl-egl)"}
R = range(1, rounds + 1)
load = lambda k, r: json.load(open(os.path.join(tmp, f"{k}.{r}.json")))
med = lambda xs: statistics.median(xs)
fps = {}
for k in [f"{row}-{s}" for row in rows for s in ("play", "struct", "noskip")]:
    fps[k] = med([load(k, r)["fps_median"] for r in R])
for k in ("nv-play", "nv-struct"):
    fps[k] = med([load(k, r)["fps"] for r in R])
# Skip on and off: the last frames of every round, byte for byte (PNG of identical pixels from the same encoder).
same = {row: all(filecmp.cmp(os.path.join(tmp, f"{row}-play.{r}.png"), os.path.join(tmp, f"{row}-noskip.{r}.png"), shallow=False) for r in R)
        for row in rows}
renderer = {row: load(f"{row}-play", 1).get("renderer", "") for row in rows if row not in ("ncpu", "ngl")}
renderer["nv"] = load("nv-play", 1).get("renderer", "")
isolated = {row: load(f"{row}-play", 1).get("cross_origin_isolated") for row in ("llvm", "wcpu", "wcpu1")}
open_ms = med([load("llvm-play", r)["open_to_first_frame_ms"] for r in R])
open_ms_cpu = med([load("wcpu-play", r)["open_to_first_frame_ms"] for r in R])

def gz(files):
    return sum(len(gzip.compress(open(f, "rb").read(), 9)) for f in files)
common = [os.path.join(site, f) for f in ("index.html", "style.css") if os.path.exists(os.path.join(site, f))]
common += sorted(glob.glob(os.path.join(site, "js", "*.js")))
single = common + [os.path.join(site, f) for f in ("boldcast.js", "boldcast.wasm")]
threaded = common + sorted(glob.glob(os.path.join(site, "boldcast-mt*.js")) + glob.glob(os.path.join(site, "boldcast-mt*.wasm")))
w1, wmt, goal_bytes = gz(single), gz(threaded), 2_000_000

f2 = lambda x: f"{x:.3g}"
# Ratios are taken within each round (the two sides ran minutes apart at most), then the median
# over rounds: on a shared machine the absolute speed drifts between rounds.
def one(k, r):
    d = load(k, r)
    return d["fps"] if k.startswith("nv-") else d["fps_median"]
def rr(ka, kb):
    return med([one(ka, r) / one(kb, r) for r in R])
print(f"| {'renderer'} | combined, time advancing fps | structural alone fps | combined, skip off fps | skip on / off | same image |")
print("|---|---:|---:|---:|---:|---|")
for row in rows:
    p, s, n = fps[f"{row}-play"], fps[f"{row}-struct"], fps[f"{row}-noskip"]
    print(f"| {label[row]} | {f2(p)} | {f2(s)} | {f2(n)} | {rr(f'{row}-play', f'{row}-noskip'):.2f}x | {'yes' if same[row] else 'NO'} |")
print(f"| {label['nv']} | {f2(fps['nv-play'])} | {f2(fps['nv-struct'])} | - | - | - |")
print()
goals = [
    ("WebGL2 llvmpipe, combined, time advancing", f"{f2(fps['llvm-play'])} fps", ">= 10 fps", fps["llvm-play"] >= 10),
    ("WebGL2 SwiftShader, combined, time advancing", f"{f2(fps['swift-play'])} fps", ">= 5 fps", fps["swift-play"] >= 5),
    ("ours / niivue (WebGL2 llvmpipe, combined playing)", f"{rr('llvm-play', 'nv-play'):.1f}x", ">= 20x", rr("llvm-play", "nv-play") >= 20),
    ("ours / niivue (WebGL2 llvmpipe, structural alone)", f"{rr('llvm-struct', 'nv-struct'):.1f}x", "(no goal)", None),
    ("skip on / off (WebGL2 llvmpipe, combined), same image", f"{rr('llvm-play', 'llvm-noskip'):.2f}x, {'identical' if same['llvm'] else 'DIFFERENT'}",
     ">= 1.8x, identical", rr("llvm-play", "llvm-noskip") >= 1.8 and same["llvm"]),
    ("wasm CPU (threads) / native CPU, combined", f"{rr('wcpu-play', 'ncpu-play'):.2f}x", ">= 0.5x", rr("wcpu-play", "ncpu-play") >= 0.5),
    ("wasm CPU (1 thread) / native CPU, combined", f"{rr('wcpu1-play', 'ncpu-play'):.2f}x", "(no goal)", None),
    ("open to first frame, local server (WebGL2 llvmpipe)", f"{open_ms:.0f} ms", "<= 1500 ms", open_ms <= 1500),
    ("open to first frame, local server (wasm CPU, threads)", f"{open_ms_cpu:.0f} ms", "(no goal)", None),
    ("page weight, single-threaded set (gzip -9)", f"{w1 / 1e6:.3f} MB", "<= 2 MB", w1 <= goal_bytes),
    ("page weight, threaded set (gzip -9)", f"{wmt / 1e6:.3f} MB", "<= 2 MB", wmt <= goal_bytes),
]
print("| measure | measured | goal | met |")
print("|---|---:|---|---|")
for name, val, goal, ok in goals:
    print(f"| {name} | {val} | {goal} | {'-' if ok is None else ('yes' if ok else 'NO')} |")
print()
print(f"Machine: {machine}. {chromium}, headless; renderers: " + "; ".join(f"{k}: {v}" for k, v in renderer.items()) + ".")
print(f"Cross-origin isolated: " + ", ".join(f"{k} {v}" for k, v in isolated.items()) + ".")
print(f"512x512, 360-degree orbit over {frames} frames; medians over {rounds} interleaved round(s), ratios within each round then their median. Ours: median frame time "
      "(stats fps_median, GL frames finished before timing); niivue: frames / wall time of the orbit (readPixels per frame).")
print("Page weight files: " + ", ".join(os.path.relpath(f, site) for f in sorted(set(single + threaded))) + ".")
out = {"frames": frames, "rounds": rounds, "size": [512, 512], "machine": machine, "chromium": chromium, "fps": fps,
       "skip_same_image": same, "renderer": renderer, "cross_origin_isolated": isolated,
       "open_to_first_frame_ms": {"webgl2_llvmpipe": open_ms, "wasm_cpu": open_ms_cpu},
       "page_weight_gzip_bytes": {"single_threaded": w1, "threaded": wmt},
       "goals": [{"measure": g[0], "measured": g[1], "goal": g[2], "met": g[3]} for g in goals]}
os.makedirs(os.path.dirname(os.path.abspath(results)), exist_ok=True)
with open(results, "w") as f:
    json.dump(out, f, indent=2)
print(f"Results: {results}")
PY
