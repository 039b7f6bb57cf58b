"""The evader's game as a ``gymnasium.Env``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _core, _render

ACTION_NAMES = ("idle", "+y", "-y", "-x", "+x")  # eq. 20, world frame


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
    """

    metadata = {"render_modes": ["rgb_array", "ansi"], "render_fps": 20}

    def __init__(
        self,
        scenario: str = "slow-3",
        pursuers: int | None = None,
        time_aware: bool = False,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        self._game = _core.Game(scenario, pursuers, time_aware)
        self.render_mode = render_mode
        size = self._game.observation_size
        self.observation_space = spaces.Box(-1.0, 1.0, (size,), np.float32)
        self.action_space = spaces.Discrete(5)
        self._stream: int | None = None
        self._episode = 0
        self.spec_scenario = self._game.scenario_name

    @property
    def game(self) -> _core.Game:
        """The underlying engine game (state, time, closest approach)."""
        return self._game

    @property
    def episode_seed(self) -> int:
        """The start-state seed of the current episode."""
        assert self._stream is not None, "call reset first"
        return _core.episode_seed(self._stream, self._episode)

    def _observe(self) -> np.ndarray:
        obs = np.empty(self._game.observation_size, np.float32)
        self._game.observe(obs)
        return obs

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            if not 0 <= seed < 2**64:
                raise ValueError(f"seed must be in [0, 2**64), got {seed}")
            self._stream, self._episode = int(seed), 0
        elif self._stream is None:
            self._stream, self._episode = int(self.np_random.integers(0, 2**63)), 0
        else:
            self._episode += 1
        self._game.reset(self.episode_seed)
        return self._observe(), {"episode_seed": self.episode_seed}

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        terms, outcome, min_distance = self._game.step(int(action))
        info: dict[str, Any] = dict(zip(_core.Game.REWARD_TERMS, terms))
        info["outcome"] = outcome
        info["min_distance"] = min_distance
        info["time"] = self._game.time
        return self._observe(), float(terms[-1]), outcome is not None, False, info

    def render(self):
        if self.render_mode == "rgb_array":
            return _render.rgb(self._game.state(), self._game.half_width, self._game.capture_radius)
        if self.render_mode == "ansi":
            return _render.ansi(
                self._game.state(), self._game.half_width, self._game.time, self._game.closest_approach
            )
        return None


def make(
    scenario: str = "slow-3",
    pursuers: int | None = None,
    time_aware: bool = False,
    render_mode: str | None = None,
) -> EvasionEnv:
    """The evader's game of ``scenario`` (a built-in name or a TOML path); see :class:`EvasionEnv`."""
    return EvasionEnv(scenario, pursuers=pursuers, time_aware=time_aware, render_mode=render_mode)
