#!/usr/bin/env bash
# workflow/Snakefile end to end, on a simulated 4-participant BIDS dataset at --cores 2:
#  1. one participant's input is broken: its run fails alone, the others' outputs and the
#     group report exist, and the workflow's exit status says a run failed;
#  2. a second invocation redoes nothing; mending the input redoes that run alone; a job
#     killed outright fails alone too, and the group report is still written;
#  3. the Slurm profile (snakemake's own --slurm path) against stand-ins for Slurm's
#     commands: every run is a job of its own, submitted with the threads and memory
#     `boldcast bids --plan` gave it.
# Usage: workflow_test.sh BOLDCAST SOURCE_DIR SCRATCH
set -uo pipefail
BOLDCAST=$1 SRC=$2 SCRATCH=$3
# The script works in SCRATCH: relative paths are made absolute first.
abs() { if [[ -e $1 || $1 == */* ]]; then realpath -m "$1"; else echo "$1"; fi; }
BOLDCAST=$(abs "$BOLDCAST") SRC=$(abs "$SRC") SCRATCH=$(abs "$SCRATCH")
skip() { echo "skipped: $*"; exit 77; }
fail() { echo "FAIL: $*" >&2; exit 1; }
command -v snakemake > /dev/null || skip "snakemake is not installed (Debian's snakemake; ./run installs it)"
rm -rf "$SCRATCH" && mkdir -p "$SCRATCH" && cd "$SCRATCH" || exit 1

"$BOLDCAST" simulate --bids ds --subjects 4 > simulate.log 2>&1 || { cat simulate.log; fail "simulate --bids"; }
# sub-03's events table is malformed: a negative duration on line 2.
events=$(ls ds/sub-03/func/*_events.tsv | head -1)
cp "$events" events.good
printf 'onset\tduration\ttrial_type\n30\t-30\ttask\n' > "$events"

smk() {  # output folder, extra snakemake args...
  local out=$1; shift
  snakemake -s "$SRC/workflow/Snakefile" --directory "$SCRATCH" --cores 2 --keep-going \
    --config bids="$SCRATCH/ds" output="$SCRATCH/$out" boldcast="$BOLDCAST" "$@"
}

smk out > run1.log 2>&1 && fail "the workflow succeeded with a broken participant"
grep -q "1 run(s) failed" run1.log || { tail -40 run1.log; fail "the failure is not named"; }
for s in 01 02 04; do
  ls out/sub-$s/func/*_desc-activity_bold.bcv > /dev/null 2>&1 || fail "sub-$s has no .bcv"
  ls out/sub-$s/func/*_desc-activity_bold.nii.gz > /dev/null 2>&1 || fail "sub-$s has no activity NIfTI"
  [ -f out/sub-$s.html ] || fail "sub-$s.html is missing"
done
ls out/sub-03/func/*.bcv > /dev/null 2>&1 && fail "sub-03 has an output despite its broken events"
[ -f out/index.html ] && [ -f out/group.tsv ] || fail "no group report"
[ "$(grep -c $'\tok\t' out/group.tsv)" = 3 ] || { cat out/group.tsv; fail "group.tsv should list 3 runs ok"; }
grep -q "sub-03" out/group.tsv || fail "group.tsv does not list sub-03"
grep -q "duration" out/index.html || fail "index.html does not give sub-03's error"

# 2. Nothing to redo (but the check, which fails again); mending sub-03 redoes it alone.
smk out > run2.log 2>&1
grep -q "rule run:" run2.log && { cat run2.log; fail "a second invocation redid a run"; }
cp events.good "$events"
smk out > run3.log 2>&1 || { tail -40 run3.log; fail "the mended workflow failed"; }
[ "$(grep -c 'rule run:' run3.log)" = 1 ] || { cat run3.log; fail "mending one input should redo exactly one run"; }
[ "$(grep -c $'\tok\t' out/group.tsv)" = 4 ] || { cat out/group.tsv; fail "group.tsv should list 4 runs ok"; }

# A job that dies without a record (here: killed) fails as a job; the others finish, and
# the group report is still written from the records there are.
cat > killer.sh <<EOS
#!/usr/bin/env bash
case " \$* " in *" --participant-label 02 "*" --no-reports "*) kill -9 \$\$ ;; esac
exec "$BOLDCAST" "\$@"
EOS
chmod +x killer.sh
smk out-killed --config bids="$SCRATCH/ds" output="$SCRATCH/out-killed" boldcast="$SCRATCH/killer.sh" > killed.log 2>&1 \
  && fail "the workflow succeeded with a killed job"
[ -f out-killed/index.html ] || { tail -30 killed.log; fail "no group report after a killed job"; }
[ "$(grep -c $'\tok\t' out-killed/group.tsv)" = 3 ] || { cat out-killed/group.tsv; fail "the other 3 runs should be in the group report"; }
[ -f out-killed/logs/sub-02_task-motor.json ] && fail "the killed run left a record"

# 3. The Slurm profile, two participants.
# snakemake's Slurm code reads $USER, which a CI shell may not set.
export USER=${USER:-$(id -un)}
export PATH="$SRC/tests/cohort/slurm:$PATH" FAKE_SLURM_DIR="$SCRATCH/slurm-state"
# CI=true is snakemake's own switch for tests (1 s between its rounds over a cluster's jobs, not 10); it takes a
# status rate up to 1 a second as given (a higher one, as 0.03).
CI=true smk out-slurm --profile "$SRC/workflow/profiles/slurm" --max-status-checks-per-second 1 \
  --default-resources slurm_account=test_account slurm_partition=local runtime=10 \
  --config bids="$SCRATCH/ds" output="$SCRATCH/out-slurm" boldcast="$BOLDCAST" participant_label="01 02" \
  > slurm.log 2>&1 || { tail -60 slurm.log; fail "the Slurm profile failed"; }
plan=$("$BOLDCAST" bids "$SCRATCH/ds" "$SCRATCH/out-slurm" participant --participant-label 01 02 --plan) || fail "--plan"
jobs=$(grep -l 'name=snakejob_run_' "$FAKE_SLURM_DIR"/*.req | wc -l)
[ "$jobs" = 2 ] || { cat "$FAKE_SLURM_DIR"/*.req; fail "expected 2 run jobs, got $jobs"; }
for req in $(grep -l 'name=snakejob_run_' "$FAKE_SLURM_DIR"/*.req); do
  cpus=$(sed -n 's/^cpus=//p' "$req"); mem=$(sed -n 's/^mem_mb=//p' "$req")
  /usr/bin/python3 -c "
import json, sys
runs = json.loads(sys.argv[1])['runs']
ok = any(r['threads'] == int(sys.argv[2]) and r['mem_mb'] == int(sys.argv[3]) for r in runs)
sys.exit(0 if ok else 1)" "$plan" "$cpus" "$mem" || fail "job $req asked for $cpus cpus, $mem MB: not a planned run's"
done
# Each run's job ran that run alone, though the workflow was given two participants.
for log in .snakemake/slurm_logs/rule_run/*.log; do
  n=$(grep -cE '^sub-[^ ]+: (done in|up to date|failed)' "$log")
  [ "$n" = 1 ] || { cat "$log"; fail "the job of $log ran $n runs, not 1"; }
done
[ -f out-slurm/index.html ] || fail "the Slurm run left no group report"
echo "workflow: local (failure alone, resume, mend) and Slurm profile passed"
