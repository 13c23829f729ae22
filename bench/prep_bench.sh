#!/usr/bin/env bash
# prep speed and memory, measured against reading its own inputs in the same run.
#
#   bench/prep_bench.sh BUILD_DIR [seed|hcp|all] [REPS]
#
# seed: simulate a seed-size run (64x64x24 x 126 + Colin27), then time
#       `boldcast prep` (defaults, .bcv + .vdb) against `zcat` of its inputs,
#       REPS times each, interleaved; prints the medians and the ratio (goal <= 5x).
# hcp:  simulate an HCP-scale run (104x104x72 x 1200 int16 + a 260x311x260
#       structural), run prep once with --json, and print the time, the peak
#       RSS and its ratio to the decompressed functional data (goal <= 1.6).
set -euo pipefail
build=$(cd "${1:?usage: bench/prep_bench.sh BUILD_DIR [seed|hcp|all] [REPS]}" && pwd)
what=${2:-seed}
reps=${3:-5}
exe="$build/cmd/boldcast"
tmp=$(mktemp -d "${TMPDIR:-/tmp}/boldcast-prep-bench.XXXXXX")
trap 'rm -rf "$tmp"' EXIT

median() { sort -g | awk '{a[NR]=$1} END {print (NR%2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
now() { date +%s.%N; }

if [[ $what == seed || $what == all ]]; then
  "$exe" simulate -o "$tmp/seed" > /dev/null
  : > "$tmp/prep.t"; : > "$tmp/zcat.t"
  for ((i = 0; i < reps; i++)); do
    t0=$(now); zcat "$tmp/seed/func.nii.gz" "$tmp/seed/struct.nii.gz" > /dev/null; t1=$(now)
    echo "$t1 - $t0" | bc -l >> "$tmp/zcat.t"
    t0=$(now)
    "$exe" prep --func "$tmp/seed/func.nii.gz" --struct "$tmp/seed/struct.nii.gz" -o "$tmp/seed/out.bcv" \
      --vdb "$tmp/seed/out.vdb" --quiet
    t1=$(now)
    echo "$t1 - $t0" | bc -l >> "$tmp/prep.t"
  done
  p=$(median < "$tmp/prep.t"); z=$(median < "$tmp/zcat.t")
  printf '| seed-size run | prep %.3f s | zcat of its inputs %.3f s | ratio %.2f (goal <= 5) |\n' "$p" "$z" "$(echo "$p / $z" | bc -l)"
fi

if [[ $what == hcp || $what == all ]]; then
  t0=$(now); "$exe" simulate --size hcp -o "$tmp/hcp" > /dev/null; t1=$(now)
  printf 'simulated the HCP-scale run in %.1f s\n' "$(echo "$t1 - $t0" | bc -l)"
  t0=$(now); zcat "$tmp/hcp/func.nii.gz" "$tmp/hcp/struct.nii.gz" > /dev/null; t1=$(now)
  z=$(echo "$t1 - $t0" | bc -l)
  "$exe" prep --func "$tmp/hcp/func.nii.gz" --struct "$tmp/hcp/struct.nii.gz" -o "$tmp/hcp/out.bcv" --quiet --json > "$tmp/hcp.json"
  /usr/bin/python3 - "$tmp/hcp.json" "$z" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); z = float(sys.argv[2])
rss, data = s["peak_rss_bytes"], s["functional_bytes"]
print(f"| HCP-scale run | prep {s['seconds']:.1f} s | zcat of its inputs {z:.1f} s | ratio {s['seconds']/z:.2f} |")
print(f"| peak RSS {rss/2**30:.2f} GiB | decompressed functional {data/2**30:.2f} GiB | ratio {rss/data:.2f} (goal <= 1.6) |")
print("stages:", ", ".join(f"{st['stage']} {st['seconds']:.1f} s" for st in s["stages"]))
PY
fi
