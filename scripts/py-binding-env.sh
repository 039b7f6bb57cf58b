#!/usr/bin/env bash
# Makes (once) a virtualenv for the Python package from PyPI and prints its directory.
#   scripts/py-binding-env.sh [--existing] [SET]
# SET names a pinned requirements file in python/:
#   test   (default) requirements-test.txt: maturin, numpy, Gymnasium, PettingZoo, pytest; what
#          python/tests needs to build the binding and run (tests/it/python_binding.rs).
#   sb3    requirements-sb3.txt: test plus Stable-Baselines3 and torch (several GB) for the SB3
#          smoke test and python/examples.
#   peers  requirements-peers.txt: test plus MPE2 and its dependencies, the peer that
#          benches/python_steps.py measures against.
# Each venv is cached outside the checkout, keyed by the set and its requirements' hash, so a clean
# clone (CI) reuses it: $EVASION_PY_VENV if set (one venv for whichever sets are asked for), else
# ${XDG_CACHE_HOME:-~/.cache}/evasion/py-SET-<hash>. Safe to re-run; quiet unless it installs.
# Needs python3 (>= 3.10) with the venv module and PyPI access. With --existing it installs
# nothing: it prints the venv if it is already made for the current requirements, else fails.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
existing=0
if [ "${1:-}" = --existing ]; then existing=1; shift; fi
set="${1:-test}"
case "$set" in
    test | sb3 | peers) ;;
    *) echo "py-binding-env.sh: unknown set '$set' (test, sb3 or peers)" >&2; exit 2 ;;
esac
req="$root/python/requirements-$set.txt"
# The set's own file and the light set it includes with -r: a change to either makes a new venv.
hash="$(cat "$req" "$root/python/requirements-test.txt" | sha256sum | cut -c1-12)"
venv="${EVASION_PY_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/evasion/py-$set-$hash}"
python="${PYTHON:-python3}"
if [ "$(cat "$venv/.requirements-$set-hash" 2>/dev/null)" != "$hash" ]; then
    if [ "$existing" = 1 ]; then
        echo "py-binding-env.sh: no '$set' venv at $venv (scripts/py-binding-env.sh $set makes it)" >&2
        exit 1
    fi
    mkdir -p "$(dirname "$venv")"
    [ -x "$venv/bin/python" ] || "$python" -m venv "$venv" >&2
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req" >&2
    echo "$hash" > "$venv/.requirements-$set-hash"
fi
echo "$venv"
