#!/usr/bin/env bash
# Inference on temporally correlated noise: null runs, FDR, sensitivity, nipy's AR(1) GLM, speed (issue 19's goals).
#
#   bench/inference_bench.sh BUILD_DIR [SEEDS] [PHYSIO]
#
# Every run is seed-size (`boldcast simulate`, 64x64x24 x 126, TR 3 s); prep gets --func and --events
# (no --struct), otherwise its defaults unless a part says so. Seeds are 1..SEEDS (default 5).
# a. Null runs: `simulate --amp 0 --ar1 R --drift-1f 1` for R = 0.2, 0.4, 0.6 (and --physio PHYSIO when
#    given, default none); prep in events mode and design-free mode. The fraction of the brain ever shown:
#    shown_voxels / mask_voxels from prep --json, or (when the summary lacks shown_voxels) the voxels
#    nonzero at some step of --activity-nifti. Goal: <= 0.1 % in every run.
# b. The same null runs, events mode with --fdr 0.05: voxels shown per run. Goal: at most a handful (5).
# c. Activation (default --amp) with --ar1 0.5, events mode with --fdr 0.05: the false-discovery proportion,
#    shown voxels where truth.nii.gz is 0 over shown voxels (0 when none is shown), mean over seeds. Goal <= 0.05.
#    Also with --fwhm 0 beside it (not a goal): smoothing spreads true activation past the truth's edge.
# d. The same runs: `boldcast score` Dice, events mode (default AR(1) prewhitening and --ar-order 0, the OLS
#    of before) and design-free mode. Goals: mean events-mode Dice >= 0.88, design-free >= 0.72.
# e. Seed 1 of those runs: prep events mode --fwhm 0 --no-realign --stat-out --design-out, then
#    bench/peers/nipy_glm_ar1.py (nipy's GeneralLinearModel, model='ar1') on func.nii.gz with that design;
#    Pearson correlation of the two t maps over the voxels where prep's is nonzero. Goal >= 0.98.
# f. The same run: prep events mode, default against --ar-order 0, alternating, 3 each; the ratio of the
#    median seconds (prep --json), the model stages' beside it (all but read, realign, coregister, mask and
#    writing). Goal <= 1.5x. The load average is printed beside it.
# A failing simulate, prep, score or peer is reported on stderr, in its part's table and in a final list;
# the script then exits 1. Prints a markdown table per part and a goals table.
set -euo pipefail
source "$(dirname "$0")/script_common.sh"
bench_usage 25 "$@"
bench_build_dir "$1"
seeds=${2:-5} physio=${3:-}
bench_positive seeds
[[ -z $physio || $physio =~ ^[0-9]+([.][0-9]+)?$ ]] || { echo "error: PHYSIO must be a number (% of baseline), got '$physio'" >&2; exit 1; }
exe="$build/cmd/boldcast"
peers="$(cd "$(dirname "$0")" && pwd)/peers"
[[ -x $exe ]] || { echo "error: no $exe: build the boldcast target first" >&2; exit 1; }
/usr/bin/python3 -c 'import nipy, nibabel, numpy, scipy' 2> /dev/null || bench_missing python3-nipy python3-nibabel python3-numpy python3-scipy
tmp=$(mktemp -d "${TMPDIR:-/tmp}/boldcast-inference-bench.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
echo "load before: $(uptime)"
handful=5
physio_args=()
[[ -z $physio ]] || physio_args=(--physio "$physio")

# What the rows read back from prep's JSON, its NIfTI outputs and the truth.
cat > "$tmp/read.py" <<'PY'
import json, math, sys
import numpy as np
import nibabel as nib

def load(path):
    return np.asarray(nib.load(path).dataobj, dtype=np.float32)

cmd = sys.argv[1]
if cmd == "shown":      # SUMMARY.json ACTIVITY.nii [TRUTH.nii.gz]: shown mask source [shown-outside-truth]
    s = json.load(open(sys.argv[2]))
    act = load(sys.argv[3])
    ever = np.any(act != 0, axis=3) if act.ndim == 4 else act != 0
    counted = int(ever.sum())
    if "shown_voxels" in s:
        shown, source = int(s["shown_voxels"]), "json"
        if shown != counted:
            print(f"warning: {sys.argv[2]}: shown_voxels {shown}, but {counted} voxels of {sys.argv[3]} are nonzero at some step",
                  file=sys.stderr)
    else:
        shown, source = counted, "nifti"
    out = [shown, int(s["mask_voxels"]), source]
    if len(sys.argv) > 4:
        truth = load(sys.argv[4])
        if truth.shape[:3] != ever.shape:
            sys.exit(f"{sys.argv[4]}: grid {truth.shape[:3]}, the activity's is {ever.shape}")
        out += [int((ever & (np.abs(truth.reshape(ever.shape)) < 0.5)).sum()), counted]
    print(*out)
elif cmd == "seconds":  # SUMMARY.json: prep's seconds, the model's (every stage but reading, moving, masking and
    s = json.load(open(sys.argv[2]))  # writing: the GLM, whitening and significance, whatever their names) and its stages
    model = [x for x in s["stages"] if x["stage"] not in ("read", "realign", "coregister", "mask", "cleanup_write")]
    print(s["seconds"], sum(x["seconds"] for x in model), ",".join(x["stage"] for x in model) or "-", sep="\t")
elif cmd == "dice":     # SCORE.json
    print(json.load(open(sys.argv[2]))["dice"])
elif cmd == "field":    # JSON KEY
    print(json.load(open(sys.argv[2]))[sys.argv[3]])
elif cmd == "mask":     # T.nii.gz OUT.nii.gz: 1 where the map is nonzero
    img = nib.load(sys.argv[2])
    nib.save(nib.Nifti1Image((load(sys.argv[2]) != 0).astype(np.uint8), img.affine), sys.argv[3])
elif cmd == "corr":     # OURS.nii.gz PEER.nii.gz: Pearson r over our nonzero voxels, their count, the slope of peer on ours
    a, b = load(sys.argv[2]), load(sys.argv[3])
    if a.shape != b.shape:
        sys.exit(f"{sys.argv[3]}: shape {b.shape}, {sys.argv[2]} has {a.shape}")
    m = (a != 0) & np.isfinite(a) & np.isfinite(b)
    x, y = a[m].astype(np.float64), b[m].astype(np.float64)
    if x.size < 3:
        sys.exit(f"{sys.argv[2]}: {x.size} nonzero voxels: too few to correlate")
    print(np.corrcoef(x, y)[0, 1], x.size, np.polyfit(x, y, 1)[0])
PY
rd() { /usr/bin/python3 "$tmp/read.py" "$@"; }

# attempt LABEL STDOUT_FILE COMMAND...: runs COMMAND with its stdout in STDOUT_FILE. On failure it
# reports LABEL, the exit status and the end of stderr (on stderr and in the final list) and returns 1.
: > "$tmp/failures.txt"
attempt() {
  local label=$1 out=$2 rc=0
  shift 2
  "$@" > "$out" 2> "$tmp/stderr" || rc=$?
  ((rc == 0)) && return 0
  local why
  why=$(tail -n 3 "$tmp/stderr" | tr '\n' ' ')
  echo "FAILED: $label (exit $rc): $why" >&2
  printf -- '- %s (exit %d): %s\n' "$label" "$rc" "$why" >> "$tmp/failures.txt"
  return 1
}

# shown_run LABEL DIR NAME [--truth] PREP_ARGS...: prep on DIR's run with --json and --activity-nifti; prints
# "shown mask source" (and, with --truth, "false counted") or "fail".
shown_run() {
  local label=$1 d=$2 name=$3 truth=()
  shift 3
  if [[ ${1:-} == --truth ]]; then truth=("$d/truth.nii.gz"); shift; fi
  local args=(prep --func "$d/func.nii.gz" --events "$d/events.tsv" -o "$d/$name.bcv" --activity-nifti "$d/$name.nii"
              --quiet --json "$@")
  if attempt "$label: boldcast ${args[*]//"$tmp"/TMP}" "$d/$name.json" "$exe" "${args[@]}" &&
     attempt "$label: reading $name.json and $name.nii" "$d/$name.shown" rd shown "$d/$name.json" "$d/$name.nii" "${truth[@]}"; then
    cat "$d/$name.shown"
  else
    echo fail
  fi
  rm -f "$d/$name.nii"
}

# simulated DIR LABEL ARGS...: boldcast simulate -o DIR ARGS..., reported on failure.
simulated() {
  local d=$1 label=$2
  shift 2
  attempt "$label: boldcast simulate -o DIR $*" /dev/null "$exe" simulate -o "$d" "$@"
}

# Parts a and b: null runs.
: > "$tmp/a.tsv"; : > "$tmp/b.tsv"
for rho in 0.2 0.4 0.6; do
  for ((s = 1; s <= seeds; s++)); do
    d=$tmp/null-$rho-$s
    if simulated "$d" "null run, AR(1) $rho, seed $s" --seed "$s" --amp 0 --ar1 "$rho" --drift-1f 1 "${physio_args[@]}"; then
      for mode in events design-free; do
        printf '%s\t%s\t%s\t%s\n' "$rho" "$s" "$mode" "$(shown_run "a, AR(1) $rho, seed $s, $mode" "$d" "a-$mode" --mode "$mode")" >> "$tmp/a.tsv"
      done
      # Context, not a goal: design-free's white-noise rule of before (--ar-order 0).
      printf '%s\t%s\t%s\t%s\n' "$rho" "$s" "design-free-ar0" "$(shown_run "a, AR(1) $rho, seed $s, design-free --ar-order 0" "$d" "a-df0" --mode design-free --ar-order 0)" >> "$tmp/a.tsv"
      printf '%s\t%s\t%s\n' "$rho" "$s" "$(shown_run "b, AR(1) $rho, seed $s" "$d" b --mode events --fdr 0.05)" >> "$tmp/b.tsv"
    else
      for mode in events design-free design-free-ar0; do printf '%s\t%s\t%s\tfail\n' "$rho" "$s" "$mode" >> "$tmp/a.tsv"; done
      printf '%s\t%s\tfail\n' "$rho" "$s" >> "$tmp/b.tsv"
    fi
    rm -rf "$d"
  done
done
echo "load after parts a and b: $(uptime)"

# Parts c and d: activation with AR(1) 0.5 noise. Seed 1's run stays for parts e and f.
: > "$tmp/c.tsv"; : > "$tmp/d.tsv"
dice() {  # LABEL DIR NAME PREP_ARGS...: the Dice of prep's .bcv against the truth, or "fail"
  local label=$1 d=$2 name=$3
  shift 3
  local args=(prep --func "$d/func.nii.gz" --events "$d/events.tsv" -o "$d/$name.bcv" --quiet "$@")
  if attempt "$label: boldcast ${args[*]//"$tmp"/TMP}" /dev/null "$exe" "${args[@]}" &&
     attempt "$label: boldcast score $name.bcv" "$d/$name.score" "$exe" score "$d/$name.bcv" --truth "$d/truth.nii.gz" --events "$d/events.tsv" --json; then
    rd dice "$d/$name.score"
  else
    echo fail
  fi
  rm -f "$d/$name.bcv"
}
active=$tmp/active-1
have_active=0
for ((s = 1; s <= seeds; s++)); do
  d=$tmp/active-$s
  if simulated "$d" "activation, AR(1) 0.5, seed $s" --seed "$s" --ar1 0.5; then
    printf '%s\t%s\t%s\n' "$s" "$(shown_run "c, seed $s" "$d" c --truth --mode events --fdr 0.05)" \
      "$(shown_run "c, seed $s, --fwhm 0" "$d" c0 --truth --mode events --fdr 0.05 --fwhm 0)" >> "$tmp/c.tsv"
    printf '%s\t%s\t%s\t%s\t%s\n' "$s" "$(dice "d, seed $s, events" "$d" ev --mode events)" \
      "$(dice "d, seed $s, events --ar-order 0" "$d" ev0 --mode events --ar-order 0)" \
      "$(dice "d, seed $s, design-free" "$d" df --mode design-free)" \
      "$(dice "d, seed $s, design-free --ar-order 0" "$d" df0 --mode design-free --ar-order 0)" >> "$tmp/d.tsv"
    ((s == 1)) && have_active=1
  else
    printf '%s\tfail\tfail\n' "$s" >> "$tmp/c.tsv"
    printf '%s\tfail\tfail\tfail\tfail\n' "$s" >> "$tmp/d.tsv"
  fi
  ((s == 1)) || rm -rf "$d"
done
echo "load after parts c and d: $(uptime)"

# Part e: the t maps of prep and nipy on the same run and design.
: > "$tmp/e.tsv"
if ((have_active)); then
  d=$active
  if attempt "e: boldcast prep --fwhm 0 --no-realign --stat-out --design-out" "$d/e.json" "$exe" prep --func "$d/func.nii.gz" \
       --events "$d/events.tsv" -o "$d/e.bcv" --quiet --json --mode events --fwhm 0 --no-realign \
       --stat-out "$d/t.nii.gz" --design-out "$d/design.tsv" &&
     attempt "e: the mask of prep's t map" /dev/null rd mask "$d/t.nii.gz" "$d/tmask.nii.gz" &&
     attempt "e: bench/peers/nipy_glm_ar1.py" "$d/nipy.json" /usr/bin/python3 "$peers/nipy_glm_ar1.py" "$d/func.nii.gz" \
       "$d/design.tsv" "$d/nipy_t.nii.gz" --mask "$d/tmask.nii.gz" &&
     attempt "e: correlating the t maps" "$d/corr" rd corr "$d/t.nii.gz" "$d/nipy_t.nii.gz"; then
    # r, voxels, slope; prep's seconds, the model's, its stages; nipy's seconds, volumes; the design's columns
    printf '%s\t%s\t%s\t%s\t%s\n' "$(tr ' ' '\t' < "$d/corr")" "$(rd seconds "$d/e.json")" "$(rd field "$d/nipy.json" seconds)" \
      "$(rd field "$d/nipy.json" volumes)" "$(head -n 1 "$d/design.tsv" | sed 's/\t/, /g')" > "$tmp/e.tsv"
  fi
else
  echo "FAILED: e: no run (seed 1's simulation failed)" >&2
  printf -- '- e: no run (seed 1 of parts c and d failed to simulate)\n' >> "$tmp/failures.txt"
fi

# Part f: speed, AR(1) against OLS on the same run, alternating.
: > "$tmp/f.tsv"
load_f=$(cut -d' ' -f1-3 /proc/loadavg)
if ((have_active)); then
  d=$active
  for ((r = 1; r <= 3; r++)); do
    for variant in ar1 ols; do
      extra=()
      [[ $variant == ols ]] && extra=(--ar-order 0)
      if attempt "f: boldcast prep --mode events ${extra[*]} (repetition $r)" "$d/f.json" "$exe" prep --func "$d/func.nii.gz" \
           --events "$d/events.tsv" -o "$d/f.bcv" --quiet --json --mode events "${extra[@]}"; then
        printf '%s\t%s\t%s\n' "$r" "$variant" "$(rd seconds "$d/f.json")" >> "$tmp/f.tsv"
      else
        printf '%s\t%s\tfail\n' "$r" "$variant" >> "$tmp/f.tsv"
      fi
    done
  done
else
  printf -- '- f: no run (seed 1 of parts c and d failed to simulate)\n' >> "$tmp/failures.txt"
fi
load_f="$load_f before, $(cut -d' ' -f1-3 /proc/loadavg) after"
echo "load after parts e and f: $(uptime)"

/usr/bin/python3 - "$tmp" "$handful" "$load_f" "${physio:-none}" <<'PY'
import math, statistics, sys
tmp, handful, load_f, physio = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
rows = lambda name: [l.rstrip("\n").split("\t") for l in open(f"{tmp}/{name}.tsv") if l.strip()]
met = lambda ok: "met" if ok else "not met"
goals = []

def verdict(values, ok):
    """'met' only when every run gave a value and the values meet the goal."""
    return "not met (failed runs)" if any(v is None for v in values) else met(ok)

print(f"\na. Null runs (--amp 0, --drift-1f 1, --physio {physio}), prep defaults: voxels ever shown / mask voxels"
      "\n   (source: prep --json's shown_voxels, or the voxels nonzero at some step of --activity-nifti)")
print("| AR(1) | seed | mode | shown | mask | fraction | source |\n|---:|---:|---|---:|---:|---:|---|")
a = rows("a")
frac = {}
for rho, s, mode, v in a:
    if v == "fail":
        print(f"| {rho} | {s} | {mode} | failed | | | |")
        frac.setdefault(mode, []).append(None)
        continue
    shown, mask, source = v.split()
    f = int(shown) / int(mask)
    frac.setdefault(mode, []).append(f)
    print(f"| {rho} | {s} | {mode} | {shown} | {mask} | {100 * f:.3f} % | {source} |")
for mode in ("events", "design-free", "design-free-ar0"):
    fs = frac.get(mode, [None])
    if mode == "design-free-ar0":  # context: the rule of before
        good = [f for f in fs if f is not None]
        if good:
            print(f"design-free --ar-order 0 (context): worst {100 * max(good):.3f} %, mean {100 * statistics.mean(good):.3f} % over {len(good)} runs")
        continue
    worst = max((f for f in fs if f is not None), default=float("nan"))
    goals.append((f"null runs, AR(1) 0.2 / 0.4 / 0.6 + 1/f drift, {mode}: voxels ever shown <= 0.1 % of the brain",
                  f"worst {100 * worst:.3f} %, mean {100 * statistics.mean(f for f in fs if f is not None):.3f} % over "
                  f"{sum(f is not None for f in fs)} runs" if not math.isnan(worst) else "no run",
                  verdict(fs, not math.isnan(worst) and worst <= 0.001)))

print("\nb. The null runs, events mode, --fdr 0.05: voxels shown per run")
print("| AR(1) | seed | shown | mask | source |\n|---:|---:|---:|---:|---|")
shownb = []
for rho, s, v in rows("b"):
    if v == "fail":
        print(f"| {rho} | {s} | failed | | |")
        shownb.append(None)
        continue
    shown, mask, source = v.split()
    shownb.append(int(shown))
    print(f"| {rho} | {s} | {shown} | {mask} | {source} |")
got = [x for x in shownb if x is not None]
goals.append((f"--fdr 0.05 on null runs: no run shows more than a handful ({handful}) of voxels",
              f"most {max(got)}, {sum(x > handful for x in got)} of {len(got)} runs above" if got else "no run",
              verdict(shownb, bool(got) and max(got) <= handful)))

print("\nc. Activation (default --amp), --ar1 0.5, events mode, --fdr 0.05: shown voxels where the truth is 0 / shown voxels;"
      "\n   beside it the same with --fwhm 0 (smoothing spreads true activation past the truth's edge, and that counts as false here)")
print("| seed | shown | outside the truth | false-discovery proportion | --fwhm 0: shown | outside | proportion |")
print("|---:|---:|---:|---:|---:|---:|---:|")
fdp, fdp0 = [], []
def proportion(v, into):
    """The cells of one shown_run's line, appending its proportion (None when it failed) to `into`."""
    if v == "fail":
        into.append(None)
        return ["failed", "", ""]
    shown, mask, source, false, counted = v.split()
    p = int(false) / int(counted) if int(counted) else 0.0
    into.append(p)
    return [counted, false, f"{p:.4f}"]
for s, v, v0 in rows("c"):
    print(f"| {s} | " + " | ".join(proportion(v, fdp) + proportion(v0, fdp0)) + " |")
got, got0 = [x for x in fdp if x is not None], [x for x in fdp0 if x is not None]
context = f"; --fwhm 0: mean {statistics.mean(got0):.4f}" if got0 else ""
goals.append(("--fdr 0.05 with activation: false-discovery proportion among shown voxels <= 0.05, mean over seeds",
              (f"mean {statistics.mean(got):.4f} (worst {max(got):.4f})" if got else "no run") + context,
              verdict(fdp, bool(got) and statistics.mean(got) <= 0.05)))

print("\nd. Sensitivity, --ar1 0.5 with activation: Dice against the truth (boldcast score)")
print("| seed | events (AR(1), default) | events, --ar-order 0 (OLS) | design-free (AR(2), default) | design-free, --ar-order 0 |\n|---:|---:|---:|---:|---:|")
dice = {"ev": [], "ev0": [], "df": [], "df0": []}
for s, *v in rows("d"):
    cells = []
    for k, x in zip(("ev", "ev0", "df", "df0"), v):
        dice[k].append(None if x == "fail" else float(x))
        cells.append("failed" if x == "fail" else f"{float(x):.3f}")
    print(f"| {s} | " + " | ".join(cells) + " |")
mean = {k: statistics.mean(x for x in vs if x is not None) if any(x is not None for x in vs) else float("nan") for k, vs in dice.items()}
print("| mean | " + " | ".join("-" if math.isnan(mean[k]) else f"{mean[k]:.3f}" for k in ("ev", "ev0", "df", "df0")) + " |")
goals.append(("sensitivity with AR(1) = 0.5: events-mode Dice >= 0.88", f"mean {mean['ev']:.3f} (OLS {mean['ev0']:.3f})",
              verdict(dice["ev"], mean["ev"] >= 0.88)))
goals.append(("sensitivity with AR(1) = 0.5: design-free Dice >= 0.72", f"mean {mean['df']:.3f} (--ar-order 0 {mean['df0']:.3f})", verdict(dice["df"], mean["df"] >= 0.72)))

print("\ne. prep's t map against nipy's AR(1) GLM (GeneralLinearModel(X).fit(Y, model='ar1', steps=100)) on seed 1's run"
      "\n   (--ar1 0.5), prep events mode --fwhm 0 --no-realign; the same design (prep's --design-out)")
e = rows("e")
if not e:
    print("failed: see the list of failures")
    goals.append(("agreement with nipy's AR(1) GLM t map in the mask: correlation >= 0.98", "failed", "not met (failed run)"))
else:
    r, n, slope, prep_s, model_s, stages, nipy_s, vols, cols = e[0]
    r, n, slope, prep_s, model_s, nipy_s = float(r), int(n), float(slope), float(prep_s), float(model_s), float(nipy_s)
    print("| voxels (prep's t nonzero) | Pearson r | slope nipy / ours | prep | prep's model stages | nipy (fit + contrast) |")
    print("|---:|---:|---:|---:|---:|---:|")
    print(f"| {n} | {r:.4f} | {slope:.3f} | {prep_s:.2f} s | {model_s:.2f} s | {nipy_s:.2f} s |")
    print(f"design: {vols} volumes, columns {cols}; prep's model stages: {stages}")
    goals.append(("agreement with nipy's AR(1) GLM t map in the mask: correlation >= 0.98", f"r = {r:.4f} over {n} voxels", met(r >= 0.98)))

print(f"\nf. Speed: prep events mode, AR(1) (default) against --ar-order 0 (OLS), alternating on seed 1's run; load average {load_f}")
print("| repetition | variant | prep | model stages |\n|---:|---|---:|---:|")
times = {"ar1": [], "ols": []}
for rep, variant, *v in rows("f"):
    if v[0] == "fail":
        print(f"| {rep} | {variant} | failed | |")
        times[variant].append(None)
        continue
    total, stage, stages = float(v[0]), float(v[1]), v[2]
    times[variant].append((total, stage))
    print(f"| {rep} | {variant} | {total:.2f} s | {stage:.2f} s |")
ok = all(times[v] and all(x is not None for x in times[v]) for v in times)
if ok:
    med = {k: (statistics.median(x[0] for x in times[k]), statistics.median(x[1] for x in times[k])) for k in times}
    ratio, stage_ratio = med["ar1"][0] / med["ols"][0], med["ar1"][1] / med["ols"][1]
    print(f"medians: AR(1) {med['ar1'][0]:.2f} s (model stages {med['ar1'][1]:.2f} s), OLS {med['ols'][0]:.2f} s "
          f"(model stages {med['ols'][1]:.2f} s): {ratio:.2f}x, the model stages {stage_ratio:.2f}x; the model stages: {stages}")
    goals.append(("speed: prep in events mode with prewhitening <= 1.5x OLS, side by side in one run",
                  f"{ratio:.2f}x (model stages {stage_ratio:.2f}x), load {load_f}", met(ratio <= 1.5)))
else:
    goals.append(("speed: prep in events mode with prewhitening <= 1.5x OLS, side by side in one run", "failed", "not met (failed runs)"))

print("\nGoals")
print("| goal | measured | |\n|---|---|---|")
for g in goals:
    print("| " + " | ".join(g) + " |")
PY
if [[ -s $tmp/failures.txt ]]; then
  echo
  echo "Failures ($(wc -l < "$tmp/failures.txt")):"
  cat "$tmp/failures.txt"
  exit 1
fi
