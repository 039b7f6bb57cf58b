"""Saved policies (``policies/*.bin``) from Python."""

from __future__ import annotations

import numpy as np

from . import _core


class Policy:
    """A trained policy (Q-table, DQN, PQN or distilled) that plays greedily: the Rust CLI's choice.

    ``Policy.load("policies/slow-3-dqn.bin").act(obs)`` returns an int for one observation of
    shape ``(size,)`` and an int64 array for a batch ``(batch, size)``. The file is checked against
    the scenario it was trained on (or ``scenario``): a mismatched, truncated or corrupt file raises
    ``ValueError`` naming the problem. A policy whose decisions hold for ``decision_interval``
    steps is asked once per decision.
    """

    def __init__(self, inner: _core.Policy) -> None:
        self._inner = inner

    @classmethod
    def load(cls, path: str, scenario: str | None = None, any_scenario: bool = False) -> "Policy":
        """Loads a policy file, a run folder (its ``policy.bin``) or a shipped policy by name
        (``"slow-3-dqn"``). On a ``scenario`` other than the one it learned it is refused unless
        ``any_scenario=True`` (the pursuer count and observation must fit regardless)."""
        return cls(_core.Policy.load(str(path), scenario, any_scenario))

    def __repr__(self) -> str:
        """What the file holds (learner, scenario, network, settings, provenance, recorded
        evaluations), as ``evasion info`` prints it."""
        return repr(self._inner)

    def act(self, obs):
        return self._inner.act(np.ascontiguousarray(obs, dtype=np.float32))

    @property
    def observation_size(self) -> int:
        return self._inner.observation_size

    @property
    def decision_interval(self) -> int:
        """Env steps each decision holds its action for (the learner's ``decision_interval``).
        ``act`` is a decision: ask at steps 0, k, 2k, ... of an episode and play its
        answer until the next, as ``evasion eval`` does."""
        return self._inner.decision_interval

    @property
    def learner(self) -> str:
        """``"qtable"``, ``"dqn"`` or ``"pqn"``."""
        return self._inner.learner

    @property
    def scenario(self) -> str:
        return self._inner.scenario


def evaluate(player, scenario: str | None = None, episodes: int = 100, seed_base: int = 0, any_scenario: bool = False) -> dict:
    """``evasion eval --json`` from Python: ``player`` (a :class:`Policy`, a policy file, a run
    folder, a shipped policy's name or a baseline name) played greedily on the CLI's held-out
    episodes ``0..episodes`` of ``seed_base`` (seeds no training draws), on the scenario it
    learned unless ``scenario`` names one. Returns the same keys and numbers as the CLI's JSON."""
    if isinstance(player, Policy):
        if scenario is None:
            scenario = player.scenario
        player = player._inner.path
    return _core.evaluate(str(player), scenario, episodes, seed_base, any_scenario)
