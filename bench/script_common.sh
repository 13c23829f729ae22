# What the bench scripts share; sourced by them, not run.

# With no arguments, prints the script's header comment (lines 2 to $1) as its usage
# and exits 2. Call as: bench_usage LAST_LINE "$@"
bench_usage() {
  local last=$1
  shift
  if [[ $# -lt 1 ]]; then
    sed -n "2,${last}p" "$0" | sed 's/^# \{0,1\}//'
    exit 2
  fi
}

# Sets `build` to the absolute path of the directory $1, or exits naming it.
bench_build_dir() {
  [[ -d "$1" ]] || { echo "error: BUILD_DIR '$1' is not a directory" >&2; exit 1; }
  build=$(cd "$1" && pwd)
}

# Exits naming the first of the variables (given by name) whose value is not a positive integer.
bench_positive() {
  local v
  for v in "$@"; do
    [[ "${!v}" =~ ^[1-9][0-9]*$ ]] || { echo "error: $v must be a positive integer, got '${!v}'" >&2; exit 1; }
  done
}

# Exits with the apt-get line for the Debian packages given, when any is.
bench_missing() {
  if [[ $# -gt 0 ]]; then
    echo "error: missing $*; install with: apt-get install -y $*" >&2
    exit 1
  fi
}

# The executables and the demo's files the player benches compare (after ./run demo).
bench_need_demo() {  # DEMO_DIR EXECUTABLE...
  local demo=$1 f
  shift
  for f in "$@"; do
    [[ -x "$f" ]] || { echo "error: no $f: build boldcast and boldcast-player first (./run build)" >&2; exit 1; }
  done
  for f in "$demo/run.bcv" "$demo/sim/struct.nii.gz" "$demo/activity.nii.gz"; do
    [[ -f "$f" ]] || { echo "error: $f not found: run ./run demo first" >&2; exit 1; }
  done
}
