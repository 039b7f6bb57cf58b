"""The Gymnasium env: the checker on every scenario, registration, rendering, info."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import evasion

SCENARIOS = evasion.scenarios()


def test_every_builtin_scenario_is_shipped():
    point_mass = {"slow-3", "slow-4", "fast-3", "fast-4", "paper-slow", "paper-fast"}
    robots = {f"robot-{regime}-{n}" for regime in ("slow", "fast") for n in (3, 4)}
    assert set(SCENARIOS) == point_mass | robots


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("render_mode", [None, "rgb_array", "ansi"])
def test_check_env_passes_without_warnings(scenario, render_mode):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # Through the registry, so the checker also tries the other render modes from the spec.
        env = gymnasium.make(f"evasion/{scenario}-v0", render_mode=render_mode).unwrapped
        check_env(env, skip_render_check=False)
        env.close()
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("render_mode", [None, "rgb_array", "ansi"])
def test_check_env_passes_on_what_make_returns(scenario, render_mode, no_warnings):
    # evasion.make carries a spec too, so the checker makes the env again in every render mode.
    env = evasion.make(scenario, render_mode=render_mode)
    check_env(env, skip_render_check=False)
    env.close()


def test_the_spec_makes_the_same_env_again():
    env = evasion.make("fast-3", pursuers=4, time_aware=True, render_mode="ansi")
    assert env.spec.id == "evasion/fast-3-v0"
    again = env.spec.make()
    assert again.unwrapped.spec.kwargs == env.spec.kwargs
    assert again.render_mode == "ansi" and again.observation_space == env.observation_space
    np.testing.assert_array_equal(env.reset(seed=5)[0], again.reset(seed=5)[0])
    assert evasion.EvasionEnv("slow-4").spec == gymnasium.spec("evasion/slow-4-v0")


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_registered_ids_make_the_same_game(scenario, no_warnings):
    env = gymnasium.make(f"evasion/{scenario}-v0")
    check_env(env.unwrapped)
    direct = evasion.make(scenario)
    a, _ = env.reset(seed=3)
    b, _ = direct.reset(seed=3)
    np.testing.assert_array_equal(a, b)
    for t in range(50):
        ra = env.step(t % 5)
        rb = direct.step(t % 5)
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1:4] == rb[1:4]


def test_time_aware_and_pursuer_count_change_the_observation():
    assert evasion.make("slow-3").observation_space.shape == (6 + 4 * 3,)
    assert evasion.make("slow-3", pursuers=5).observation_space.shape == (6 + 4 * 5,)
    env = evasion.make("slow-3", time_aware=True)
    assert env.observation_space.shape == (6 + 4 * 3 + 1,)
    obs, _ = env.reset(seed=0)
    assert obs[-1] == 1.0, "the whole horizon remains at the start"
    obs, *_ = env.step(0)
    assert obs[-1] == pytest.approx(1 - 1 / 400)
    assert evasion.make("paper-slow").observation_space.shape == (4 * (3 + 1),)


def test_bad_arguments_are_one_line_errors():
    with pytest.raises(ValueError, match="unknown scenario|nope"):
        evasion.make("nope")
    with pytest.raises(ValueError, match="pursuers"):
        evasion.make("slow-3", pursuers=9)
    with pytest.raises(ValueError, match="render_mode"):
        evasion.make("slow-3", render_mode="human")
    env = evasion.make("slow-3")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be in 0..5, got 7"):
        env.step(7)


@pytest.mark.parametrize("action", [2.5, 2.0, np.float64(1.0), np.float32(3.7), np.array(2.5)])
def test_a_float_action_is_refused_not_truncated(action):
    env = evasion.make("slow-3")
    env.reset(seed=0)
    with pytest.raises(TypeError, match=r"action must be an integer in 0\.\.5, got .*[0-9]") as e:
        env.step(action)
    assert str(action) in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("action", [2, np.int64(2), np.int32(2), np.uint8(2), np.array(2)])
def test_integer_actions_of_every_kind_are_accepted(action):
    a, b = evasion.make("slow-3"), evasion.make("slow-3")
    a.reset(seed=0)
    b.reset(seed=0)
    np.testing.assert_array_equal(a.step(action)[0], b.step(2)[0])


def test_info_carries_the_reward_breakdown_and_outcome():
    env = evasion.make("fast-3")
    env.reset(seed=1)
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert reward == info["total"]
        assert not truncated
        total += reward
        if terminated:
            break
        assert info["outcome"] is None
    assert info["outcome"] in ("captured", "escaped", "timeout")
    assert set(info) >= {"r_g", "r_v", "r_c", "r_ce", "r_su", "r_m", "bias", "total", "min_distance"}
    # The sparse term fires on the last step only (eq. 21): -c1 on capture or timeout, +c2 on escape.
    assert info["r_c"] == (10.0 if info["outcome"] == "escaped" else -10.0)
    with pytest.raises(ValueError, match="after the episode ended"):
        env.step(0)


def test_rgb_frames_draw_the_agents_and_change_as_they_move():
    env = evasion.make("slow-3", render_mode="rgb_array")
    env.reset(seed=2)
    first = env.render()
    assert first.shape == (400, 400, 3) and first.dtype == np.uint8
    orange = (first == np.array([255, 127, 14], np.uint8)).all(axis=2)
    blue = (first == np.array([31, 119, 180], np.uint8)).all(axis=2)
    assert orange.sum() > 10 and blue.sum() > 3 * 10
    # The evader's drawn centre is where its state says.
    state = env.unwrapped.game.state()
    ys, xs = np.nonzero(orange)
    scale = 399 / 3000
    assert xs.mean() == pytest.approx((state[0, 0] + 1500) * scale, abs=1.5)
    assert ys.mean() == pytest.approx((1500 - state[0, 1]) * scale, abs=1.5)
    for _ in range(30):
        env.step(4)
    assert not np.array_equal(first, env.render())


def test_ansi_shows_every_agent_and_the_time():
    env = evasion.make("slow-4", render_mode="ansi")
    env.reset(seed=0)
    for _ in range(10):
        env.step(1)
    text = env.render()
    assert "t = 10 s" in text
    for mark in "E1234":
        assert mark in text
    assert text.count("\n") == 20 + 2 + 1


def test_record_video_wrapper_collects_frames(tmp_path):
    # RecordVideo itself needs moviepy to encode; the frame contract it relies on is checked here.
    env = gymnasium.wrappers.RenderCollection(evasion.make("slow-3", render_mode="rgb_array"))
    env.reset(seed=0)
    for _ in range(5):
        env.step(0)
    frames = env.render()
    assert len(frames) == 6 and all(f.shape == (400, 400, 3) for f in frames)


def test_step_before_reset_is_refused_as_gymnasium_make_refuses_it():
    made = evasion.make("slow-3")
    with pytest.raises(gymnasium.error.ResetNeeded, match="before calling env.reset"):
        made.step(0)
    wrapped = gymnasium.make("evasion/slow-3-v0")
    with pytest.raises(gymnasium.error.ResetNeeded):
        wrapped.step(0)
    made.reset(seed=0)
    assert made.step(0)[0].shape == made.observation_space.shape
