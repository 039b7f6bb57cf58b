"""The evader's game as a ``gymnasium.Env``."""

from __future__ import annotations

import re
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec

from . import _core, _render
from ._args import action_index

ACTION_NAMES = ("idle", "+y", "-y", "-x", "+x")  # eq. 20, world frame
ENTRY_POINT = "evasion.env:EvasionEnv"


def env_id(scenario_name: str) -> str:
    """The Gymnasium id of a scenario: ``evasion/<name>-v0`` (registered for the built-in ones)."""
    name = re.sub(r"[^\w.-]", "_", scenario_name)
    return f"evasion/{name}-v0"


def env_spec(scenario_name: str, **kwargs: Any) -> EnvSpec:
    """The spec that makes this env again with ``kwargs`` (``gymnasium.make(spec)``). The game ends
    itself at the horizon (terminated), so there is no TimeLimit wrapper."""
    return EnvSpec(id=env_id(scenario_name), entry_point=ENTRY_POINT, max_episode_steps=None, kwargs=kwargs)


class EvasionEnv(gym.Env[np.ndarray, np.int64]):
    """One pursuit-evasion game; the agent is the evader, the pursuers follow the scenario.

    Observation: the scenario's layout (``relative``: 6 + 4n, ``paper``: 4(n+1), plus the remaining
    horizon when ``time_aware``), float32, every entry in [-1, 1]. Actions: ``Discrete(5)``, the
    drives none, +y, -y, -x, +x. ``terminated`` when the game ends (captured, escaped or timeout,
    all part of the task); the game never truncates. ``info`` carries every reward term before
    weighting (``r_g, r_v, r_c, r_ce, r_su, r_m, bias``), the weighted ``total`` (the reward),
    ``outcome`` (None until the last step), ``min_distance`` and ``time``.

    Seeds: ``reset(seed=s)`` starts the engine's episode ``s``; each later ``reset()`` the next one
    of the stream, :func:`evasion.episode_seed` ``(s, k)``. Without any seed the stream's seed is
    drawn from ``np_random``. ``options`` are accepted and ignored.

    ``spec`` is set however the env is made (``evasion.make``, this class, ``gymnasium.make``), so
    Gymnasium's checker and ``spec.make(render_mode=...)`` can make it again.
    """

    metadata = {"render_modes": _render.MODES, "render_fps": 20}

    def __init__(
        self,
        scenario: str = "slow-3",
        pursuers: int | None = None,
        time_aware: bool = False,
        render_mode: str | None = None,
    ) -> None:
        self.render_mode = _render.check_mode(render_mode)
        self._game = _core.Game(scenario, pursuers, time_aware)
        size = self._game.observation_size
        self.observation_space = spaces.Box(-1.0, 1.0, (size,), np.float32)
        self.action_space = spaces.Discrete(5)
        self.spec = env_spec(
            scenario if scenario in _core.scenarios() else self._game.scenario_name,
            scenario=scenario,
            pursuers=pursuers,
            time_aware=time_aware,
            render_mode=render_mode,
        )

    @property
    def game(self) -> _core.Game:
        """The underlying engine game (state, time, closest approach)."""
        return self._game

    @property
    def episode_seed(self) -> int:
        """The start-state seed of the current episode."""
        seed = self._game.episode_seed
        assert seed is not None, "call reset first"
        return seed

    def _observe(self) -> np.ndarray:
        obs = np.empty(self._game.observation_size, np.float32)
        self._game.observe(obs)
        return obs

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None and self._game.episode_seed is None:
            seed = int(self.np_random.integers(0, 2**63))
        episode_seed = self._game.reset(seed)
        return self._observe(), {"episode_seed": episode_seed}

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        # As gymnasium.make's order-enforcing wrapper refuses it: there is no episode yet.
        if self._game.episode_seed is None:
            raise gym.error.ResetNeeded("Cannot call env.step() before calling env.reset()")
        terms, outcome, min_distance = self._game.step(action_index(action))
        info: dict[str, Any] = dict(zip(_core.Game.REWARD_TERMS, terms))
        info["outcome"] = outcome
        info["min_distance"] = min_distance
        info["time"] = self._game.time
        return self._observe(), float(terms[-1]), outcome is not None, False, info

    def render(self):
        return _render.render(self._game, self.render_mode)


make = EvasionEnv
"""``evasion.make(scenario, pursuers=None, time_aware=False, render_mode=None)``: the evader's game
of ``scenario`` (a built-in name or a TOML path); see :class:`EvasionEnv`."""
