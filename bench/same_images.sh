#!/usr/bin/env bash
# Byte identity of every image of the bench suite's scenes between two builds:
# the seed-size and Colin27 datasets (boldcast bench --quick), every scene (opaque,
# translucent, combined with time advancing, MIP, and the VTK peer's two on Colin27),
# with skipping and early termination each on and off, on the CPU and on GL.
#
#   bench/same_images.sh OLD_BUILD_DIR NEW_BUILD_DIR [SIZE]   (default 256 px)
#
# Builds nothing: each BUILD_DIR must hold cmd/boldcast with `bench --images`. Each
# build makes its own datasets (simulate + prep, so prep's output is under test too)
# and writes each cell's compared image as raw RGBA; the script then compares the
# two folders file by file and prints one line per image that differs. GL runs under
# xvfb-run when there is no DISPLAY (without either, the CPU alone is compared, and
# the script says so). Exit 0: every image identical; 1: any differs or is missing.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
source "$here/script_common.sh"
bench_usage 14 "$@"
bench_build_dir "$1"; old=$build
bench_build_dir "$2"; new=$build
size=${3:-256}
bench_positive size
for b in "$old" "$new"; do
  [[ -x "$b/cmd/boldcast" ]] || { echo "error: $b/cmd/boldcast is missing (build it first)" >&2; exit 1; }
done

backends=cpu,gl run=()
if [[ -z "${DISPLAY:-}" ]]; then
  if command -v xvfb-run > /dev/null 2>&1; then run=(xvfb-run -a)
  else backends=cpu; echo "note: no DISPLAY and no xvfb-run: comparing the CPU images only"; fi
fi

work=$(mktemp -d "${TMPDIR:-/tmp}/same-images.XXXXXX")
for side in old new; do
  b=$old; [[ $side == new ]] && b=$new
  echo "== $side: $b"
  "${run[@]}" "$b/cmd/boldcast" bench --quick --frames 2 --size "$size" --backends "$backends" \
    --out "$work/$side" --images "$work/$side/images" > "$work/$side.log" 2>&1 ||
    { cat "$work/$side.log" >&2; echo "error: boldcast bench failed with $b" >&2; exit 1; }
done

differ=0 same=0
for f in "$work"/old/images/*.rgba "$work"/new/images/*.rgba; do
  name=$(basename "$f")
  [[ -f "$work/old/images/$name" && -f "$work/new/images/$name" ]] || { echo "missing in one build: $name"; differ=$((differ + 1)); }
done
for f in "$work"/old/images/*.rgba; do
  name=$(basename "$f")
  [[ -f "$work/new/images/$name" ]] || continue
  if cmp -s "$f" "$work/new/images/$name"; then same=$((same + 1)); else echo "differs: $name"; differ=$((differ + 1)); fi
done
for backend in ${backends//,/ }; do
  n=$(find "$work/old/images" -name "${backend}_*.rgba" | wc -l)
  echo "$backend: $n images"
  # A backend that could not start writes none (the suite notes why, in results.md).
  [[ $n -gt 0 ]] || { echo "error: no $backend images; see $work/old/results.md" >&2; differ=$((differ + 1)); }
done
echo "$same images identical, $differ differing or missing"
if [[ $differ -eq 0 ]]; then rm -rf "$work"; else echo "the images and logs are in $work" >&2; exit 1; fi
