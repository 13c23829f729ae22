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
exit $failed
