#!/usr/bin/env bash
# The code version a shipped policy's sidecar records: the commit, with "-dirty" when the code
# the binary is built from (src/, Cargo.toml, Cargo.lock) differs from it. The ship's own outputs
# (policies/, tables) and docs do not make it dirty: one ship step writes policies before the
# next starts.
#
#   data/study/code_version.sh            # e.g. 460d4a5, or 460d4a5-dirty
#   data/study/code_version.sh --digest   # the sha256 of that code's content, commit or not
#
# The digest is what data/study/ship.py keys a run on: it covers the uncommitted and untracked
# (not ignored) files of the same paths, and stays the same across commits that leave them alone.
set -euo pipefail
cd "$(dirname "$0")/../.."
paths=(src Cargo.toml Cargo.lock)
case "${1:-}" in
  "") echo "$(git rev-parse --short HEAD)$(git diff --quiet HEAD -- "${paths[@]}" || echo -dirty)" ;;
  --digest)
    # Each present file's path and content hash, in a fixed order (a deleted tracked file is absent).
    git ls-files -z --cached --others --exclude-standard -- "${paths[@]}" | sort -zu |
      while IFS= read -r -d '' f; do if [ -f "$f" ]; then sha256sum -- "$f"; fi; done | sha256sum | cut -d' ' -f1 ;;
  *) echo "code_version.sh: unknown argument '$1' (none, or --digest)" >&2; exit 2 ;;
esac
