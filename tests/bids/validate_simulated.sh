#!/usr/bin/env bash
# CTest: bids-validator reports no errors on the datasets `boldcast simulate --bids` writes
# (one session; two sessions; with the fMRIPrep derivatives and motion). It skips (77)
# with the reason when bids-validator or node is not installed.
# Arguments: the boldcast executable, the source tree, a scratch directory.
set -euo pipefail
exe=$1 src=$2 scratch=$3

validator=""
for candidate in "${BIDS_VALIDATOR:-}" "$src/tests/bids/node_modules/.bin/bids-validator" \
                 "$src/web/node_modules/.bin/bids-validator" "$(command -v bids-validator || true)"; do
  if [ -n "$candidate" ] && [ -x "$candidate" ]; then validator=$candidate; break; fi
done
if [ -z "$validator" ]; then
  echo "skipped: bids-validator is not installed (cd tests/bids && npm ci, which ./run test does; or set BIDS_VALIDATOR)"
  exit 77
fi
if ! command -v node > /dev/null; then
  echo "skipped: node is not installed (bids-validator runs on it)"
  exit 77
fi
echo "bids-validator: $validator ($("$validator" --version 2>/dev/null || echo "version unknown"))"

rm -rf "$scratch"
mkdir -p "$scratch"
failed=0
check() {  # name, simulate flags...
  local name=$1; shift
  "$exe" simulate --bids "$scratch/$name" "$@" > /dev/null
  # The validator's exit code says only that something was found; its JSON says what.
  "$validator" "$scratch/$name" --json > "$scratch/$name.json" 2> "$scratch/$name.stderr" || true
  if ! node -e '
    const fs = require("fs");
    const [file, name] = process.argv.slice(1);
    let report;
    try { report = JSON.parse(fs.readFileSync(file, "utf8")); } catch (e) { console.log(name + ": no JSON report: " + e.message); process.exit(2); }
    const { errors, warnings } = report.issues;
    for (const i of errors) console.log(name + ": error " + i.key + ": " + i.reason + " " + i.files.slice(0, 3).map(f => f.file ? f.file.relativePath : "").join(" "));
    console.log(name + ": " + errors.length + " errors, " + warnings.length + " warnings (" + warnings.map(w => w.key).join(", ") + ")");
    process.exit(errors.length ? 1 : 0);
  ' "$scratch/$name.json" "$name"; then
    cat "$scratch/$name.stderr"
    failed=1
  fi
}
check one-session --subjects 2
check two-sessions --subjects 2 --sessions 2
check fmriprep --subjects 2 --fmriprep --motion-mm 2 --motion-deg 2

# boldcast bids's output where BIDS Apps put it, BIDS_DIR/derivatives/boldcast, the app
# running this validator on its input first. The raw dataset with it in place still passes.
# The output alone: 1.15 (npm's only bids-validator) has no derivatives rules, so it reports
# the derivative-only names (desc-, space-) as NOT_INCLUDED and the subjects as holding
# no raw data; anything else it finds is ours to fix.
ds=$scratch/one-session
if ! BOLDCAST_BIDS_VALIDATOR=$validator "$exe" bids "$ds" "$ds/derivatives/boldcast" participant --no-vdb \
     > "$scratch/app.log" 2>&1; then
  cat "$scratch/app.log"; failed=1
fi
"$validator" "$ds" --json > "$scratch/with-output.json" 2> /dev/null || true
"$validator" "$ds/derivatives/boldcast" --json > "$scratch/output-alone.json" 2> /dev/null || true
if ! node -e '
  const fs = require("fs");
  const [withOutput, alone] = process.argv.slice(1).map(f => JSON.parse(fs.readFileSync(f, "utf8")).issues);
  let bad = 0;
  for (const i of withOutput.errors) { console.log("raw + derivatives: error " + i.key + ": " + i.reason); bad++; }
  const known = new Set(["NOT_INCLUDED", "NO_VALID_DATA_FOUND_FOR_SUBJECT"]);
  for (const i of alone.errors) {
    const files = i.files.map(f => f.file ? f.file.relativePath : "");
    const derivativeOnly = files.every(f => f === "" || /_desc-(activity_bold\.(nii\.gz|json)|confounds_timeseries\.tsv)$/.test(f) || /^\/sub-[^/]+$/.test(f));
    if (!known.has(i.key) || !derivativeOnly) { console.log("output alone: error " + i.key + ": " + i.reason + " " + files.slice(0, 3).join(" ")); bad++; }
  }
  console.log("raw + derivatives/boldcast: " + withOutput.errors.length + " errors; output alone: " +
              alone.errors.map(i => i.key).join(", ") + " on derivative-only names, nothing else");
  process.exit(bad ? 1 : 0);
' "$scratch/with-output.json" "$scratch/output-alone.json"; then
  failed=1
fi
exit $failed
