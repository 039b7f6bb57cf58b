"""`evasion.validation_seeds` are the episodes evasion's own snapshot selection validates on, and
the batched validation of benches/peers/time_to_quality.py (the outside learners' rows of
benches/time_to_quality.sh) scores a policy on them as the Rust run does."""

import csv
import importlib.util

import numpy as np
import pytest

import evasion
from conftest import ROOT


def bench_module():
    spec = importlib.util.spec_from_file_location("time_to_quality", ROOT / "benches/peers/time_to_quality.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_validation_seeds_are_uint64_prefixes_of_one_stream():
    seeds = evasion.validation_seeds(1, 50)
    assert seeds.dtype == np.uint64 and seeds.shape == (50,)
    np.testing.assert_array_equal(evasion.validation_seeds(1, 10), seeds[:10])
    assert len(set(seeds.tolist())) == 50
    assert not (seeds >> np.uint64(63)).any(), "the training half of the seed space"
    assert not np.isin(seeds, evasion.validation_seeds(2, 50)).any()
    assert len(evasion.validation_seeds(1, 0)) == 0


@pytest.mark.parametrize("scenario", ["slow-3", "fast-3"])
def test_a_rust_runs_validation_is_replayed_on_the_exposed_seeds(tmp_path, evasion_bin, scenario):
    """`evasion train` with selection validates once, at its budget, on validation episodes
    0..50 of run seed 1 and keeps that snapshot as policy.bin; the same policy played on
    `validation_seeds(1, 50)` in one vector env gives the same success and mean survival."""
    import subprocess

    config = tmp_path / "selection.toml"
    config.write_text("[selection]\nevery = 5000\nepisodes = 50\n")
    run = tmp_path / "run"
    subprocess.run(
        [evasion_bin, "train", "--scenario", scenario, "--agent", "dqn", "--seed", "1", "--steps", "5000",
         "--config", str(config), "--out", str(run), "--quiet"],
        check=True,
        capture_output=True,
    )
    rows = list(csv.DictReader(open(run / "validation.csv")))
    assert [int(r["env_steps"]) for r in rows] == [5000]
    policy = evasion.Policy.load(str(run / "policy.bin"))
    validate = bench_module().Validator(scenario, evasion.validation_seeds(1, 50), policy.decision_interval)
    success, survival = validate(policy.act)
    assert success == pytest.approx(float(rows[0]["success_rate"]), abs=1e-12)
    assert survival == pytest.approx(float(rows[0]["mean_survival_s"]), rel=1e-6)
    # Other episodes (seed 2's) would not score the same survival: the test can tell them apart.
    other = bench_module().Validator(scenario, evasion.validation_seeds(2, 50), policy.decision_interval)
    assert other(policy.act)[1] != pytest.approx(survival, rel=1e-6)
