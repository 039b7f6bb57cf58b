"""PyTorch (CPU, one thread): DQN updates/s and greedy-action latency.

One update = target forward on next_obs under no_grad, TD targets r + 0.9 (1 - done) max_a Q_target,
online forward on obs, Huber (smooth L1) loss on Q(s, a), backward, clip_grad_norm_ at 10,
torch.optim.Adam step; batch 64, ReLU MLPs 20-64-64-5 and 20-256-256-5, float32. Greedy latency:
argmax Q(obs) for one observation on 20-64-64-5 under no_grad, `.item()` included.
"""
import common  # noqa: F401  (one-thread settings first)

import copy
import statistics
import time

import torch
from torch import nn

torch.set_num_threads(1)
torch.manual_seed(0)
BATCH, GAMMA, CLIP = 64, 0.9, 10.0


def make_mlp(sizes):
    layers = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(fan_in, fan_out), nn.ReLU()]
    return nn.Sequential(*layers[:-1])


def updates_per_second(sizes):
    online = make_mlp(sizes)
    target = copy.deepcopy(online)
    opt = torch.optim.Adam(online.parameters(), lr=1e-6)
    obs, next_obs = torch.rand(BATCH, 20) * 2 - 1, torch.rand(BATCH, 20) * 2 - 1
    actions = torch.randint(0, 5, (BATCH, 1))
    rewards = torch.rand(BATCH) * 2 - 1
    done = (torch.rand(BATCH) < 0.05).float()
    count = 2000 if sizes[1] <= 64 else 400

    def run():
        for _ in range(count):
            with torch.no_grad():
                targets = rewards + GAMMA * (1 - done) * target(next_obs).max(dim=1).values
            q = online(obs).gather(1, actions).squeeze(1)
            loss = nn.functional.smooth_l1_loss(q, targets)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(online.parameters(), CLIP)
            opt.step()

    return common.median_rate(run, count, repeats=7, warmup=1)


def greedy_latency_us():
    net = make_mlp([20, 64, 64, 5])
    observations = [torch.rand(20) * 2 - 1 for _ in range(64)]
    calls, times = 5000, []
    with torch.no_grad():
        for repeat in range(8):
            start = time.perf_counter()
            for k in range(calls):
                net(observations[k % 64]).argmax().item()
            if repeat:  # the first pass warms up
                times.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(times)


if __name__ == "__main__":
    for sizes in ([20, 64, 64, 5], [20, 256, 256, 5]):
        label = "-".join(map(str, sizes))
        common.report(f"torch_dqn_update_{label}", updates_per_second(sizes), "updates/s")
    common.report("torch_greedy_action_20-64-64-5", greedy_latency_us(), "us")
