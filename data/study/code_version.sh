#!/usr/bin/env bash
# The code version a shipped policy's sidecar records: the commit, with "-dirty" when the code
# the binary is built from (src/, Cargo.toml, Cargo.lock) differs from it. The ship scripts'
# own outputs (policies/, tables) and docs do not make it dirty: one ship step writes policies
# before the next starts.
set -euo pipefail
cd "$(dirname "$0")/../.."
echo "$(git rev-parse --short HEAD)$(git diff --quiet HEAD -- src Cargo.toml Cargo.lock || echo -dirty)"
