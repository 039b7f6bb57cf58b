"""The game with the pursuers as agents too, as a PettingZoo ``ParallelEnv``."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import error, spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv as _PzParallelEnv

from . import _core, _render
from ._args import action_index

EVADER = "evader_0"


class ParallelEnv(_PzParallelEnv):
    """Pursuers ``pursuer_0..n-1`` and the evader ``evader_0`` act together each step.

    Every agent chooses one of the five drives (``Discrete(5)``; a pursuer's drive is scaled by
    the pursuers' thrust). The evader observes the scenario's layout, as in :class:`EvasionEnv`; a
    pursuer its own view in the relative layout: its velocity, its wall distances, the evader's
    relative position and velocity, then the other pursuers' nearest first (6 + 4n, plus the
    remaining horizon when ``time_aware``), float32 in [-1, 1]. Rewards: the evader gets the game's
    reward, each pursuer its negative (a zero-sum team). Every agent terminates when the game ends.

    ``evader="flee"`` (any baseline name or a policy path) scripts the evader and leaves only the
    pursuers as agents; ``scripted_pursuers=True`` keeps the scenario's pursuit strategy and leaves
    only the evader. Seeds as in :class:`EvasionEnv`.
    """

    metadata = {"render_modes": _render.MODES, "name": "evasion_v0", "is_parallelizable": True}

    def __init__(
        self,
        scenario: str = "slow-3",
        pursuers: int | None = None,
        time_aware: bool = False,
        evader: str | None = None,
        scripted_pursuers: bool = False,
        render_mode: str | None = None,
    ) -> None:
        self.render_mode = _render.check_mode(render_mode)
        self._game = _core.Game(
            scenario, pursuers, time_aware, evader=evader, control_pursuers=not scripted_pursuers
        )
        n = self._game.pursuers
        self._pursuer_names = [] if scripted_pursuers else [f"pursuer_{i}" for i in range(n)]
        self.possible_agents = self._pursuer_names + ([EVADER] if evader is None else [])
        self.agents: list[str] = []
        size_e, size_p = self._game.observation_size, self._game.pursuer_observation_size
        self._obs_spaces = {
            a: spaces.Box(-1.0, 1.0, (size_e if a == EVADER else size_p,), np.float32)
            for a in self.possible_agents
        }
        self._act_spaces = {a: spaces.Discrete(5) for a in self.possible_agents}
        self._pursuer_actions = np.zeros(n, np.int64)
        self._np_random: np.random.Generator | None = None

    def observation_space(self, agent: str) -> spaces.Box:
        # The same object every call, as PettingZoo asks (its seeding works on it).
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._act_spaces[agent]

    def _observations(self) -> dict[str, np.ndarray]:
        obs = {}
        for i, a in enumerate(self._pursuer_names):
            o = np.empty(self._game.pursuer_observation_size, np.float32)
            self._game.observe_pursuer(i, o)
            obs[a] = o
        if EVADER in self.possible_agents:
            o = np.empty(self._game.observation_size, np.float32)
            self._game.observe(o)
            obs[EVADER] = o
        return obs

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        if seed is not None or self._np_random is None:
            self._np_random, _ = seeding.np_random(seed)
        if seed is None and self._game.episode_seed is None:
            seed = int(self._np_random.integers(0, 2**63))
        episode_seed = self._game.reset(seed)
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {"episode_seed": episode_seed} for a in self.agents}

    def step(self, actions: dict[str, Any]):
        # As the single env refuses it: there is no episode yet.
        if self._game.episode_seed is None:
            raise error.ResetNeeded("Cannot call env.step() before calling env.reset()")
        for i, a in enumerate(self._pursuer_names):
            self._pursuer_actions[i] = action_index(actions[a])
        evader_action = action_index(actions.get(EVADER, 0))
        terms, outcome, min_distance = self._game.step(
            evader_action, self._pursuer_actions if self._pursuer_names else None
        )
        reward = float(terms[-1])
        done = outcome is not None
        obs = self._observations()
        agents = self.agents
        rewards = {a: (reward if a == EVADER else -reward) for a in agents}
        info = {"outcome": outcome, "min_distance": min_distance, "time": self._game.time}
        infos = {a: dict(info) for a in agents}
        terminations = {a: done for a in agents}
        truncations = {a: False for a in agents}
        if done:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def render(self):
        return _render.render(self._game, self.render_mode)

    def state(self) -> np.ndarray:
        """The global state: (1 + n) x 4 float64, evader then pursuers, x, y, vx, vy."""
        return self._game.state()


parallel_env = ParallelEnv
"""PettingZoo's conventional name for the env: ``parallel_env(scenario, ...)`` is
:class:`ParallelEnv` ``(scenario, ...)``, the game with both sides as agents."""
