"""JAX (jit, CPU, one thread): DQN updates/s and greedy-action latency.

One update = target forward on next_obs, TD targets r + 0.9 (1 - done) max_a Q_target, online forward
on obs, Huber loss on Q(s, a), backward, global-norm gradient clip at 10, Adam step; batch 64, ReLU
MLPs 20-64-64-5 and 20-256-256-5, float32. "fused16" runs 16 updates (16 minibatches) inside one
`lax.scan`, so one Python dispatch covers 16 updates. Greedy latency: jitted argmax Q(obs) for one
observation on 20-64-64-5, including the transfer of the action back to Python.
"""
import common  # noqa: F401  (one-thread settings first)

import time
import statistics

import jax
import jax.numpy as jnp
import numpy as np

BATCH, GAMMA, CLIP, LR = 64, 0.9, 10.0, 1e-6


def init_mlp(sizes, key):
    params = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
        key, sub = jax.random.split(key)
        bound = 1.0 / np.sqrt(fan_in)
        params.append((jax.random.uniform(sub, (fan_in, fan_out), jnp.float32, -bound, bound),
                       jnp.zeros(fan_out, jnp.float32)))
    return params


def mlp(params, x):
    for w, b in params[:-1]:
        x = jax.nn.relu(x @ w + b)
    w, b = params[-1]
    return x @ w + b


def loss_fn(params, target_params, batch):
    obs, actions, rewards, next_obs, done = batch
    next_q = mlp(target_params, next_obs).max(axis=1)
    targets = jax.lax.stop_gradient(rewards + GAMMA * (1.0 - done) * next_q)
    q = jnp.take_along_axis(mlp(params, obs), actions[:, None], axis=1)[:, 0]
    err = q - targets
    return jnp.mean(jnp.where(jnp.abs(err) <= 1.0, 0.5 * err**2, jnp.abs(err) - 0.5))


def update(state, batch):
    params, target_params, m, v, t = state
    loss, grads = jax.value_and_grad(loss_fn)(params, target_params, batch)
    norm = jnp.sqrt(sum(jnp.sum(g**2) for g in jax.tree.leaves(grads)))
    grads = jax.tree.map(lambda g: g * jnp.minimum(1.0, CLIP / (norm + 1e-6)), grads)
    t = t + 1
    m = jax.tree.map(lambda m, g: 0.9 * m + 0.1 * g, m, grads)
    v = jax.tree.map(lambda v, g: 0.999 * v + 0.001 * g * g, v, grads)
    scale = LR * jnp.sqrt(1 - 0.999**t) / (1 - 0.9**t)
    params = jax.tree.map(lambda p, m, v: p - scale * m / (jnp.sqrt(v) + 1e-8), params, m, v)
    return (params, target_params, m, v, t), loss


def random_batch(key, lead=()):
    k = jax.random.split(key, 5)
    return (jax.random.uniform(k[0], lead + (BATCH, 20), minval=-1, maxval=1),
            jax.random.randint(k[1], lead + (BATCH,), 0, 5),
            jax.random.uniform(k[2], lead + (BATCH,), minval=-1, maxval=1),
            jax.random.uniform(k[3], lead + (BATCH, 20), minval=-1, maxval=1),
            (jax.random.uniform(k[4], lead + (BATCH,)) < 0.05).astype(jnp.float32))


def updates_per_second(sizes, fused):
    params = init_mlp(sizes, jax.random.PRNGKey(0))
    zeros = lambda: jax.tree.map(jnp.zeros_like, params)
    state = (params, jax.tree.map(jnp.copy, params), zeros(), zeros(), jnp.float32(0))
    if fused:
        batches = random_batch(jax.random.PRNGKey(1), (fused,))
        step = jax.jit(lambda s, b: jax.lax.scan(update, s, b), donate_argnums=0)
    else:
        batches = random_batch(jax.random.PRNGKey(1))
        step = jax.jit(update, donate_argnums=0)
    calls = 2000 // (fused or 1) if sizes[1] <= 64 else 400 // (fused or 1)
    holder = [state]

    def run():
        s = holder[0]
        for _ in range(calls):
            s, loss = step(s, batches)
        loss.block_until_ready()
        holder[0] = s

    return common.median_rate(run, calls * (fused or 1), repeats=7, warmup=2)


def greedy_latency_us():
    params = init_mlp([20, 64, 64, 5], jax.random.PRNGKey(2))
    act = jax.jit(lambda p, o: jnp.argmax(mlp(p, o)))
    obs = [jnp.asarray(np.random.default_rng(k).uniform(-1, 1, 20), jnp.float32) for k in range(64)]
    calls, times = 2000, []
    for repeat in range(8):
        start = time.perf_counter()
        for k in range(calls):
            int(act(params, obs[k % 64]))
        if repeat:  # the first pass compiles and warms up
            times.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(times)


if __name__ == "__main__":
    for sizes in ([20, 64, 64, 5], [20, 256, 256, 5]):
        label = "-".join(map(str, sizes))
        common.report(f"jax_dqn_update_{label}", updates_per_second(sizes, 0), "updates/s")
        common.report(f"jax_dqn_update_{label}_fused16", updates_per_second(sizes, 16), "updates/s")
    common.report("jax_greedy_action_20-64-64-5", greedy_latency_us(), "us")
