"""CleanRL-style PPO on the native vector env (next-step autoreset: the step after an episode ends
is a reset step whose action is ignored, so it is masked out of the loss).

    python python/examples/cleanrl_ppo_vector.py --num-envs 256 --iterations 50
"""

import argparse

import numpy as np
import torch
import torch.nn as nn

import evasion

p = argparse.ArgumentParser()
p.add_argument("--scenario", default="slow-3")
p.add_argument("--num-envs", type=int, default=256)
p.add_argument("--num-steps", type=int, default=64)
p.add_argument("--iterations", type=int, default=50)
a = p.parse_args()
gamma, lam, clip, epochs, minibatches = 0.99, 0.95, 0.2, 4, 4

envs = evasion.VectorEnv(a.scenario, num_envs=a.num_envs)
size = envs.single_observation_space.shape[0]
layer = lambda i, o: nn.Sequential(nn.Linear(i, o), nn.Tanh())  # noqa: E731
actor = nn.Sequential(layer(size, 64), layer(64, 64), nn.Linear(64, 5))
critic = nn.Sequential(layer(size, 64), layer(64, 64), nn.Linear(64, 1))
opt = torch.optim.Adam([*actor.parameters(), *critic.parameters()], lr=2.5e-4)

T, N = a.num_steps, a.num_envs
obs_b, act_b, logp_b = torch.zeros(T, N, size), torch.zeros(T, N, dtype=torch.long), torch.zeros(T, N)
rew_b, done_b, val_b, valid_b = torch.zeros(T, N), torch.zeros(T, N), torch.zeros(T, N), torch.zeros(T, N)
obs, _ = envs.reset(seed=0)
next_obs, resetting = torch.tensor(obs), torch.zeros(N)
for it in range(a.iterations):
    for t in range(T):
        obs_b[t], valid_b[t] = next_obs, 1 - resetting
        with torch.no_grad():
            dist = torch.distributions.Categorical(logits=actor(next_obs))
            act_b[t] = dist.sample()
            logp_b[t], val_b[t] = dist.log_prob(act_b[t]), critic(next_obs).squeeze(-1)
        obs, rew, term, trunc, info = envs.step(act_b[t].numpy())
        rew_b[t], done_b[t] = torch.tensor(rew), torch.tensor(term | trunc, dtype=torch.float32)
        next_obs, resetting = torch.tensor(obs), done_b[t].clone()
    with torch.no_grad():  # GAE; a done step does not bootstrap, a reset step carries nothing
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
            ad = (b_adv[idx] - b_adv[idx].mean()) / (b_adv[idx].std() + 1e-8)
            pg = -torch.min(ratio * ad, ratio.clamp(1 - clip, 1 + clip) * ad)
            v = (critic(b_obs[idx]).squeeze(-1) - b_ret[idx]) ** 2
            m = b_valid[idx]
            loss = ((pg + 0.5 * v - 0.01 * dist.entropy()) * m).sum() / m.sum()
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_([*actor.parameters(), *critic.parameters()], 0.5)
            opt.step()
    ends = done_b.sum().item()
    print(f"iteration {it}: {int(ends)} episodes ended, mean step reward {(rew_b * valid_b).sum() / valid_b.sum():.3f}")
