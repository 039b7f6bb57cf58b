"""The shipped policies beside the ones they replaced, read from their sidecars.

    python3 data/study/ship_compare.py REVISION > data/study/results/ship/compare.md

REVISION names the commit whose `policies/*.json` were shipped before (read with `git show`); the
current ones are read from the work tree. Each row is one policy file, its held-out success
[95% Wilson] before and now, and the seed base each was evaluated on (every policy of
data/study/ship.sh is measured on the same 1000 episodes at seed base 2000000).
"""
import json
import subprocess
import sys

SCENARIOS = ["slow-3", "slow-4", "fast-3", "fast-4"]
KINDS = [("qtable", "Q-table"), ("dqn", "DQN"), ("pqn", "PQN"), ("distilled", "distilled planner")]


def sidecar(revision, path):
    if revision is None:
        return json.load(open(path))
    out = subprocess.run(["git", "show", f"{revision}:{path}"], capture_output=True, text=True)
    return json.loads(out.stdout) if out.returncode == 0 else None


def rate(d):
    if d is None:
        return "-", "-"
    e = d["evaluation"]
    return f"{e['success_rate']:.3f} [{e['wilson_low']:.3f}, {e['wilson_high']:.3f}]", str(e["seed_base"])


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: ship_compare.py REVISION (the commit of the policies shipped before)")
    revision = sys.argv[1]
    print("| policy | learner | before | seed base | now | seed base | now - before |")
    print("|---|---|---|---|---|---|---|")
    for kind, label in KINDS:
        for s in SCENARIOS:
            path = f"policies/{s}-{kind}.json"
            old, new = sidecar(revision, path), sidecar(None, path)
            (old_rate, old_base), (new_rate, new_base) = rate(old), rate(new)
            diff = "-"
            if old is not None:
                diff = f"{new['evaluation']['success_rate'] - old['evaluation']['success_rate']:+.3f}"
            print(f"| `{path[:-5]}.bin` | {label} | {old_rate} | {old_base} | {new_rate} | {new_base} | {diff} |")
    print()
    print(f"Before: the sidecars of commit {revision}; now: the work tree's. Success rate [95% Wilson]")
    print("over 1000 held-out episodes at the seed base shown.")


if __name__ == "__main__":
    main()
