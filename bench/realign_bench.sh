#!/usr/bin/env bash
# Realignment and coregistration against nipy, side by side in one run (issue 18's goals).
#
#   bench/realign_bench.sh BUILD_DIR [SEEDS] [hcp]
#
# 1. Realignment: `boldcast simulate --seed S --motion-mm 2 --motion-deg 2` for S = 1..SEEDS
#    (default 3), plus seed 1 at 3 mm / 3 deg. prep on func_raw.nii.gz (--trust-headers
#    --motion-out): the realign stage's seconds from --json at --threads 2 and 1, and with
#    --realign-interp cubic; the RMS error of the table against the truth relative to volume 0.
#    bench/peers/nipy_realign.py on the same file: its seconds and RMS error (goal: >= 20x
#    faster, RMS <= nipy's and <= 0.1 mm / 0.1 deg).
# 2. Dice with and without motion (--trust-headers), design-free and events mode: the still run
#    (--no-realign), the moved raw run without and with realignment, design-free with
#    --motion-regressors 24, and the ceiling: the simulator's realigned func.nii.gz (goal >= 0.9x).
# 3. Coregistration: `simulate --coreg-offset 6,4` for SEEDS seeds; prep --coregister's stage
#    (when prep has one) and bench_coregister (the engine) vs bench/peers/nipy_coregister.py
#    (goal: within 0.5 mm at the grid centre and 0.5 deg).
# 4. With `hcp`: one 104x104x72 x 1200 run with 2 mm / 2 deg, prep with and without realignment
#    (seconds, the realign stage, peak RSS / decompressed functional; goal <= 1.6). No nipy.
# Prints a table per row and a final goals table.
set -euo pipefail
source "$(dirname "$0")/script_common.sh"
bench_usage 20 "$@"
bench_build_dir "$1"
seeds=${2:-3} hcp=${3:-}
bench_positive seeds
[[ -z $hcp || $hcp == hcp ]] || { echo "error: third argument must be 'hcp' or absent, got '$hcp'" >&2; exit 1; }
exe="$build/cmd/boldcast"
coreg="$build/bench/bench_coregister"
peers="$(cd "$(dirname "$0")" && pwd)/peers"
for f in "$exe" "$coreg"; do
  [[ -x $f ]] || { echo "error: no $f: build the boldcast and bench_coregister targets first" >&2; exit 1; }
done
/usr/bin/python3 -c 'import nipy, nibabel' 2> /dev/null || bench_missing python3-nipy python3-nibabel
tmp=$(mktemp -d "${TMPDIR:-/tmp}/boldcast-realign-bench.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
echo "load before: $(uptime)"

# What the rows read back from JSON and TSV files.
cat > "$tmp/read.py" <<'PY'
import json, math, sys

def stage(summary, name):
    return next((s["seconds"] for s in summary["stages"] if s["stage"] == name), float("nan"))

def table(path):
    lines = [l.rstrip("\n").split("\t") for l in open(path)]
    head = lines[0]
    return [[float(r[head.index(k)]) for k in ("trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z")] for r in lines[1:]]

def rms(est, truth, shift):
    """RMS of est (minus its volume 0 when shift) against truth minus its volume 0: mm, degrees."""
    z, e0 = truth[0], est[0] if shift else [0.0] * 6
    st = sr = 0.0
    for e, a in zip(est, truth):
        d = [(e[k] - e0[k]) - (a[k] - z[k]) for k in range(6)]
        st += sum(x * x for x in d[:3]); sr += sum(x * x for x in d[3:])
    n = 3.0 * len(est)
    return math.sqrt(st / n), math.degrees(math.sqrt(sr / n))

cmd = sys.argv[1]
if cmd == "stage":      # SUMMARY.json NAME: the stage's seconds
    print(stage(json.load(open(sys.argv[2])), sys.argv[3]))
elif cmd == "rms":      # MOTION.tsv SIMULATION.json: our table's RMS, as the tests, then both relative to volume 0
    p = json.load(open(sys.argv[3]))["motion"]["parameters"]
    truth = list(zip(*(p[k] for k in ("trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z"))))
    est = table(sys.argv[2])
    if len(est) != len(truth):
        sys.exit(f"{sys.argv[2]}: {len(est)} rows, the truth has {len(truth)}")
    print(*rms(est, truth, False), *rms(est, truth, True))
elif cmd == "field":    # JSON KEY: a top-level number
    print(json.load(open(sys.argv[2]))[sys.argv[3]])
elif cmd == "memory":   # SUMMARY.json: seconds, realign stage, peak RSS GiB, its ratio to the functional's bytes
    s = json.load(open(sys.argv[2]))
    print(s["seconds"], stage(s, "realign"), s["peak_rss_bytes"] / 2**30, s["peak_rss_bytes"] / s["functional_bytes"])
elif cmd == "coreg":    # SUMMARY.json SIMULATION.json: prep's coregister stage seconds and error (mm, deg), nan without the stage
    import numpy as np
    s, truth = json.load(open(sys.argv[2])), json.load(open(sys.argv[3]))["coregistration"]
    t, rec = stage(s, "coregister"), s.get("coregister")
    if math.isnan(t) or not rec:
        print("nan nan nan")
        sys.exit()
    C_est = np.array(rec["affine"]) @ np.linalg.inv(np.array(rec["affine_headers"]))  # the corrected affine is C * the header's
    c = np.array(truth["centre_mm"])
    a = [truth[k] for k in ("rot_x", "rot_y", "rot_z")]
    R = np.eye(3)
    for axis in (0, 1, 2):  # R = Rz Ry Rx
        i, j = (axis + 1) % 3, (axis + 2) % 3
        A = np.eye(3)
        A[i, i], A[i, j], A[j, i], A[j, j] = math.cos(a[axis]), -math.sin(a[axis]), math.sin(a[axis]), math.cos(a[axis])
        R = A @ R
    C_true = np.eye(4)
    C_true[:3, :3], C_true[:3, 3] = R, c + np.array([truth[k] for k in ("trans_x", "trans_y", "trans_z")]) - R @ c
    D = np.linalg.inv(C_est) @ C_true
    print(t, np.linalg.norm(D[:3, :3] @ c + D[:3, 3] - c), math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(D[:3, :3]) - 1) / 2)))))
PY
rd() { /usr/bin/python3 "$tmp/read.py" "$@"; }

# Row 1: realignment speed and accuracy.
: > "$tmp/realign.tsv"
realign_row() {  # SEED MM DEG
  local s=$1 mm=$2 deg=$3 d=$tmp/r$1-$2 t2 t1 tc
  "$exe" simulate -o "$d" --seed "$s" --motion-mm "$mm" --motion-deg "$deg" > /dev/null
  local base=(prep --func "$d/func_raw.nii.gz" --struct "$d/struct.nii.gz" --trust-headers --quiet --json)
  "$exe" "${base[@]}" -o "$d/t2.bcv" --threads 2 --motion-out "$d/linear.tsv" > "$d/t2.json"
  "$exe" "${base[@]}" -o "$d/t1.bcv" --threads 1 > "$d/t1.json"
  "$exe" "${base[@]}" -o "$d/tc.bcv" --threads 2 --realign-interp cubic --motion-out "$d/cubic.tsv" > "$d/tc.json"
  /usr/bin/python3 "$peers/nipy_realign.py" "$d/func_raw.nii.gz" "$d/nipy.tsv" --truth "$d/simulation.json" > "$d/nipy.json"
  t2=$(rd stage "$d/t2.json" realign) t1=$(rd stage "$d/t1.json" realign) tc=$(rd stage "$d/tc.json" realign)
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$s" "$mm" "$deg" "$t2" "$t1" "$(rd rms "$d/linear.tsv" "$d/simulation.json")" \
    "$tc" "$(rd rms "$d/cubic.tsv" "$d/simulation.json")" \
    "$(rd field "$d/nipy.json" seconds)" "$(rd field "$d/nipy.json" rms_mm)" "$(rd field "$d/nipy.json" rms_deg)" >> "$tmp/realign.tsv"
  rm -rf "$d"
}
for ((s = 1; s <= seeds; s++)); do realign_row "$s" 2 2; done
realign_row 1 3 3
echo "load after row 1: $(uptime)"

# Row 2: Dice with motion vs without.
: > "$tmp/dice.tsv"
dice() {  # FOLDER-OF-TRUTH, label, prep args...
  local truth=$1 label=$2
  shift 2
  "$exe" prep --struct "$truth/struct.nii.gz" --events "$truth/events.tsv" --trust-headers -o "$tmp/$label.bcv" --quiet "$@"
  "$exe" score "$tmp/$label.bcv" --truth "$truth/truth.nii.gz" --events "$truth/events.tsv" --json |
    /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["dice"])'
}
for ((s = 1; s <= seeds; s++)); do
  "$exe" simulate -o "$tmp/still" --seed "$s" > /dev/null
  "$exe" simulate -o "$tmp/moved" --seed "$s" --motion-mm 2 --motion-deg 2 > /dev/null
  for mode in design-free events; do
    d0=$(dice "$tmp/still" still --mode "$mode" --func "$tmp/still/func.nii.gz" --no-realign)
    d1=$(dice "$tmp/still" raw --mode "$mode" --func "$tmp/moved/func_raw.nii.gz" --no-realign)
    d2=$(dice "$tmp/still" realigned --mode "$mode" --func "$tmp/moved/func_raw.nii.gz")
    dc=$(dice "$tmp/still" ceiling --mode "$mode" --func "$tmp/moved/func.nii.gz" --no-realign)
    if [[ $mode == design-free ]]; then
      d24=$(dice "$tmp/still" m24 --mode "$mode" --func "$tmp/moved/func_raw.nii.gz" --motion-regressors 24)
    else
      d24=nan
    fi
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$s" "$mode" "$d0" "$d1" "$d2" "$d24" "$dc" >> "$tmp/dice.tsv"
  done
  rm -rf "$tmp/still" "$tmp/moved"
done
echo "load after row 2: $(uptime)"

# Row 3: coregistration of a 6 mm / 4 deg func -> struct offset.
: > "$tmp/coreg.tsv"
for ((s = 1; s <= seeds; s++)); do
  d=$tmp/c$s
  "$exe" simulate -o "$d" --seed "$s" --coreg-offset 6,4 > /dev/null
  "$coreg" "$d" 3 > "$d/ours.json"
  # scipy's Powell reports each run on stderr: kept out of the tables unless the peer fails
  /usr/bin/python3 "$peers/nipy_coregister.py" "$d" > "$d/nipy.json" 2> "$d/nipy.log" || { cat "$d/nipy.log" >&2; exit 1; }
  "$exe" prep --func "$d/func.nii.gz" --struct "$d/struct.nii.gz" --coregister --no-realign -o "$d/out.bcv" --quiet --json > "$d/prep.json"
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$s" "$(rd field "$d/ours.json" seconds)" "$(rd field "$d/ours.json" error_mm)" \
    "$(rd field "$d/ours.json" error_deg)" "$(rd field "$d/nipy.json" seconds)" "$(rd field "$d/nipy.json" error_mm)" \
    "$(rd field "$d/nipy.json" error_deg)" "$(rd coreg "$d/prep.json" "$d/simulation.json")" >> "$tmp/coreg.tsv"
  rm -rf "$d"
done
echo "load after row 3: $(uptime)"

# Row 4: HCP scale, once.
: > "$tmp/hcp.tsv"
if [[ $hcp == hcp ]]; then
  d=$tmp/hcp
  t0=$(date +%s.%N)
  "$exe" simulate --size hcp -o "$d" --motion-mm 2 --motion-deg 2 > /dev/null
  printf 'simulated the HCP-scale run in %.1f s\n' "$(echo "$(date +%s.%N) - $t0" | bc -l)"
  for r in realign no-realign; do
    "$exe" prep --func "$d/func_raw.nii.gz" --struct "$d/struct.nii.gz" --trust-headers "--$r" -o "$d/out.bcv" --quiet --json > "$d/$r.json"
    rm -f "$d/out.bcv"
    printf '%s\t%s\n' "$r" "$(rd memory "$d/$r.json")" >> "$tmp/hcp.tsv"
  done
  rm -rf "$d"
  echo "load after row 4: $(uptime)"
fi

/usr/bin/python3 - "$tmp/realign.tsv" "$tmp/dice.tsv" "$tmp/coreg.tsv" "$tmp/hcp.tsv" <<'PY'
import math, statistics, sys
num = lambda x: float(x)
realign = [l.rstrip("\n").split("\t") for l in open(sys.argv[1])]
dice = [l.rstrip("\n").split("\t") for l in open(sys.argv[2])]
coreg = [l.rstrip("\n").split("\t") for l in open(sys.argv[3])]
hcp = [l.rstrip("\n").split("\t") for l in open(sys.argv[4])]

print("\n1. Realignment, seed-size runs (64x64x24 x 126): the realign stage's seconds; RMS error (mm / deg) against the"
      "\n   truth relative to volume 0; 'rel. v0' subtracts each table's volume 0 first, as nipy_realign.py does")
print("| seed | motion | ours 2 thr | ours 1 thr | ours RMS | ours RMS rel. v0 | cubic 2 thr | cubic RMS | nipy | nipy RMS rel. v0 | nipy / ours |")
print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for r in realign:
    s, mm, deg = r[0], r[1], r[2]
    t2, t1 = num(r[3]), num(r[4])
    lin = list(map(num, r[5].split()))
    tc = num(r[6])
    cub = list(map(num, r[7].split()))
    tn, nm, nd = num(r[8]), num(r[9]), num(r[10])
    print(f"| {s} | {mm} mm / {deg} deg | {t2:.2f} s | {t1:.2f} s | {lin[0]:.3f} / {lin[1]:.3f} | {lin[2]:.3f} / {lin[3]:.3f} "
          f"| {tc:.2f} s | {cub[0]:.3f} / {cub[1]:.3f} | {tn:.1f} s | {nm:.3f} / {nd:.3f} | {tn / t2:.0f}x |")

print("\n2. Dice against the truth (--trust-headers; still: the run without motion, --no-realign; raw: the moved run,"
      "\n   --no-realign; realigned: the moved run, default; m24: realigned with --motion-regressors 24; ceiling: the"
      "\n   simulator's realigned func.nii.gz, --no-realign)")
ratios = {}
for mode in ("design-free", "events"):
    rows = [r for r in dice if r[1] == mode]
    cols = ["still", "raw", "realigned"] + (["m24"] if mode == "design-free" else []) + ["ceiling"]
    idx = {"still": 2, "raw": 3, "realigned": 4, "m24": 5, "ceiling": 6}
    print(f"\n{mode} mode")
    print("| seed | " + " | ".join(cols) + " | realigned / still |")
    print("|---:|" + "---:|" * (len(cols) + 1))
    for r in rows:
        print(f"| {r[0]} | " + " | ".join(f"{num(r[idx[c]]):.3f}" for c in cols) + f" | {num(r[4]) / num(r[2]):.3f} |")
    m = {c: statistics.mean(num(r[idx[c]]) for r in rows) for c in cols}
    ratios[mode] = m["realigned"] / m["still"]
    print("| mean | " + " | ".join(f"{m[c]:.3f}" for c in cols) + f" | {ratios[mode]:.3f} |")
    print(f"{mode}: mean realigned / still {ratios[mode]:.3f}, raw / still {m['raw'] / m['still']:.3f}, "
          f"ceiling / still {m['ceiling'] / m['still']:.3f}" + (f", m24 / still {m['m24'] / m['still']:.3f}" if "m24" in m else ""))

print("\n3. Coregistration of a 6 mm / 4 deg func -> struct offset (error: the grid centre's displacement, mm, and the"
      "\n   rotation angle of C_est^-1 C_true, deg); engine = bench_coregister (coregisterRigid, median of 3);"
      "\n   prep = prep --coregister --no-realign, its coregister stage and the record's affines ('-': prep has no such stage)")
print("| seed | prep | prep error | engine | engine error | nipy | nipy error |\n|---:|---:|---:|---:|---:|---:|---:|")
prep = [list(map(num, r[7].split())) for r in coreg]
for r, p in zip(coreg, prep):
    ps = "- | -" if math.isnan(p[0]) else f"{p[0]:.2f} s | {p[1]:.3f} mm / {p[2]:.3f} deg"
    print(f"| {r[0]} | {ps} | {num(r[1]):.2f} s | {num(r[2]):.3f} mm / {num(r[3]):.3f} deg | {num(r[4]):.2f} s "
          f"| {num(r[5]):.3f} mm / {num(r[6]):.3f} deg |")

if hcp:
    print("\n4. HCP-scale run (104x104x72 x 1200, 2 mm / 2 deg), prep --trust-headers (nipy not run)")
    print("| prep | seconds | realign stage | peak RSS | RSS / functional (goal <= 1.6) |\n|---|---:|---:|---:|---:|")
    for r in hcp:
        v = list(map(num, r[1].split()))
        st = "-" if math.isnan(v[1]) else f"{v[1]:.1f} s"
        print(f"| --{r[0]} | {v[0]:.1f} s | {st} | {v[2]:.2f} GiB | {v[3]:.2f} |")

print("\nGoals")
print("| goal | measured | |\n|---|---|---|")
met = lambda ok: "met" if ok else "not met"
ratio = min(num(r[8]) / num(r[3]) for r in realign)
print(f"| realignment >= 20x faster than nipy (seed size, 2 threads) | slowest ratio {ratio:.0f}x | {met(ratio >= 20)} |")
worst = [max(list(map(num, r[5].split()))[i] for r in realign) for i in range(4)]
print(f"| RMS <= 0.1 mm and 0.1 deg up to 3 mm / 3 deg | worst {worst[0]:.3f} mm / {worst[1]:.3f} deg | "
      f"{met(worst[0] <= 0.1 and worst[1] <= 0.1)} |")
better = [list(map(num, r[5].split()))[2] <= num(r[9]) and list(map(num, r[5].split()))[3] <= num(r[10]) for r in realign]
print(f"| RMS <= nipy's on the same runs (both rel. v0) | {sum(better)} of {len(better)} runs | {met(all(better))} |")
viaPrep = not any(math.isnan(p[0]) for p in prep)
ce = [max(p[1] for p in prep), max(p[2] for p in prep)] if viaPrep else [max(num(r[2]) for r in coreg), max(num(r[3]) for r in coreg)]
print(f"| coregistration within 0.5 mm / 0.5 deg ({'prep --coregister' if viaPrep else 'the engine: prep has no coregister stage'}) "
      f"| worst {ce[0]:.3f} mm / {ce[1]:.3f} deg | {met(ce[0] <= 0.5 and ce[1] <= 0.5)} |")
for mode in ("design-free", "events"):
    print(f"| Dice with motion >= 0.9x without, {mode} | {ratios[mode]:.3f}x | {met(ratios[mode] >= 0.9)} |")
if hcp:
    v = list(map(num, next(r for r in hcp if r[0] == "realign")[1].split()))
    print(f"| HCP-scale realigned within prep's memory bound (RSS / functional <= 1.6) | {v[3]:.2f}, realign {v[1]:.1f} s of {v[0]:.1f} s "
          f"| {met(v[3] <= 1.6)} |")
PY
