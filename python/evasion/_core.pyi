"""The Rust extension: conversions over the ``evasion`` library (see ``python/src/lib.rs``)."""

from typing import ClassVar, overload

import numpy as np
import numpy.typing as npt

def scenarios() -> list[str]:
    """The names of the built-in scenarios."""

def episode_seed(seed: int, episode: int) -> int:
    """Start-state seed of episode ``episode`` of the stream seeded ``seed`` (episode 0 is ``seed``)."""

def validation_seeds(run_seed: int, episodes: int) -> npt.NDArray[np.uint64]:
    """Start-state seeds of validation episodes ``0..episodes`` of the run seeded ``run_seed``: the
    episodes evasion's snapshot selection plays (``evasion::sim::seeds::validation_episode_seed``)."""

class Game:
    """One game; the evader and/or the pursuers controlled from Python."""

    REWARD_TERMS: ClassVar[list[str]]
    def __init__(
        self,
        scenario: str,
        pursuers: int | None = None,
        time_aware: bool = False,
        evader: str | None = None,
        control_pursuers: bool = False,
    ) -> None: ...
    def reset(self, seed: int | None = None) -> int:
        """Starts an episode and returns its start-state seed: with ``seed``, episode 0 of the
        stream seeded ``seed``; without, the stream's next episode (:func:`episode_seed`)."""
    @property
    def episode_seed(self) -> int | None:
        """The start-state seed of the episode being played (None before the first reset)."""
    def step(
        self, evader_action: int, pursuer_actions: npt.NDArray[np.int64] | None = None
    ) -> tuple[list[float], str | None, float]:
        """One step: (reward terms as ``REWARD_TERMS``, outcome or None, swept closest distance)."""
    def observe(self, out: npt.NDArray[np.float32]) -> None:
        """Writes the evader's observation into ``out``."""
    def observe_pursuer(self, i: int, out: npt.NDArray[np.float32]) -> None:
        """Writes pursuer ``i``'s observation into ``out``."""
    def state(self) -> npt.NDArray[np.float64]:
        """(1 + pursuers) x 4: evader then pursuers; x, y, vx, vy."""
    @property
    def time(self) -> float: ...
    @property
    def step_count(self) -> int: ...
    @property
    def closest_approach(self) -> float: ...
    @property
    def observation_size(self) -> int: ...
    @property
    def pursuer_observation_size(self) -> int: ...
    @property
    def pursuers(self) -> int: ...
    @property
    def evader_controlled(self) -> bool: ...
    @property
    def pursuers_controlled(self) -> bool: ...
    @property
    def scenario_name(self) -> str: ...
    @property
    def half_width(self) -> float: ...
    @property
    def capture_radius(self) -> float: ...
    @property
    def horizon_steps(self) -> int: ...
    @property
    def regime(self) -> str: ...

class Batch:
    """``num_envs`` games stepped together without the GIL, into arrays this object owns."""

    def __init__(
        self,
        scenario: str,
        num_envs: int,
        pursuers: int | None = None,
        time_aware: bool = False,
        threads: int = 1,
    ) -> None: ...
    def reset(self, seeds: npt.NDArray[np.uint64]) -> None:
        """Starts env i's seed stream at ``seeds[i]``; writes ``observations``."""
    def step(self, actions: npt.NDArray[np.int64]) -> None:
        """Steps every env (next-step autoreset); writes every buffer in place."""
    @property
    def observations(self) -> npt.NDArray[np.float32]: ...
    @property
    def rewards(self) -> npt.NDArray[np.float64]: ...
    @property
    def terminated(self) -> npt.NDArray[np.bool_]: ...
    @property
    def truncated(self) -> npt.NDArray[np.bool_]: ...
    @property
    def outcomes(self) -> npt.NDArray[np.uint8]: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def observation_size(self) -> int: ...
    @property
    def threads(self) -> int: ...

def evaluate(
    player: str,
    scenario: str | None = None,
    episodes: int = 100,
    seed_base: int = 0,
    any_scenario: bool = False,
) -> dict[str, object]:
    """``evasion eval --json``'s summary of ``player`` on the CLI's held-out episodes."""

class Policy:
    """A saved policy (``policies/*.bin``) played greedily from observations."""

    @staticmethod
    def load(path: str, scenario: str | None = None, any_scenario: bool = False) -> Policy:
        """Loads ``path`` (a file, run folder or shipped name), checked against ``scenario``
        (default: the one it was trained on); another scenario needs ``any_scenario=True``."""
    def __repr__(self) -> str:
        """What the file holds, as ``evasion info`` prints it."""
    @property
    def path(self) -> str: ...
    @overload
    def act(self, obs: npt.NDArray[np.float32]) -> int: ...
    @overload
    def act(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.int64]: ...
    def act(self, obs):
        """The greedy action of one observation (int), or of a batch (int64 array)."""
    @property
    def observation_size(self) -> int: ...
    @property
    def decision_interval(self) -> int:
        """Env steps each decision holds: ask ``act`` at steps 0, k, 2k, ... and hold its answer."""
    @property
    def learner(self) -> str: ...
    @property
    def scenario(self) -> str: ...
