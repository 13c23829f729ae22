#!/usr/bin/env bash
# Volume rendering against VTK, same machine, same run: boldcast's CpuRenderer
# vs VTK's CPU ray caster (vtkFixedPointVolumeRayCastMapper), or with BACKEND gl
# boldcast's GlRenderer vs VTK's GPU ray caster (vtkGPUVolumeRayCastMapper), both
# on the X server's GL (Mesa llvmpipe under xvfb-run).
#
#   bench/render_vs_vtk.sh BUILD_DIR [FRAMES] [SIZE] [cpu|gl]   (defaults: 20 frames, 512 px, cpu)
#
# Builds nothing: BUILD_DIR must hold bench/bench_render (cpu) or bench/bench_gl
# (gl). Both sides render
# Colin27 (/usr/share/mricron/templates/ch2.nii.gz) alone, SIZE x SIZE pixels,
# the camera orbiting 360 degrees over FRAMES frames, with the VTK peer's two
# scenes (translucent ramp, opaque scalp bump): one-voxel steps, linear
# interpolation, no shading. For ROUNDS rounds (env, default 2) it runs VTK
# translucent, VTK opaque, then ours (both scenes), interleaved, and
# prints a markdown table of the per-scene medians over rounds with the ratio
# ours/VTK. The peer script is bench/peers/vtk_volume_fps.py (the project's own;
# env VTK_PEER overrides); it runs under xvfb-run.
# Needs Debian's python3-vtk9 and xvfb.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
source "$here/script_common.sh"
bench_usage 19 "$@"
bench_build_dir "$1"
frames=${2:-20}
size=${3:-512}
backend=${4:-cpu}
case "$backend" in
  cpu) exe_name=bench_render mapper=cpu ours_label="boldcast CpuRenderer" vtk_label=vtkFixedPointVolumeRayCastMapper ;;
  gl) exe_name=bench_gl mapper=gpu ours_label="boldcast GlRenderer" vtk_label=vtkGPUVolumeRayCastMapper ;;
  *) echo "error: BACKEND must be cpu or gl, got '$backend'" >&2; exit 1 ;;
esac
rounds=${ROUNDS:-2}
bench_positive frames size rounds
exe="$build/bench/$exe_name"
py=/usr/bin/python3
peer=${VTK_PEER:-"$here/peers/vtk_volume_fps.py"}
ch2=/usr/share/mricron/templates/ch2.nii.gz

[[ -x "$exe" ]] || { echo "error: no $exe: build the $exe_name target first" >&2; exit 1; }
[[ -f "$peer" ]] || { echo "error: VTK peer script not found: $peer (set VTK_PEER)" >&2; exit 1; }
[[ -f "$ch2" ]] || { echo "error: $ch2 not found; install it with: apt-get install -y mricron-data" >&2; exit 1; }
missing=()
{ [[ -x "$py" ]] && "$py" -c 'import vtk' 2>/dev/null; } || missing+=(python3-vtk9)
command -v xvfb-run > /dev/null 2>&1 || missing+=(xvfb)
bench_missing "${missing[@]}"
vtk_version=$("$py" -c 'import vtk; print(vtk.vtkVersion.GetVTKVersion())')

tmp=$(mktemp -d "${TMPDIR:-/tmp}/boldcast-render-vtk.XXXXXX")
trap 'rm -rf "$tmp"' EXIT

# VTK's render window needs an X display even off-screen; give Xvfb a screen at least SIZE wide.
screen_w=$((size > 640 ? size : 640))
screen_h=$((size > 480 ? size : 480))

run_vtk() {  # $1 = translucent|opaque, $2 = round; appends the fps to $tmp/vtk_$1
  local out fps
  if ! out=$(xvfb-run -a -s "-screen 0 ${screen_w}x${screen_h}x24" \
      "$py" "$peer" "$ch2" "$mapper" --tf "$1" --frames "$frames" --size "$size" 2> "$tmp/vtk_err"); then
    echo "error: the VTK peer failed ($1, round $2):" >&2
    cat "$tmp/vtk_err" >&2
    exit 1
  fi
  fps=$(printf '%s\n' "$out" | "$py" -c '
import json, sys
for line in sys.stdin:
    line = line.strip()
    if line.startswith("{"):
        print(json.loads(line)["fps"]); break' 2> /dev/null || true)
  if [[ ! "$fps" =~ ^[0-9]+(\.[0-9]+)?$ ]]; then
    echo "error: no fps in the VTK peer's output ($1, round $2):" >&2
    printf '%s\n' "$out" >&2
    exit 1
  fi
  echo "$fps" >> "$tmp/vtk_$1"
  echo "    VTK $1: $fps fps" >&2
}

run_ours() {  # $1 = round; appends the skip-run fps of both ch2 rows to $tmp/ours_*
  local out t o
  mkdir -p "$tmp/out"
  local run=("$exe")
  [[ "$backend" == gl ]] && run=(xvfb-run -a -s "-screen 0 ${screen_w}x${screen_h}x24" "$exe")
  if ! out=$("${run[@]}" "$tmp/out" "" "$frames" "$size"); then
    echo "error: $exe failed (round $1)" >&2
    exit 1
  fi
  printf '%s\n' "$out" > "$tmp/ours_table_$1"
  # Second column of each row, e.g. "164.5 ms (6.1 fps)".
  t=$(sed -n 's/^| ch2 translucent[^|]*| [^|]*(\([0-9.]*\) fps).*/\1/p' "$tmp/ours_table_$1")
  o=$(sed -n 's/^| ch2 opaque[^|]*| [^|]*(\([0-9.]*\) fps).*/\1/p' "$tmp/ours_table_$1")
  if [[ ! "$t" =~ ^[0-9]+(\.[0-9]+)?$ || ! "$o" =~ ^[0-9]+(\.[0-9]+)?$ ]]; then
    echo "error: could not read the ch2 translucent/opaque fps from $exe_name's table (round $1):" >&2
    cat "$tmp/ours_table_$1" >&2
    exit 1
  fi
  echo "$t" >> "$tmp/ours_translucent"
  echo "$o" >> "$tmp/ours_opaque"
  echo "    boldcast: translucent $t fps, opaque $o fps" >&2
}

echo "ch2 at ${size}x${size}, $frames frames per orbit, $rounds interleaved round(s)" >&2
for ((r = 1; r <= rounds; r++)); do
  echo "  round $r/$rounds" >&2
  run_vtk translucent "$r"
  run_vtk opaque "$r"
  run_ours "$r"
done

cpu_model=$(lscpu 2> /dev/null | sed -n 's/^Model name:[[:space:]]*//p' | head -n 1)
renderer=""
[[ "$backend" == gl ]] && renderer=$(sed -n 's/^renderer: //p' "$tmp/ours_table_1" | head -n 1)
"$py" - "$tmp" "$rounds" "$frames" "$size" "$(nproc)" "${cpu_model:-unknown CPU}" "$vtk_version" "$backend" "$ours_label" "$vtk_label" "$renderer" <<'PY'
import os, statistics, sys
tmp, rounds, frames, size, cores, cpu, vtkv, backend, ours, theirs, renderer = sys.argv[1:12]
kind = backend.upper() if backend == "cpu" else "GPU"
def vals(name):
    with open(os.path.join(tmp, name)) as f:
        return [float(x) for x in f.read().split()]
print(f"| scene | VTK {kind} fps | boldcast {backend.upper()} fps | ratio (ours/VTK) |")
print("|---|---:|---:|---:|")
for scene, label in [("translucent", "ch2 translucent (VTK peer's ramp)"), ("opaque", "ch2 opaque (VTK peer's bump)")]:
    v, o = statistics.median(vals("vtk_" + scene)), statistics.median(vals("ours_" + scene))
    print(f"| {label} | {v:.2f} | {o:.2f} | {o / v:.2f}x |")
print()
gl = f"; GL: {renderer}" if renderer else ""
print(f"Machine: {cores} cores, {cpu}{gl}; VTK {vtkv} ({theirs}) vs {ours} (skip mode).")
print(f"Both: Colin27 alone, {size}x{size} px, one-voxel steps, linear interpolation, no shading, "
      f"360-degree orbit over {frames} frames; medians over {rounds} interleaved round(s).")
PY
