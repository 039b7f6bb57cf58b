"""Python episodes equal the Rust CLI's: `evasion rollout` step for step, `evasion eval`'s policy
choices on the observations it played."""

import csv
import json
import pathlib
import subprocess

import numpy as np
import pytest

import evasion

L = 1500.0


def read_rollout(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    meta = json.loads(pathlib.Path(path).with_suffix(".meta.json").read_text())
    return rows, meta


def state_of(row, n):
    keys = [("evader_x", "evader_y", "evader_vx", "evader_vy")] + [
        (f"p{i}_x", f"p{i}_y", f"p{i}_vx", f"p{i}_vy") for i in range(1, n + 1)
    ]
    return np.array([[float(row[k]) for k in ks] for ks in keys])


def relative_observation(state, ve, vp):
    """The `relative` layout computed here, independently of the engine (README, The game)."""
    e, ps = state[0], state[1:]
    order = np.argsort(np.hypot(*(ps[:, :2] - e[:2]).T), kind="stable")
    obs = [e[2] / ve, e[3] / ve, (L - e[0]) / (2 * L), (e[0] + L) / (2 * L), (L - e[1]) / (2 * L), (e[1] + L) / (2 * L)]
    for i in order:
        d = ps[i] - e
        obs += [d[0] / (2 * L), d[1] / (2 * L), d[2] / (ve + vp), d[3] / (ve + vp)]
    return np.array(obs, np.float32)


@pytest.mark.parametrize("scenario,evader,seed", [("slow-3", "flee", 7), ("fast-4", "random", 12)])
def test_python_episode_equals_the_rust_rollout(tmp_path, evasion_bin, scenario, evader, seed):
    out = tmp_path / "r.csv"
    subprocess.run(
        [evasion_bin, "rollout", "--scenario", scenario, "--evader", evader, "--seed", str(seed), "--out", str(out)],
        check=True,
        capture_output=True,
    )
    rows, meta = read_rollout(out)
    n = int(scenario[-1])
    ve, vp = {"slow": (15.0, 16.0), "fast": (20.0, 16.0)}[scenario.split("-")[0]]
    env = evasion.make(scenario)
    obs, info = env.reset(seed=seed)
    assert info["episode_seed"] == seed
    np.testing.assert_allclose(env.unwrapped.game.state(), state_of(rows[0], n), rtol=0, atol=1e-9)
    np.testing.assert_allclose(obs, relative_observation(state_of(rows[0], n), ve, vp), atol=1e-6)
    terminated = False
    for row in rows[1:]:
        assert not terminated
        obs, reward, terminated, truncated, info = env.step(int(row["action"]))
        state = state_of(row, n)
        np.testing.assert_allclose(env.unwrapped.game.state(), state, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(obs, relative_observation(state, ve, vp), atol=1e-6)
        assert reward == pytest.approx(float(row["reward"]), rel=1e-12, abs=1e-12)
        for term in ("r_g", "r_v", "r_c", "r_ce", "r_su", "r_m"):
            assert info[term] == pytest.approx(float(row[term]), rel=1e-12, abs=1e-12)
        assert terminated == (row["terminated"] == "true")
    assert terminated, "the CSV ends where the episode ends"
    assert info["outcome"] == meta["outcome"]


@pytest.mark.parametrize("policy,scenario", [("slow-3-dqn", "slow-3"), ("fast-4-dqn", "fast-4"), ("slow-3-qtable", "slow-3"), ("slow-3-pqn", "slow-3"), ("fast-3-pqn", "fast-3")])
def test_policy_act_equals_eval_on_the_observations_it_played(tmp_path, evasion_bin, policy, scenario):
    from conftest import ROOT

    path = ROOT / "policies" / f"{policy}.bin"
    subprocess.run(
        [evasion_bin, "eval", "--policy", str(path), "--scenario", scenario, "--episodes", "3", "--record", str(tmp_path)],
        check=True,
        capture_output=True,
    )
    p = evasion.Policy.load(path)
    assert p.learner == policy.split("-")[-1] and p.scenario == scenario
    decisions = 0
    for i in range(3):
        rows, meta = read_rollout(tmp_path / f"episode_{i}.csv")
        env = evasion.make(scenario)
        obs, _ = env.reset(seed=meta["seed"])
        # The policy decides at steps 0, k, 2k, .. and the CLI holds each decision in between.
        k = p.decision_interval
        played, chosen = [], []
        for step, row in enumerate(rows[1:]):
            action = int(row["action"])
            if step % k == 0:
                assert p.act(obs) == action, f"episode {i} t={row['t']}"
                played.append(obs)
                chosen.append(action)
            else:
                assert action == chosen[-1], f"episode {i} t={row['t']} holds its decision"
            obs, reward, terminated, _, info = env.step(action)
            assert reward == pytest.approx(float(row["reward"]), rel=1e-12, abs=1e-12)
        assert info["outcome"] == meta["outcome"]
        batch = p.act(np.stack(played))
        assert batch.dtype == np.int64
        np.testing.assert_array_equal(batch, chosen)
        decisions += len(played)
    assert decisions > 100 // p.decision_interval


def test_a_policy_for_another_scenario_is_refused():
    from conftest import ROOT

    with pytest.raises(ValueError, match="pursuer count is 3 in the policy but 4 here"):
        evasion.Policy.load(ROOT / "policies" / "slow-3-dqn.bin", scenario="slow-4")
    with pytest.raises(ValueError, match="missing.bin"):
        evasion.Policy.load("missing.bin")


def test_a_policy_refuses_an_observation_with_nan():
    from conftest import ROOT

    p = evasion.Policy.load(ROOT / "policies" / "slow-3-dqn.bin")
    obs, _ = evasion.make("slow-3").reset(seed=0)
    obs[4] = np.nan
    with pytest.raises(ValueError, match="observation entry 4 is NaN; observations must be finite") as e:
        p.act(obs)
    assert "\n" not in str(e.value)
    batch = np.stack([obs, obs])
    batch[0, 4] = 0.0
    batch[1, 2] = np.inf
    with pytest.raises(ValueError, match="observation 1 entry 2 is inf"):
        p.act(batch)


def test_a_policy_on_a_scenario_it_did_not_learn_needs_any_scenario():
    with pytest.raises(ValueError, match=r"learned scenario `fast-3`, not `slow-3` \(regime fast vs slow\); any_scenario=True plays it there anyway"):
        evasion.Policy.load("fast-3-dqn", scenario="slow-3")
    p = evasion.Policy.load("fast-3-dqn", scenario="slow-3", any_scenario=True)
    assert p.scenario == "slow-3" and p.learner == "dqn"
    # A shipped policy by name, from any directory, on the scenario it learned.
    assert evasion.Policy.load("slow-3-pqn").scenario == "slow-3"


def test_a_policy_reads_as_evasion_info_prints_it(evasion_bin):
    text = repr(evasion.Policy.load("slow-3-pqn"))
    info = subprocess.run([evasion_bin, "info", "slow-3-pqn"], check=True, capture_output=True, text=True).stdout
    assert text == info.rstrip()
    assert "a pqn policy" in text and "hidden layers 256-256, LayerNorm" in text
    assert "success 0.900 [0.880, 0.917] on 1000 held-out episodes of slow-3" in text


def test_evaluate_gives_the_numbers_of_evasion_eval_json(evasion_bin):
    import json

    cli = json.loads(subprocess.run(
        [evasion_bin, "eval", "--policy", "fast-3-dqn", "--episodes", "12", "--seed-base", "7", "--json"],
        check=True, capture_output=True, text=True,
    ).stdout)
    assert evasion.evaluate("fast-3-dqn", episodes=12, seed_base=7) == cli
    assert evasion.evaluate(evasion.Policy.load("fast-3-dqn"), episodes=12, seed_base=7) == cli
    flee = json.loads(subprocess.run(
        [evasion_bin, "eval", "--policy", "flee", "--scenario", "fast-3", "--episodes", "12", "--json"],
        check=True, capture_output=True, text=True,
    ).stdout)
    assert evasion.evaluate("flee", scenario="fast-3", episodes=12) == flee
    with pytest.raises(ValueError, match="any_scenario=True plays it there anyway"):
        evasion.evaluate("fast-3-dqn", scenario="slow-3", episodes=2)
