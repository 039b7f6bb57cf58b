#!/usr/bin/env bash
# Ships every policy once (data/study/ship.py, whose header says what each learner trains and
# how its budget was chosen):
#
#   data/study/ship.sh                  # from nothing: about 4 h on 2 cores
#   FRESH=learners data/study/ship.sh   # the learners from nothing, the distilled students kept
#   FRESH=0 data/study/ship.sh          # reuse every run folder whose key matches
set -euo pipefail
cd "$(dirname "$0")/../.."
exec python3 data/study/ship.py --fresh "${FRESH:-1}" "$@"
