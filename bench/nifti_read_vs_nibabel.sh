#!/usr/bin/env bash
# Reading NIfTI to float: boldcast (readNifti + toFloat32) vs nibabel
# (nib.load + get_fdata, float32 and float64), same machine, same run.
#
#   bench/nifti_read_vs_nibabel.sh BUILD_DIR [REPS] [ROUNDS]
#
# Builds nothing: BUILD_DIR must hold bench/bench_nifti_read. Generates a
# synthetic int16 4D run (96x96x48x120, ~106 MB) as .nii and .nii.gz in a
# temporary directory, then for each of
#   /usr/share/mricron/templates/ch2better.nii.gz, the 4D .nii.gz, the 4D .nii
# runs ROUNDS rounds (default 2) of REPS timed repetitions (default 4) of
# ours then nibabel's, interleaved, and prints a markdown table of medians
# over all repetitions, with a check that both readers produced the same
# values (a checksum over a strided voxel sample). About 1-2 minutes on 2 cores.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
source "$here/script_common.sh"
bench_usage 14 "$@"
build=$(cd "$1" && pwd)
reps=${2:-4}
rounds=${3:-2}
exe="$build/bench/bench_nifti_read"
py=/usr/bin/python3
template=/usr/share/mricron/templates/ch2better.nii.gz

[[ -x "$exe" ]] || { echo "no $exe: build the bench_nifti_read target first" >&2; exit 1; }
[[ -x "$py" ]] || { echo "no $py (Debian python3 with python3-nibabel)" >&2; exit 1; }
"$py" -c 'import nibabel' 2>/dev/null || { echo "$py cannot import nibabel" >&2; exit 1; }

tmp=$(mktemp -d "${TMPDIR:-/tmp}/boldcast-bench.XXXXXX")
trap 'rm -rf "$tmp"' EXIT

echo "generating the synthetic 4D run in $tmp ..." >&2
"$exe" make_4d "$tmp/run4d" > "$tmp/make_4d.json"
cat "$tmp/make_4d.json" >&2

files=()
[[ -f "$template" ]] && files+=("$template") || echo "note: $template not found, skipped" >&2
files+=("$tmp/run4d.nii.gz" "$tmp/run4d.nii")

i=0
for f in "${files[@]}"; do
  for ((r = 0; r < rounds; r++)); do
    echo "  $(basename "$f"): round $((r + 1))/$rounds: boldcast" >&2
    "$exe" read "$f" "$reps" --warmup 1 > "$tmp/ours_${i}_${r}.json"
    echo "  $(basename "$f"): round $((r + 1))/$rounds: nibabel" >&2
    "$py" "$here/nibabel_read.py" "$f" "$reps" --warmup 1 > "$tmp/nib_${i}_${r}.json"
  done
  i=$((i + 1))
done

"$py" - "$tmp" "$rounds" "${files[@]}" <<'PY'
import json, os, statistics, sys
tmp, rounds, files = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
def load(p):
    with open(p) as f:
        return json.loads(f.read())
print("| file | decompressed MB | ours ms | nibabel float32 ms | nibabel float64 ms "
      "| ratio nibabel/ours (f32) | ratio nibabel/ours (f64) | ours: readNifti + toFloat32 ms | same values |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---|")
for i, f in enumerate(files):
    ours, n32, n64, mb, same, rd, cv = [], [], [], 0.0, True, [], []
    for r in range(rounds):
        o = load(os.path.join(tmp, f"ours_{i}_{r}.json"))
        n = load(os.path.join(tmp, f"nib_{i}_{r}.json"))
        ours += o["times_ms"]
        rd.append(o["read_median_ms"])
        cv.append(o["convert_median_ms"])
        n32 += n["float32_times_ms"]
        n64 += n["float64_times_ms"]
        mb = o["decompressed_mb"]
        # Both sum the same strided sample of voxels (NIfTI order) as float64.
        a, b = float(o["checksum"]), float(n["checksum"])
        same = same and abs(a - b) <= 1e-6 * max(abs(a), abs(b), 1.0)
    mo, m32, m64 = statistics.median(ours), statistics.median(n32), statistics.median(n64)
    verdict = "yes" if same else "NO (checksums differ)"
    name = os.path.basename(f) if not f.startswith(tmp) else "synthetic 4D " + os.path.basename(f)
    print(f"| {name} | {mb:.1f} | {mo:.1f} | {m32:.1f} | {m64:.1f} | {m32 / mo:.2f} | {m64 / mo:.2f} | "
          f"{statistics.median(rd):.1f} + {statistics.median(cv):.1f} | {verdict} |")
print()
print(f"Medians over {rounds} interleaved rounds x {len(ours)//rounds} repetitions each (after 1 warm-up per process); "
      f"{os.cpu_count()} CPUs; page cache warm.")
PY
