"""The PettingZoo env: PettingZoo's own tests, pursuers' observations, scripted sides."""

import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import evasion

CONFIGS = [
    dict(),  # both sides are agents
    dict(evader="flee"),  # pursuers only
    dict(scripted_pursuers=True),  # the evader only
]


@pytest.mark.parametrize("scenario", ["slow-3", "fast-4"])
@pytest.mark.parametrize("kwargs", CONFIGS)
def test_pettingzoo_api_and_seed_tests_pass_without_warnings(scenario, kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(evasion.parallel_env(scenario, **kwargs), num_cycles=1000)
        parallel_seed_test(lambda: evasion.parallel_env(scenario, **kwargs))
    assert [str(w.message) for w in caught] == []


def test_agents_spaces_and_zero_sum_rewards():
    env = evasion.parallel_env("slow-3")
    assert env.possible_agents == ["pursuer_0", "pursuer_1", "pursuer_2", "evader_0"]
    obs, infos = env.reset(seed=4)
    for a in env.possible_agents:
        assert env.observation_space(a).contains(obs[a])
        assert env.action_space(a).n == 5
    actions = {a: 0 for a in env.agents}
    obs, rew, term, trunc, info = env.step(actions)
    assert rew["pursuer_0"] == rew["pursuer_2"] == -rew["evader_0"] != 0
    assert evasion.parallel_env("slow-3", evader="flee").possible_agents == ["pursuer_0", "pursuer_1", "pursuer_2"]
    assert evasion.parallel_env("slow-3", scripted_pursuers=True).possible_agents == ["evader_0"]
    with pytest.raises(ValueError, match="both sides scripted"):
        evasion.parallel_env("slow-3", evader="flee", scripted_pursuers=True)


def test_a_pursuers_observation_is_its_relative_view_nearest_first():
    env = evasion.parallel_env("slow-4")
    obs, _ = env.reset(seed=8)
    for _ in range(20):
        obs, *_ = env.step({a: (i + 1) % 5 for i, a in enumerate(env.agents)})
    s = env.state()
    e, ps = s[0], s[1:]
    L, ve, vp = 1500.0, 15.0, 16.0
    for k in range(4):
        p = ps[k]
        others = [j for j in range(4) if j != k]
        others.sort(key=lambda j: np.hypot(*(ps[j, :2] - p[:2])))
        expect = [p[2] / vp, p[3] / vp, (L - p[0]) / (2 * L), (p[0] + L) / (2 * L), (L - p[1]) / (2 * L), (p[1] + L) / (2 * L)]
        d = e - p
        expect += [d[0] / (2 * L), d[1] / (2 * L), d[2] / (ve + vp), d[3] / (ve + vp)]
        for j in others:
            d = ps[j] - p
            expect += [d[0] / (2 * L), d[1] / (2 * L), d[2] / (2 * vp), d[3] / (2 * vp)]
        np.testing.assert_allclose(obs[f"pursuer_{k}"], np.array(expect, np.float32), atol=1e-6)


def test_pursuers_that_chase_catch_a_still_evader():
    # A hand-written chase through the API: each pursuer drives along the larger axis of its offset.
    env = evasion.parallel_env("slow-3")
    obs, _ = env.reset(seed=1)
    outcome = None
    for _ in range(400):
        actions = {"evader_0": 0}
        for i in range(3):
            dx, dy = obs[f"pursuer_{i}"][6:8]
            actions[f"pursuer_{i}"] = (4 if dx > 0 else 3) if abs(dx) > abs(dy) else (1 if dy > 0 else 2)
        obs, rew, term, trunc, info = env.step(actions)
        if term["evader_0"]:
            outcome = info["evader_0"]["outcome"]
            break
    assert outcome == "captured"
    assert env.agents == []


def test_with_scripted_pursuers_it_is_the_gymnasium_env():
    pz = evasion.parallel_env("fast-3", scripted_pursuers=True)
    gym_env = evasion.make("fast-3")
    o1, _ = pz.reset(seed=21)
    o2, _ = gym_env.reset(seed=21)
    np.testing.assert_array_equal(o1["evader_0"], o2)
    for t in range(100):
        o1, r1, te1, *_ = pz.step({"evader_0": t % 5})
        o2, r2, te2, *_ = gym_env.step(t % 5)
        np.testing.assert_array_equal(o1["evader_0"], o2)
        assert r1["evader_0"] == r2
        if te2:
            break


def test_a_float_action_is_refused():
    env = evasion.parallel_env("slow-3")
    env.reset(seed=0)
    actions = {a: 0 for a in env.agents}
    actions["pursuer_1"] = 1.5
    with pytest.raises(TypeError, match="action must be an integer in 0..5, got 1.5"):
        env.step(actions)


def test_step_before_reset_is_refused_as_the_single_env_refuses_it():
    import gymnasium

    env = evasion.parallel_env("slow-3")
    actions = {a: 0 for a in env.possible_agents}
    with pytest.raises(gymnasium.error.ResetNeeded, match="before calling env.reset"):
        env.step(actions)
    env.reset(seed=0)
    obs, *_ = env.step(actions)
    assert set(obs) == set(env.possible_agents)
