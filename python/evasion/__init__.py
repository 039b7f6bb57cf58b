"""Pursuit-evasion reinforcement learning over the ``evasion`` engine (Rust).

- :func:`make` / ``gymnasium.make("evasion/slow-3-v0")``: the evader's game as a Gymnasium env.
- :class:`VectorEnv`: many games stepped in one Rust call (next-step autoreset).
- :func:`parallel_env`: a PettingZoo ``ParallelEnv`` with the pursuers as agents too.
- :class:`Policy`: a saved policy (``policies/*.bin``) played greedily; :func:`evaluate` plays one
  (or a baseline) on the CLI's held-out episodes, the numbers of ``evasion eval --json``.

Seeds: ``reset(seed=s)`` plays the start state ``s`` of the Rust engine (``evasion rollout --seed
s``), and each later ``reset()`` the next episode of that stream, ``episode_seed(s, k)``. Env ``i`` of
a :class:`VectorEnv` reset with seed ``s`` is :func:`make` reset with seed ``s + i``.
:func:`validation_seeds` ``(run_seed, n)`` are the start seeds of the validation episodes evasion's
own learners are selected on (reset a :class:`VectorEnv` with them to play the same episodes).
"""

from __future__ import annotations

from ._core import episode_seed, scenarios, validation_seeds
from .policy import Policy, evaluate
from .env import EvasionEnv, make
from .vector import VectorEnv

__all__ = [
    "EvasionEnv",
    "ParallelEnv",
    "Policy",
    "VectorEnv",
    "episode_seed",
    "evaluate",
    "make",
    "parallel_env",
    "scenarios",
    "validation_seeds",
]
__version__ = "0.1.0"


def parallel_env(*args, **kwargs):
    """The PettingZoo ``ParallelEnv`` (needs ``pettingzoo``); see :class:`evasion.parallel.ParallelEnv`."""
    from .parallel import parallel_env as _parallel_env

    return _parallel_env(*args, **kwargs)


def __getattr__(name: str):
    if name == "ParallelEnv":  # imported on first use: pettingzoo is an optional dependency
        from .parallel import ParallelEnv

        return ParallelEnv
    raise AttributeError(f"module 'evasion' has no attribute {name!r}")


def _register_envs() -> None:
    """Registers ``evasion/<scenario>-v0`` for every built-in scenario (idempotent)."""
    import gymnasium

    from .env import env_spec

    for name in scenarios():
        spec = env_spec(name, scenario=name, pursuers=None, time_aware=False, render_mode=None)
        if spec.id not in gymnasium.registry:
            gymnasium.register(spec.id, spec.entry_point, max_episode_steps=None, kwargs=spec.kwargs)


_register_envs()
