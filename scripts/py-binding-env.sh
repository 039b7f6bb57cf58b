#!/usr/bin/env bash
# Makes (once) the virtualenv the Python package is built and tested in, from PyPI with the pinned
# python/requirements-dev.txt, and prints its directory. The venv is cached outside the checkout,
# keyed by the requirements' hash, so a clean clone (CI) reuses it: $EVASION_PY_VENV if set, else
# ~/.cache/evasion/py-<hash>. Safe to re-run; quiet unless it installs.
# Needs python3 (>= 3.10) with the venv module and PyPI access.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
req="$root/python/requirements-dev.txt"
hash="$(sha256sum "$req" | cut -c1-12)"
venv="${EVASION_PY_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/evasion/py-$hash}"
python="${PYTHON:-python3}"
if [ "$(cat "$venv/.requirements-hash" 2>/dev/null)" != "$hash" ]; then
    mkdir -p "$(dirname "$venv")"
    [ -x "$venv/bin/python" ] || "$python" -m venv "$venv" >&2
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req" >&2
    echo "$hash" > "$venv/.requirements-hash"
fi
echo "$venv"
