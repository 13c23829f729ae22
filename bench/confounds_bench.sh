#!/usr/bin/env bash
# Does confound regression pay off? Dice against the simulated truth, in one run.
#
#   bench/confounds_bench.sh BUILD_DIR [SEEDS] [MM] [DEG]
#
# For each seed 1..SEEDS (default 5): `boldcast simulate --bids --fmriprep` one
# participant with task-correlated head motion (MM mm / DEG degrees, default 2 / 2),
# and the same participant without motion. fMRIPrep's realigned run (space T1w) still
# carries what realignment leaves: intensity changes at edges that follow the motion.
# prep (defaults; events mode, then design-free mode) runs on it with no regression,
# --confound-strategy motion6 and motion24, and on the motion-free run; `boldcast score`
# gives each Dice. Prints one table per mode, the means, and motion24's mean Dice as a
# fraction of the motion-free one (goal >= 0.9).
set -euo pipefail
source "$(dirname "$0")/script_common.sh"
bench_usage 14 "$@"
bench_build_dir "$1"
seeds=${2:-5} mm=${3:-2} deg=${4:-2}
bench_positive seeds
exe="$build/cmd/boldcast"
tmp=$(mktemp -d "${TMPDIR:-/tmp}/boldcast-confounds-bench.XXXXXX")
trap 'rm -rf "$tmp"' EXIT

dice() {  # ds-folder, label, prep args...
  local ds=$1 label=$2; shift 2
  local func=$ds/derivatives/fmriprep/sub-01/func/sub-01_task-motor_space-T1w_desc-preproc_bold.nii.gz
  "$exe" prep --func "$func" --events "$ds/sub-01/func/sub-01_task-motor_events.tsv" -o "$tmp/$label.bcv" --quiet "$@"
  "$exe" score "$tmp/$label.bcv" --truth "$ds/derivatives/truth/sub-01/func/sub-01_task-motor_desc-truth_statmap.nii.gz" \
    --events "$ds/sub-01/func/sub-01_task-motor_events.tsv" --json | /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["dice"])'
}

for mode in events design-free; do : > "$tmp/dice-$mode.tsv"; done
for ((s = 1; s <= seeds; s++)); do
  "$exe" simulate --bids "$tmp/still" --subjects 1 --fmriprep --seed "$s" > /dev/null
  "$exe" simulate --bids "$tmp/moved" --subjects 1 --fmriprep --seed "$s" --motion-mm "$mm" --motion-deg "$deg" > /dev/null
  conf=$tmp/moved/derivatives/fmriprep/sub-01/func/sub-01_task-motor_desc-confounds_timeseries.tsv
  for mode in events design-free; do
    d0=$(dice "$tmp/still" still --mode "$mode")
    d1=$(dice "$tmp/moved" none --mode "$mode")
    d6=$(dice "$tmp/moved" m6 --mode "$mode" --confounds "$conf" --confound-strategy motion6)
    d24=$(dice "$tmp/moved" m24 --mode "$mode" --confounds "$conf" --confound-strategy motion24)
    printf '%s\t%s\t%s\t%s\t%s\n' "$s" "$d0" "$d1" "$d6" "$d24" >> "$tmp/dice-$mode.tsv"
  done
  rm -rf "$tmp/still" "$tmp/moved"
done
for mode in events design-free; do
  /usr/bin/python3 - "$tmp/dice-$mode.tsv" "$mm" "$deg" "$mode" <<'PY'
import statistics, sys
rows = [list(map(float, l.split())) for l in open(sys.argv[1])]
print(f"\n{sys.argv[4]} mode")
print("| seed | no motion | motion, no regression | motion6 | motion24 |\n|---:|---:|---:|---:|---:|")
for r in rows:
    print(f"| {int(r[0])} | {r[1]:.3f} | {r[2]:.3f} | {r[3]:.3f} | {r[4]:.3f} |")
m = [statistics.mean(r[i] for r in rows) for i in range(1, 5)]
print(f"| mean | {m[0]:.3f} | {m[1]:.3f} | {m[2]:.3f} | {m[3]:.3f} |")
print(f"motion {sys.argv[2]} mm / {sys.argv[3]} deg, {sys.argv[4]} mode: motion24 reaches {m[3] / m[0]:.3f} of the motion-free "
      f"Dice (goal >= 0.9); no regression {m[1] / m[0]:.3f}, motion6 {m[2] / m[0]:.3f}")
PY
done
