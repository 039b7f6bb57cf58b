"""benches/peers/time_to_quality.py runs each outside learner for a few seconds and logs its
validations (a smoke test; no learning claim)."""

import csv
import json

import pytest

from test_validation import bench_module

pytestmark = pytest.mark.sb3


# SB3's DQN spends its first seconds allocating its 1M-transition replay buffer, inside the clock.
@pytest.mark.parametrize(
    "learner,scenario,seconds", [("sb3-dqn", "slow-3", 12), ("sb3-ppo", "fast-3", 5), ("cleanrl-ppo", "slow-3", 5)]
)
def test_a_tiny_budget_logs_its_validations(tmp_path, learner, scenario, seconds):
    out = tmp_path / learner
    bench_module().main(["--learner", learner, "--scenario", scenario, "--wall-seconds", str(seconds), "--every", "1000",
                         "--episodes", "20", "--out", str(out), "--quiet"])
    rows = list(csv.DictReader(open(out / "validation.csv")))
    info = json.loads((out / "run.json").read_text())
    steps = [int(r["env_steps"]) for r in rows]
    assert rows and steps == sorted(steps) and steps[-1] == info["env_steps"] > 0
    assert all(0 <= float(r["success_rate"]) <= 1 for r in rows)
    assert info["settings"]["repeat"] == (4 if scenario.startswith("slow") else 1)
    assert info["torch_threads"] == 1
    # A check every 1000 env steps: at least one before the budget's last one.
    assert len(rows) >= 2 and steps[0] >= 1000
