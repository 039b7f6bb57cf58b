#!/usr/bin/env bash
# A new user's first `cargo test`, timed by part (docs/performance.md, "The test command"): a
# fresh clone of COMMIT in a scratch folder with empty cargo and Python caches (CARGO_HOME and
# XDG_CACHE_HOME of its own, so crates and PyPI packages are downloaded again), then
#   fetch    cargo fetch --locked
#   compile  cargo test --locked --no-run --timings (target/cargo-timings/ has the crates' times)
#   Python   cargo test --locked --test it python_binding (the venv made from PyPI, the extension
#            built, pytest)
#   test run cargo test --locked (everything, the Python venv now cached)
# and the downloads' sizes. Run it with nothing else on the machine.
#
#   benches/cold_test.sh [COMMIT] [SCRATCH]     # default HEAD, /tmp/evasion-cold; about 20 min
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
commit=$(git -C "$repo" rev-parse "${1:-HEAD}")
scratch=${2:-/tmp/evasion-cold}
rm -rf "$scratch"
mkdir -p "$scratch"
git clone -q "$repo" "$scratch/src"
cd "$scratch/src"
git checkout -q "$commit"
export CARGO_HOME=$scratch/cargo-home XDG_CACHE_HOME=$scratch/cache
timed() { # label command...
  local label=$1 start end
  shift
  start=$(date +%s.%N)
  "$@" > "$scratch/$label.log" 2>&1 || { echo "$label failed (see $scratch/$label.log)" >&2; exit 1; }
  end=$(date +%s.%N)
  python3 -c 'import sys; print("| %s | %.0f s |" % (sys.argv[1], float(sys.argv[3]) - float(sys.argv[2])))' "$label" "$start" "$end"
}
echo "| part ($(git log -1 --format=%h), $(nproc) cores) | wall time |"
echo "|---|---|"
timed fetch cargo fetch --locked
timed compile cargo test --locked --no-run --timings
timed python cargo test --locked --test it python_binding
timed test-run cargo test --locked
echo
echo "downloads: crates $(du -sh "$CARGO_HOME/registry/cache" | cut -f1), PyPI and its venv $(du -sh "$XDG_CACHE_HOME" | cut -f1)"
