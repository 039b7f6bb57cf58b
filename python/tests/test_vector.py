"""The native vector env: spaces, next-step autoreset, seeds, buffers, threads."""

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import evasion


def test_it_is_a_gymnasium_vector_env_with_stated_spaces_and_mode():
    venv = evasion.VectorEnv("slow-3", num_envs=16)
    assert isinstance(venv, gymnasium.vector.VectorEnv)
    assert venv.num_envs == 16
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert venv.single_observation_space == gymnasium.spaces.Box(-1, 1, (18,), np.float32)
    assert venv.single_action_space == gymnasium.spaces.Discrete(5)
    assert venv.action_space == gymnasium.spaces.MultiDiscrete([5] * 16)
    obs, info = venv.reset(seed=0)
    assert obs.shape == (16, 18) and obs.dtype == np.float32
    assert venv.observation_space.contains(obs)
    obs, rew, term, trunc, info = venv.step(venv.action_space.sample())
    assert rew.dtype == np.float64 and term.dtype == np.bool_ and trunc.dtype == np.bool_
    assert venv.observation_space.contains(obs)


def run(venv, seed, steps, actions_seed=0):
    rng = np.random.default_rng(actions_seed)
    obs, _ = venv.reset(seed=seed)
    trace = [obs.copy()]
    for _ in range(steps):
        obs, rew, term, trunc, info = venv.step(rng.integers(0, 5, venv.num_envs))
        trace += [obs.copy(), rew.copy(), term.copy(), info["outcome"].copy()]
    return trace


def test_same_seed_same_batches_and_thread_count_does_not_matter():
    a = run(evasion.VectorEnv("fast-3", num_envs=33), 5, 300)
    b = run(evasion.VectorEnv("fast-3", num_envs=33), 5, 300)
    c = run(evasion.VectorEnv("fast-3", num_envs=33, threads=2), 5, 300)
    d = run(evasion.VectorEnv("fast-3", num_envs=33), 6, 300)
    for x, y, z in zip(a, b, c):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x, z)
    assert not np.array_equal(a[0], d[0]), "another seed gives other starts"


def test_env_i_is_the_single_env_seeded_seed_plus_i_across_autoresets():
    n, seed, steps = 6, 100, 900
    venv = evasion.VectorEnv("fast-3", num_envs=n)
    singles = [evasion.make("fast-3") for _ in range(n)]
    obs, _ = venv.reset(seed=seed)
    single_obs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack(single_obs))
    rng = np.random.default_rng(1)
    needs_reset = [False] * n
    ends = 0
    for t in range(steps):
        actions = rng.integers(0, 5, n)
        obs, rew, term, trunc, info = venv.step(actions)
        for i, env in enumerate(singles):
            if needs_reset[i]:
                # Next-step autoreset: this step is the single env's plain reset(); the action is ignored.
                o, _ = env.reset()
                r, te = 0.0, False
                needs_reset[i] = False
            else:
                o, r, te, tr, inf = env.step(actions[i])
                needs_reset[i] = te
                ends += te
                if te:
                    assert info["_outcome"][i]
                    assert info["outcome"][i] == {"captured": 1, "escaped": 2, "timeout": 3}[inf["outcome"]]
            np.testing.assert_array_equal(obs[i], o, err_msg=f"env {i} step {t}")
            assert rew[i] == r and term[i] == te and not trunc[i]
    assert ends >= 2 * n, f"autoresets exercised ({ends} episode ends)"


def test_the_step_after_termination_resets_and_ignores_the_action():
    venv = evasion.VectorEnv("slow-3", num_envs=1)
    venv.reset(seed=9)
    for _ in range(400):
        _, _, term, _, info = venv.step([0])
        if term[0]:
            break
    assert term[0] and info["outcome"][0] in (1, 2, 3)
    obs_a, rew, term, trunc, info = venv.step([4])
    obs_a = obs_a.copy()
    first, _ = evasion.make("slow-3").reset(seed=evasion.episode_seed(9, 1))
    np.testing.assert_array_equal(obs_a[0], first)
    assert (rew[0], term[0], info["outcome"][0]) == (0.0, False, 0)


def test_buffers_are_preallocated_and_reused_unless_copy():
    venv = evasion.VectorEnv("slow-3", num_envs=8)
    obs0, _ = venv.reset(seed=0)
    out1 = venv.step(np.zeros(8, np.int64))
    out2 = venv.step(np.ones(8, np.int64))
    for x, y in zip(out1[:4], out2[:4]):
        assert x is y
    assert out1[0] is obs0
    copying = evasion.VectorEnv("slow-3", num_envs=8, copy=True)
    a, _ = copying.reset(seed=0)
    b = copying.step(np.zeros(8, np.int64))[0]
    assert a is not b and not np.shares_memory(a, b)


def test_list_seeds_and_bad_input():
    venv = evasion.VectorEnv("slow-3", num_envs=3)
    obs, _ = venv.reset(seed=[7, 3, 7])
    np.testing.assert_array_equal(obs[0], obs[2])
    np.testing.assert_array_equal(obs[1], evasion.make("slow-3").reset(seed=3)[0])
    with pytest.raises(ValueError, match="action must be in 0..5, got -1"):
        venv.step([0, -1, 0])
    with pytest.raises(TypeError, match="actions must be integers in 0..5, got 2.5"):
        venv.step([0, 2.5, 1])
    with pytest.raises(TypeError, match="actions must be integers in 0..5, got 1.0"):
        venv.step(np.ones(3, np.float32))
    venv.step(np.array([0, 1, 2], np.uint8))
    with pytest.raises(ValueError, match="2 actions given, 3 envs"):
        venv.step([0, 1])
    with pytest.raises(ValueError, match="num_envs must be >= 1"):
        evasion.VectorEnv("slow-3", num_envs=0)


def test_step_before_reset_is_refused_as_the_single_env_refuses_it():
    venv = evasion.VectorEnv("slow-3", num_envs=4)
    with pytest.raises(gymnasium.error.ResetNeeded, match="before calling env.reset"):
        venv.step(np.zeros(4, np.int64))
    venv.reset(seed=0)
    assert venv.step(np.zeros(4, np.int64))[0].shape == (4, 18)
