"""PettingZoo MPE2 simple_tag: env steps/s with random actions through the parallel API.

One env step = one `env.step(actions)` call moving every agent (N adversaries + 1 good agent).
num_obstacles=0, discrete actions, max_cycles=400 (our horizon); episode resets are counted in the
time, as in our sim_step bench. Actions are drawn beforehand so only the env is timed.
"""
import common  # noqa: F401  (one-thread settings first)

import numpy as np
from mpe2 import simple_tag_v3

STEPS = 4000


def steps_per_second(adversaries):
    env = simple_tag_v3.parallel_env(
        num_good=1, num_adversaries=adversaries, num_obstacles=0, max_cycles=400
    )
    env.reset(seed=0)
    agents = list(env.possible_agents)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 5, size=(STEPS, len(agents)))
    seed = [0]

    def run():
        for t in range(STEPS):
            if not env.agents:
                seed[0] += 1
                env.reset(seed=seed[0])
            env.step({a: int(actions[t, i]) for i, a in enumerate(agents) if a in env.agents})

    return common.median_rate(run, STEPS, repeats=5)


if __name__ == "__main__":
    for n in (3, 6):
        common.report(f"mpe_simple_tag_{n}adv", steps_per_second(n), "steps/s")
