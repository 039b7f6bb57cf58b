#!/usr/bin/env bash
# Behaviour digests of a build: short training runs of every learner (both presets, both
# regimes, a k-means Q-table, a warm-started PQN) and greedy evaluations of every shipped policy,
# one line each, so that a change meant to leave behaviour alone can be checked by diff:
#
#   scripts/behaviour-digests.sh OLD_BINARY /tmp/old > old.txt
#   scripts/behaviour-digests.sh target/release/evasion /tmp/new > new.txt && diff old.txt new.txt
#
set -euo pipefail
bin=$(realpath "$1") out=$(realpath -m "$2")
rm -rf "$out"; mkdir -p "$out"
cd "$(dirname "$0")/.."
for sc in slow-3 fast-3; do
  for a in qtable dqn pqn; do
    for preset in paper tuned; do
      d=$out/$sc-$a-$preset
      $bin train --scenario $sc --agent $a --preset $preset --seed 3 --steps 60000 --checkpoint-every 20000 --out $d --quiet >/dev/null
      echo "$sc $a $preset policy $(sha256sum < $d/policy.bin | cut -c1-16) metrics $(cut -d, -f1-8 $d/metrics.csv | sha256sum | cut -c1-16)"
    done
  done
done
$bin train --scenario slow-3 --agent qtable --discretizer kmeans --seed 2 --steps 20000 --out $out/km --quiet >/dev/null
echo "kmeans policy $(sha256sum < $out/km/policy.bin | cut -c1-16)"
# From inside OUT, so that the --init path the policy records is the same whatever OUT is.
(cd "$out" && $bin train --scenario slow-4 --agent pqn --seed 2 --steps 30000 --init slow-3-pqn-tuned/policy.bin --out warm --quiet >/dev/null)
echo "warm pqn policy $(sha256sum < $out/warm/policy.bin | cut -c1-16)"
for p in policies/*.bin; do
  s=$(basename $p .bin); s=${s%-*}
  echo "$p $($bin eval --policy $p --scenario $s --episodes 40 2>&1 | tail -3 | tr '\n' ' ')"
done
for b in flee; do echo "$b $($bin eval --policy $b --scenario slow-3 --episodes 40 2>&1 | tail -2 | tr '\n' ' ')"; done
