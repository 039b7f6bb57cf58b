"""numpy tabular Q-learning update: Q[s, a] += lr (r + g max_a' Q[s', a'] - Q[s, a]), updates/s.

Q is float32, 20,736 states x 5 actions (as in our qtable bench); transitions (s, a, r, s') are
drawn at random beforehand.
`loop`: one transition at a time in a Python loop (the sequential rule exactly).
`add_at`: a batch of 65536 transitions at once, TD errors from the Q before the batch, summed into
Q with np.add.at (repeats accumulate). `fancy`: the same with `Q[s, a] += ...` fancy indexing
(repeats keep the last write). The batched forms are the fastest numpy can do, not the same rule.
"""
import common  # noqa: F401  (one-thread settings first)

import numpy as np

STATES, ACTIONS, LR, GAMMA = 20_736, 5, 0.1, 0.9


def transitions(count, rng):
    return (rng.integers(0, STATES, count), rng.integers(0, ACTIONS, count),
            rng.uniform(-1, 1, count).astype(np.float32), rng.integers(0, STATES, count))


def main():
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (STATES, ACTIONS)).astype(np.float32)

    s, a, r, s2 = transitions(20_000, rng)
    s, a, s2, r = s.tolist(), a.tolist(), s2.tolist(), r.tolist()

    def loop():
        for i in range(len(s)):
            q[s[i], a[i]] += LR * (r[i] + GAMMA * q[s2[i]].max() - q[s[i], a[i]])

    common.report("numpy_tabular_loop", common.median_rate(loop, len(s), repeats=5), "updates/s")

    bs, ba, br, bs2 = transitions(65_536, rng)

    def add_at():
        td = br + GAMMA * q[bs2].max(axis=1) - q[bs, ba]
        np.add.at(q, (bs, ba), LR * td)

    def fancy():
        q[bs, ba] += LR * (br + GAMMA * q[bs2].max(axis=1) - q[bs, ba])

    common.report("numpy_tabular_add_at", common.median_rate(add_at, len(bs), repeats=15), "updates/s")
    common.report("numpy_tabular_fancy", common.median_rate(fancy, len(bs), repeats=15), "updates/s")


if __name__ == "__main__":
    main()
