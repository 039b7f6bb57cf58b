"""stable-baselines3 DQN on CartPole-v1, the whole training loop: env steps/s.

DQN("MlpPolicy") with its default 64-64 MLP, train_freq=4, learning_starts=1000, batch 32, one
gradient step per train call, device cpu, one torch thread; 20,000 env steps per run, model
construction not timed. Median over 3 runs.
"""
import common  # noqa: F401  (one-thread settings first)

import time
import statistics

import torch
from stable_baselines3 import DQN

torch.set_num_threads(1)
STEPS = 20_000


def one_run(seed):
    model = DQN("MlpPolicy", "CartPole-v1", train_freq=4, learning_starts=1000,
                device="cpu", seed=seed, verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=STEPS)
    return STEPS / (time.perf_counter() - start)


if __name__ == "__main__":
    rates = [one_run(seed) for seed in range(3)]
    common.report("sb3_dqn_cartpole", statistics.median(rates), "steps/s")
