"""Stable-Baselines3 DQN on the Gymnasium env, then a greedy evaluation.

    python python/examples/sb3_dqn.py --steps 200000
"""

import argparse

import gymnasium
from stable_baselines3 import DQN

import evasion  # noqa: F401  (registers evasion/<scenario>-v0)

parser = argparse.ArgumentParser()
parser.add_argument("--scenario", default="slow-3")
parser.add_argument("--steps", type=int, default=100_000)
parser.add_argument("--episodes", type=int, default=20)
args = parser.parse_args()

env = gymnasium.make(f"evasion/{args.scenario}-v0")
model = DQN("MlpPolicy", env, gamma=0.99, learning_starts=1000, exploration_fraction=0.2, seed=0, verbose=1)
model.learn(total_timesteps=args.steps)

escaped = 0
for i in range(args.episodes):
    obs, _ = env.reset(seed=1_000_000 + i)
    terminated = False
    while not terminated:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
    escaped += info["outcome"] == "escaped"
print(f"greedy success over {args.episodes} episodes: {escaped / args.episodes:.2f}")
