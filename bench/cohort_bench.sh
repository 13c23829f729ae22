#!/usr/bin/env bash
# The Snakemake workflow against its own prep runs, in one run.
#
#   bench/cohort_bench.sh BUILD_DIR [SUBJECTS] [CORES] [REPS]
#
# Simulates a SUBJECTS-participant BIDS dataset (default 4, seed size, events), times
# each run's `boldcast prep` alone (the inputs and outputs `boldcast bids` gives it, all
# cores), then `snakemake --cores CORES` (default 2) over the whole dataset from an empty
# output folder, REPS times (default 3), interleaved; prints the medians, the ratio of the
# workflow's wall time to the sum of the prep runs (goal <= 1.2) and where the rest goes:
# snakemake's start (a dry run), each job's time beyond its prep, the group report.
set -euo pipefail
source "$(dirname "$0")/script_common.sh"
bench_usage 12 "$@"
bench_build_dir "$1"
subjects=${2:-4} cores=${3:-2} reps=${4:-3}
bench_positive subjects cores reps
exe="$build/cmd/boldcast"
src=$(cd "$(dirname "$0")/.." && pwd)
command -v snakemake > /dev/null || bench_missing snakemake
tmp=$(mktemp -d "${TMPDIR:-/tmp}/boldcast-cohort-bench.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
now() { date +%s.%N; }

"$exe" simulate --bids "$tmp/ds" --subjects "$subjects" > /dev/null
"$exe" bids "$tmp/ds" "$tmp/plan-out" participant --plan > "$tmp/plan.json"

smk() {  # OUT, extra snakemake args...
  local out=$1; shift
  snakemake -s "$src/workflow/Snakefile" --directory "$tmp" --cores "$cores" --quiet "$@" \
    --config bids="$tmp/ds" output="$out" boldcast="$exe" > "$tmp/smk.log" 2>&1 || { cat "$tmp/smk.log"; exit 1; }
}

: > "$tmp/times.tsv"
for ((i = 0; i < reps; i++)); do
  # Each run's prep alone, one after another.
  /usr/bin/python3 - "$tmp/plan.json" "$tmp/alone" > "$tmp/prep_cmds.sh" <<'PY'
import json, shlex, sys
plan, out = json.load(open(sys.argv[1])), sys.argv[2]
for r in plan["runs"]:
    i = r["inputs"]
    cmd = ["prep", "--func", i["bold"], "-o", f"{out}/{r['id']}.bcv", "--vdb", f"{out}/{r['id']}.vdb",
           "--activity-nifti", f"{out}/{r['id']}.nii.gz", "--quiet"]
    for flag, key in (("--struct", "t1w"), ("--events", "events"), ("--mask", "mask"), ("--confounds", "confounds")):
        if i.get(key) and (key != "confounds"):
            cmd += [flag, i[key]]
    print(shlex.join(cmd))
PY
  rm -rf "$tmp/alone" && mkdir -p "$tmp/alone"
  sum=0
  while read -r line; do
    t0=$(now); eval "\"$exe\" $line"; t1=$(now)
    sum=$(echo "$sum + $t1 - $t0" | bc -l)
  done < "$tmp/prep_cmds.sh"
  rm -rf "$tmp/out" "$tmp/.snakemake"
  t0=$(now); smk "$tmp/dry" -n; t1=$(now); dry=$(echo "$t1 - $t0" | bc -l)
  t0=$(now); smk "$tmp/out"; t1=$(now); wall=$(echo "$t1 - $t0" | bc -l)
  printf '%s\t%s\t%s\n' "$sum" "$wall" "$dry" >> "$tmp/times.tsv"
done

/usr/bin/python3 - "$tmp/times.tsv" "$tmp/out" "$subjects" "$cores" <<'PY'
import csv, glob, json, os, statistics, sys
rows = [list(map(float, l.split())) for l in open(sys.argv[1])]
out, subjects, cores = sys.argv[2], sys.argv[3], sys.argv[4]
prep = statistics.median(r[0] for r in rows); wall = statistics.median(r[1] for r in rows)
dry = statistics.median(r[2] for r in rows)
print(f"{subjects} participants, snakemake --cores {cores}, medians of {len(rows)}")
print(f"| sum of the prep runs alone | workflow wall | ratio (goal <= 1.2) |")
print(f"|---:|---:|---:|")
print(f"| {prep:.2f} s | {wall:.2f} s | {wall / prep:.2f} |")
jobs, inside = [], []
for b in sorted(glob.glob(f"{out}/logs/benchmark/*.tsv")):
    if os.path.basename(b) == "group.tsv":
        continue
    jobs.append(float(list(csv.DictReader(open(b), delimiter="\t"))[0]["s"]))
    rec = json.load(open(f"{out}/logs/{os.path.basename(b)[:-4]}.json"))
    inside.append(rec["prep"]["seconds"] if rec.get("prep") else 0.0)
group = glob.glob(f"{out}/logs/benchmark/group.tsv")
print(f"last workflow: snakemake's start and DAG (a dry run) {dry:.2f} s; run jobs {sum(jobs):.2f} s of which "
      f"prep {sum(inside):.2f} s (the rest: reading the layout, hashing the inputs, the sidecar, the record)")
if group:
    print(f"group report {float(list(csv.DictReader(open(group[0]), delimiter=chr(9)))[0]['s']):.2f} s")
PY
