"""Env steps per second from Python, random actions, one core: our vector env at 1, 64, 1024 and
4096 envs and our single Gymnasium env (slow-3: voronoi pursuers, n = 3), MPE2 simple_tag (3
adversaries) through PettingZoo's parallel API, and Gymnasium's CartPole-v1 in SyncVectorEnv.

Prints `name value unit` lines, each the median of REPEATS timed runs; actions are drawn
beforehand so only stepping is timed; episode resets are included. Run by benches/python_steps.sh.
"""

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402

import evasion  # noqa: E402

REPEATS = 5


def median_rate(run, steps):
    rates = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        run()
        rates.append(steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def vector_env(num_envs):
    venv = evasion.VectorEnv("slow-3", num_envs=num_envs, threads=1)
    venv.reset(seed=0)
    calls = max(20, 400_000 // num_envs)
    actions = np.random.default_rng(0).integers(0, 5, size=(calls, num_envs))

    def run():
        for a in actions:
            venv.step(a)

    return median_rate(run, calls * num_envs)


def single_env():
    env = evasion.make("slow-3")
    env.reset(seed=0)
    steps = 40_000
    actions = np.random.default_rng(0).integers(0, 5, size=steps).tolist()

    def run():
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()

    return median_rate(run, steps)


def cartpole_sync(num_envs=64):
    venv = gymnasium.vector.SyncVectorEnv([lambda: gymnasium.make("CartPole-v1") for _ in range(num_envs)])
    venv.reset(seed=0)
    calls = 300
    actions = np.random.default_rng(0).integers(0, 2, size=(calls, num_envs))

    def run():
        for a in actions:
            venv.step(a)

    return median_rate(run, calls * num_envs)


def mpe_simple_tag(adversaries=3):
    from mpe2 import simple_tag_v3

    env = simple_tag_v3.parallel_env(num_good=1, num_adversaries=adversaries, num_obstacles=0, max_cycles=400)
    env.reset(seed=0)
    agents = list(env.possible_agents)
    steps = 3000
    actions = np.random.default_rng(0).integers(0, 5, size=(steps, len(agents)))
    seed = [0]

    def run():
        for t in range(steps):
            if not env.agents:
                seed[0] += 1
                env.reset(seed=seed[0])
            env.step({a: int(actions[t, i]) for i, a in enumerate(agents) if a in env.agents})

    return median_rate(run, steps)


def main():
    for n in (1, 64, 1024, 4096):
        print(f"evasion_vector_{n} {vector_env(n):.0f} steps/s", flush=True)
    print(f"evasion_single {single_env():.0f} steps/s", flush=True)
    print(f"cartpole_sync_64 {cartpole_sync():.0f} steps/s", flush=True)
    try:
        print(f"mpe_simple_tag_3adv {mpe_simple_tag():.0f} steps/s", flush=True)
    except ImportError as e:
        print(f"mpe_simple_tag_3adv missing ({e})", file=sys.stderr)


if __name__ == "__main__":
    main()
