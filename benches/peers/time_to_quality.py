#!/usr/bin/env python3
"""Time to quality for outside learners on evasion's envs (benches/time_to_quality.sh's rows
sb3-dqn, sb3-ppo, cleanrl-ppo).

    python benches/peers/time_to_quality.py --learner sb3-dqn --scenario slow-3 --seed 1 \\
        --wall-seconds 600 --every 250000 --episodes 1000 --out data/runs/time-to-quality/slow-3-sb3-dqn

Trains the learner with its library's defaults on the observation as is, and every ``--every``
env steps pauses and plays the current greedy policy on the ``--episodes`` validation episodes of
training seed ``--seed`` that evasion's own learners are selected on (``evasion.validation_seeds``):
all at once on one ``evasion.VectorEnv`` with one batched forward per decision, each env's first
episode counted, success = the episode's outcome is ``escaped`` (evasion's ``Outcome::is_success``).
The run stops at the first decision after ``--wall-seconds`` (validation time included; the clock
starts once torch and the library are imported, before the model is built) with a last
validation there. Writes ``DIR/validation.csv`` (wall_s, env_steps, success_rate,
mean_survival_s, validation_s; wall_s from the run's start to the end of that validation) and
``DIR/run.json`` (settings, versions, totals).

Action repeat: in the slow regime each decision holds its action 4 env steps, as evasion's tuned
slow-regime learners do (the reward of a decision is the sum of its steps'); 1 in the fast regime,
as there. Env steps are simulator steps (a decision of 4 is 4). One thread: OMP/MKL and torch.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import csv
import json
import pathlib
import platform
import sys
import time

import numpy as np

import evasion

LEARNERS = ("sb3-dqn", "sb3-ppo", "cleanrl-ppo")
SLOW_REPEAT = 4


def action_repeat(scenario: str) -> int:
    """Env steps a decision holds: 4 in the slow regime (evasion's tuned preset), else 1."""
    return SLOW_REPEAT if evasion.make(scenario).game.regime == "slow" else 1


class Validator:
    """Greedy play of ``act`` (a batch of observations to a batch of actions) on the validation
    episodes: env ``i`` of one vector env starts at ``seeds[i]``, decisions at env steps 0, k, 2k,
    .. of each episode; each env's first episode is the one counted (the env autoresets after)."""

    def __init__(self, scenario: str, seeds: np.ndarray, repeat: int) -> None:
        self.seeds = np.asarray(seeds, dtype=np.uint64)
        self.repeat = repeat
        self.envs = evasion.VectorEnv(scenario, num_envs=len(self.seeds))
        game = evasion.make(scenario).game
        game.reset(0)
        game.step(0)
        self.step_s = game.time  # one env step's duration (s)

    def __call__(self, act) -> tuple[float, float]:
        """Success rate and mean survival (s) of ``act`` on the validation episodes."""
        n = len(self.seeds)
        obs, _ = self.envs.reset(seed=self.seeds)
        outcome = np.zeros(n, np.uint8)
        steps = np.zeros(n, np.int64)
        done = np.zeros(n, bool)
        actions = np.zeros(n, np.int64)
        t = 0
        while not done.all():
            if t % self.repeat == 0:
                actions = np.asarray(act(obs), dtype=np.int64).reshape(n)
            obs, _, term, trunc, info = self.envs.step(actions)
            t += 1
            steps[~done] = t
            ended = (term | trunc) & ~done
            outcome[ended] = info["outcome"][ended]
            done |= ended
        return float(np.mean(outcome == 2)), float(np.mean(steps) * self.step_s)


class Run:
    """The clock, the env-step count, the validation schedule and the log of one run."""

    def __init__(self, args, validate: Validator) -> None:
        self.start = time.monotonic()
        self.args = args
        self.validate = validate
        self.env_steps = 0
        self.decisions = 0
        self.next_check = args.every
        self.validation_s = 0.0
        self.rows: list[dict] = []
        self.out = pathlib.Path(args.out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.csv = open(self.out / "validation.csv", "w", newline="")
        self.writer = csv.writer(self.csv)
        self.writer.writerow(["wall_s", "env_steps", "success_rate", "mean_survival_s", "validation_s"])
        self.csv.flush()

    def wall(self) -> float:
        return time.monotonic() - self.start

    def out_of_time(self) -> bool:
        return self.wall() >= self.args.wall_seconds

    def maybe_check(self, act, final: bool = False) -> None:
        """Validates when the env steps passed the next multiple of ``every`` (or ``final``)."""
        if not final and self.env_steps < self.next_check:
            return
        while self.next_check <= self.env_steps:
            self.next_check += self.args.every
        t0 = time.monotonic()
        success, survival = self.validate(act)
        spent = time.monotonic() - t0
        self.validation_s += spent
        row = dict(wall_s=self.wall(), env_steps=self.env_steps, success_rate=success,
                   mean_survival_s=survival, validation_s=spent)
        self.rows.append(row)
        self.writer.writerow([f"{row['wall_s']:.2f}", self.env_steps, f"{success:.3f}", f"{survival:.3f}", f"{spent:.2f}"])
        self.csv.flush()
        if not self.args.quiet:
            print(f"{row['wall_s']:8.1f} s  {self.env_steps:>10} env steps  success {success:.3f}  "
                  f"(validation {spent:.1f} s)", flush=True)

    def finish(self, act, settings: dict) -> None:
        if not self.rows or self.rows[-1]["env_steps"] != self.env_steps:
            self.maybe_check(act, final=True)
        self.csv.close()
        import torch

        best = max(self.rows, key=lambda r: r["success_rate"])
        wall = self.wall()
        info = dict(
            learner=self.args.learner, scenario=self.args.scenario, seed=self.args.seed,
            wall_seconds_budget=self.args.wall_seconds, every=self.args.every, episodes=self.args.episodes,
            env_steps=self.env_steps, decisions=self.decisions, wall_s=wall,
            validation_s=self.validation_s, training_s=wall - self.validation_s,
            best_success=best["success_rate"], best_env_steps=best["env_steps"],
            settings=settings, python=platform.python_version(), torch=torch.__version__,
            torch_threads=torch.get_num_threads(),
        )
        try:
            import stable_baselines3

            info["stable_baselines3"] = stable_baselines3.__version__
        except ImportError:
            pass
        (self.out / "run.json").write_text(json.dumps(info, indent=1) + "\n")


def held_env(scenario: str, repeat: int, run: Run):
    """The Gymnasium env with each action held ``repeat`` env steps (rewards summed), counting
    env steps and decisions into ``run``."""
    import gymnasium as gym

    class ActionRepeat(gym.Wrapper):
        def step(self, action):
            total = 0.0
            for _ in range(repeat):
                obs, reward, terminated, truncated, info = self.env.step(action)
                run.env_steps += 1
                total += reward
                if terminated or truncated:
                    break
            run.decisions += 1
            return obs, total, terminated, truncated, info

    return ActionRepeat(gym.make(f"evasion/{scenario}-v0"))


def sb3_callback(run: Run, act):
    from stable_baselines3.common.callbacks import BaseCallback

    class Check(BaseCallback):
        def _on_step(self) -> bool:
            run.maybe_check(act)
            return not run.out_of_time()

    return Check()


def train_sb3(args, run: Run, repeat: int) -> dict:
    import torch
    from stable_baselines3 import DQN, PPO
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    if args.learner == "sb3-dqn":
        env = held_env(args.scenario, repeat, run)
        # SB3's defaults (MlpPolicy 64-64, lr 1e-4, buffer 1M, batch 32, train_freq 4, target
        # update 10k, exploration 1 -> 0.05 over 10% of total_timesteps, learning_starts 100).
        # total_timesteps (decisions) sets the exploration schedule only: the run stops at the
        # wall budget (a stop past it is not an error: epsilon stays at 0.05).
        kwargs: dict = {}
        model = DQN("MlpPolicy", env, seed=args.seed, verbose=0, **kwargs)
        total = args.total_decisions
    else:
        n_envs = 4
        env = make_vec_env(lambda: held_env(args.scenario, repeat, run), n_envs=n_envs, seed=args.seed)
        kwargs = dict(n_envs=n_envs)  # SB3's PPO defaults otherwise: n_steps 2048, batch 64, 10 epochs
        model = PPO("MlpPolicy", env, seed=args.seed, verbose=0)
        total = 10**12  # constant learning rate and clip range: the total changes nothing
    policy = model.policy

    def act(obs):
        with torch.no_grad():
            return policy._predict(torch.as_tensor(obs), deterministic=True).numpy()

    model.learn(total_timesteps=total, callback=sb3_callback(run, act))
    policy.set_training_mode(False)
    return act, dict(kwargs, total_timesteps=int(total), repeat=repeat, gamma=model.gamma)


class HeldVector:
    """``evasion.VectorEnv`` with each decision held ``repeat`` env steps, as the training side
    of CleanRL-style PPO sees it: same-step autoreset at the decision level (a decision in which
    an env's episode ended reports done with the summed reward of that episode's steps; the next
    decision starts the new episode). An episode ended on a decision's last step has its reset
    (the vector env's next-step autoreset) in the next decision, which was chosen on the last
    observation: that decision is returned as not ``valid`` and left out of the loss, as
    python/examples/cleanrl_ppo_vector.py masks reset steps (without a repeat that is all there
    is). With a repeat, a new episode's first env steps may still play the ended decision's
    action (up to repeat - 2 of them): training only, once per episode at most; validation plays
    exact decisions."""

    def __init__(self, scenario: str, num_envs: int, repeat: int, run: Run) -> None:
        self.envs = evasion.VectorEnv(scenario, num_envs=num_envs)
        self.n, self.repeat, self.run = num_envs, repeat, run
        self.resetting = np.zeros(num_envs, bool)

    def reset(self, seed: int):
        obs, _ = self.envs.reset(seed=seed)
        self.resetting[:] = False
        return obs.copy()

    def step(self, actions: np.ndarray):
        valid = ~self.resetting
        total = np.zeros(self.n)
        ended = np.zeros(self.n, bool)
        for _ in range(self.repeat):
            obs, reward, term, trunc, _ = self.envs.step(actions)
            self.run.env_steps += int(self.n - self.resetting.sum())
            total += np.where(ended, 0.0, reward)
            done = term | trunc
            ended |= done
            self.resetting = done.copy()
        self.run.decisions += self.n
        return obs.copy(), total, ended, valid


def train_cleanrl(args, run: Run, repeat: int) -> dict:
    """PPO as in python/examples/cleanrl_ppo_vector.py (CleanRL's ppo.py: tanh 64-64 actor and
    critic, Adam 2.5e-4, GAE 0.99/0.95, clip 0.2, 4 epochs of 4 minibatches, entropy 0.01, value
    0.5, grad norm 0.5, advantages normalised per minibatch) on 256 envs x 64 decisions."""
    import torch
    import torch.nn as nn

    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    num_envs, num_steps = 256, 64
    gamma, lam, clip, epochs, minibatches, lr = 0.99, 0.95, 0.2, 4, 4, 2.5e-4
    envs = HeldVector(args.scenario, num_envs, repeat, run)
    size = envs.envs.single_observation_space.shape[0]
    layer = lambda i, o: nn.Sequential(nn.Linear(i, o), nn.Tanh())  # noqa: E731
    actor = nn.Sequential(layer(size, 64), layer(64, 64), nn.Linear(64, 5))
    critic = nn.Sequential(layer(size, 64), layer(64, 64), nn.Linear(64, 1))
    params = [*actor.parameters(), *critic.parameters()]
    opt = torch.optim.Adam(params, lr=lr, eps=1e-5)

    def act(obs):
        with torch.no_grad():
            return actor(torch.as_tensor(obs)).argmax(-1).numpy()

    T, N = num_steps, num_envs
    obs_b, act_b, logp_b = torch.zeros(T, N, size), torch.zeros(T, N, dtype=torch.long), torch.zeros(T, N)
    rew_b, done_b, val_b, valid_b = torch.zeros(T, N), torch.zeros(T, N), torch.zeros(T, N), torch.zeros(T, N)
    next_obs = torch.tensor(envs.reset(seed=args.seed))
    while not run.out_of_time():
        for t in range(T):
            obs_b[t] = next_obs
            with torch.no_grad():
                dist = torch.distributions.Categorical(logits=actor(next_obs))
                act_b[t] = dist.sample()
                logp_b[t], val_b[t] = dist.log_prob(act_b[t]), critic(next_obs).squeeze(-1)
            obs, rew, done, valid = envs.step(act_b[t].numpy())
            rew_b[t], done_b[t] = torch.tensor(rew), torch.tensor(done, dtype=torch.float32)
            valid_b[t] = torch.tensor(valid, dtype=torch.float32)
            next_obs = torch.tensor(obs)
            run.maybe_check(act)
        with torch.no_grad():  # GAE; a done decision does not bootstrap, an invalid one carries nothing
            adv, last = torch.zeros(T, N), torch.zeros(N)
            next_val = critic(next_obs).squeeze(-1)
            for t in reversed(range(T)):
                nonterminal = 1 - done_b[t]
                delta = rew_b[t] + gamma * next_val * nonterminal - val_b[t]
                last = (delta + gamma * lam * nonterminal * last) * valid_b[t]
                adv[t], next_val = last, val_b[t]
            ret = adv + val_b
        flat = lambda x: x.reshape(T * N, *x.shape[2:])  # noqa: E731
        b_obs, b_act, b_logp, b_adv, b_ret, b_valid = map(flat, (obs_b, act_b, logp_b, adv, ret, valid_b))
        for _ in range(epochs):
            for idx in torch.randperm(T * N).chunk(minibatches):
                dist = torch.distributions.Categorical(logits=actor(b_obs[idx]))
                ratio = (dist.log_prob(b_act[idx]) - b_logp[idx]).exp()
                m = b_valid[idx]
                mean = (b_adv[idx] * m).sum() / m.sum()
                std = (((b_adv[idx] - mean) ** 2 * m).sum() / m.sum()).sqrt()
                ad = (b_adv[idx] - mean) / (std + 1e-8)
                pg = -torch.min(ratio * ad, ratio.clamp(1 - clip, 1 + clip) * ad)
                v = 0.5 * (critic(b_obs[idx]).squeeze(-1) - b_ret[idx]) ** 2
                loss = ((pg + 0.5 * v - 0.01 * dist.entropy()) * m).sum() / m.sum()
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(params, 0.5)
                opt.step()
    return act, dict(num_envs=num_envs, num_steps=num_steps, gamma=gamma, gae_lambda=lam, clip=clip,
                     epochs=epochs, minibatches=minibatches, learning_rate=lr, repeat=repeat)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--learner", choices=LEARNERS, required=True)
    p.add_argument("--scenario", default="slow-3")
    p.add_argument("--seed", type=int, default=1, help="training seed: the validation episodes' run seed too")
    p.add_argument("--wall-seconds", type=float, default=900)
    p.add_argument("--every", type=int, default=250_000, help="env steps between validations")
    p.add_argument("--episodes", type=int, default=1000, help="validation episodes")
    p.add_argument("--total-decisions", type=int, default=250_000,
                   help="SB3 DQN's total_timesteps (decisions), which sets its exploration schedule "
                   "(10%% of it); about what it reaches in 500 s on a 2-core EPYC")
    p.add_argument("--out", required=True)
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    # The libraries are loaded before the clock starts (torch's import takes seconds); building
    # the model and its buffers is inside it.
    import torch  # noqa: F401

    if args.learner.startswith("sb3-"):
        import stable_baselines3  # noqa: F401
    repeat = action_repeat(args.scenario)
    validator = Validator(args.scenario, evasion.validation_seeds(args.seed, args.episodes), repeat)
    run = Run(args, validator)
    if args.learner == "cleanrl-ppo":
        act, settings = train_cleanrl(args, run, repeat)
    else:
        act, settings = train_sb3(args, run, repeat)
    run.finish(act, settings)
    return 0


if __name__ == "__main__":
    sys.exit(main())
