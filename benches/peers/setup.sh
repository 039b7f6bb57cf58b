#!/usr/bin/env bash
# Creates benches/peers/.venv and installs the pinned peer packages from PyPI (about 6 GB, most of it
# torch's CUDA runtime wheels; a CPU-only torch is not on PyPI for x86_64 Linux).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
python=${PYTHON:-python3}
[ -x "$here/.venv/bin/python" ] || "$python" -m venv "$here/.venv"
"$here/.venv/bin/python" -m pip install --upgrade pip
"$here/.venv/bin/python" -m pip install -r "$here/requirements.txt"
"$here/.venv/bin/python" -c "import numpy, mpe2, jax, torch, stable_baselines3, gymnasium; print('peers ready:', 'jax', jax.__version__, 'torch', torch.__version__)"
