"""Many games stepped in one Rust call, as a ``gymnasium.vector.VectorEnv``."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium import error, spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector import VectorEnv as _GymVectorEnv
from gymnasium.vector.utils import batch_space

from . import _core
from ._args import action_array


class VectorEnv(_GymVectorEnv):
    """``num_envs`` evader games of one scenario, stepped together inside Rust without the GIL.

    Autoreset: ``AutoresetMode.NEXT_STEP`` (Gymnasium's default). The step that ends an env's
    episode returns ``terminated[i] = True`` with the last observation; the next step ignores that
    env's action and returns the first observation of its next episode, reward 0, not terminated.

    Buffers: the returned arrays are preallocated once and overwritten in place by every
    ``step``/``reset`` (pass ``copy=True`` for fresh copies). ``info`` holds ``outcome`` (uint8:
    0 running, 1 captured, 2 escaped, 3 timeout) with its mask ``_outcome``.

    Seeds: ``reset(seed=s)`` starts env ``i`` at seed ``s + i`` (a list gives each env its own);
    env ``i`` then plays exactly what ``evasion.make(...)`` reset with ``seed=s + i`` plays, the
    next-step resets corresponding to plain ``reset()`` calls. ``threads > 1`` steps contiguous
    chunks of envs on that many worker threads; results do not depend on it.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        scenario: str = "slow-3",
        num_envs: int = 1024,
        pursuers: int | None = None,
        time_aware: bool = False,
        threads: int = 1,
        copy: bool = False,
    ) -> None:
        self._batch = _core.Batch(scenario, num_envs, pursuers, time_aware, threads)
        self.num_envs = num_envs
        self.copy = copy
        size = self._batch.observation_size
        self.single_observation_space = spaces.Box(-1.0, 1.0, (size,), np.float32)
        self.single_action_space = spaces.Discrete(5)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = None
        self._obs = self._batch.observations
        self._rewards = self._batch.rewards
        self._terminated = self._batch.terminated
        self._truncated = self._batch.truncated
        self._info = {"outcome": self._batch.outcomes, "_outcome": self._terminated}
        self._reset_done = False

    def reset(
        self,
        *,
        seed: int | Sequence[int] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = np.asarray(seed, dtype=np.uint64)
            super().reset(seed=int(seeds[0]) if len(seeds) else None)
        else:
            super().reset(seed=seed)
            if seed is None:
                seed = int(self.np_random.integers(0, 2**63))
            if not 0 <= seed <= 2**64 - self.num_envs:
                raise ValueError(f"seed must be in [0, 2**64 - num_envs], got {seed}")
            seeds = np.arange(self.num_envs, dtype=np.uint64) + np.uint64(seed)
        self._batch.reset(seeds)
        self._reset_done = True
        self._info["outcome"][:] = 0
        obs = self._obs.copy() if self.copy else self._obs
        return obs, {}

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        # As the single env (and gymnasium.make's order enforcing) refuses it: no episodes yet.
        if not self._reset_done:
            raise error.ResetNeeded("Cannot call env.step() before calling env.reset()")
        self._batch.step(action_array(actions))
        if self.copy:
            info = {k: v.copy() for k, v in self._info.items()}
            return (
                self._obs.copy(),
                self._rewards.copy(),
                self._terminated.copy(),
                self._truncated.copy(),
                info,
            )
        return self._obs, self._rewards, self._terminated, self._truncated, self._info
