#!/usr/bin/env bash
# Creates .venv in the repository with the pinned Python packages that tests/mcap_read.py
# and tests/mcap_rosbags.py need (Foxglove's mcap reader and its ROS 2 CDR decoder; rosbags with
# its ROS 2 Humble typestore), and the rosbags-convert of tests/it/rviz_ros1.rs.
# tests/it/mcap_python.rs uses .venv/bin/python when it exists (or $EVASION_PYTHON), and runs this
# script again when that venv lacks a package. Safe to re-run.
# Needs python3 with the venv module and pip access to PyPI.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
python="${PYTHON:-python3}"
# One at a time: tests/it/mcap_python.rs and tests/it/rviz_ros1.rs may both ask for the venv at once.
exec 9<"${BASH_SOURCE[0]}"
flock 9
if [ ! -x "$root/.venv/bin/python" ]; then
    "$python" -m venv "$root/.venv"
fi
"$root/.venv/bin/python" -m pip install --quiet --disable-pip-version-check \
    -r "$root/tests/mcap_requirements.txt"
"$root/.venv/bin/python" -c 'import mcap, mcap_ros2.reader, rosbags.rosbag2, rosbags.typesys
from importlib.metadata import version
print("py-test-env: ok: mcap", mcap.__version__, "rosbags", version("rosbags"))'
