"""A batched numpy point-mass pursuit env, the same game as our simulator: env steps/s.

1024 envs step together (one env step = one env advanced once, so a batch step counts 1024).
Scenario slow-3 numbers: L = 1500 m, dt = 1 s, m = 3.8 kg, k_d = 0.127, evader 0.3 g / 15 m/s,
pursuers 0.12 g / 16 m/s, capture radius 20 m, horizon 400 steps. Per step: the evader takes a random
one of 5 actions (idle, +y, -y, -x, +x); each pursuer steers by pure pursuit (velocity tracker with
drag feed-forward, |u| <= 1); every body does v += (u a - k/m v) dt with |v| clamped and
x += v_old dt, walls stop the body and zero the velocity into them; a swept (closest approach over
the step) capture check; captured or timed-out envs are reset in place. float64 throughout.
"""
import common  # noqa: F401  (one-thread settings first)

import numpy as np

ENVS, PURSUERS, BATCH_STEPS = 1024, 3, 200
L, DT, DRAG, CAPTURE, HORIZON = 1500.0, 1.0, 0.127 / 3.8, 20.0, 400
EVADER_ACCEL, EVADER_VMAX = 0.3 * 9.8, 15.0
PURSUER_ACCEL, PURSUER_VMAX = 0.12 * 9.8, 16.0
ACTIONS = np.array([[0, 0], [0, 1], [0, -1], [-1, 0], [1, 0]], dtype=np.float64)


def clamp_norm(v, limit):
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v * np.minimum(1.0, limit / np.maximum(norm, 1e-12))


def advance(pos, vel, drive, accel, vmax):
    """Explicit Euler point mass with speed clamp and walls; returns new (pos, vel)."""
    new_vel = clamp_norm(vel + (drive * accel - vel * DRAG) * DT, vmax)
    new_pos = pos + vel * DT
    over, under = new_pos > L, new_pos < -L
    new_pos = np.clip(new_pos, -L, L)
    new_vel = np.where(over, np.minimum(new_vel, 0.0), new_vel)
    new_vel = np.where(under, np.maximum(new_vel, 0.0), new_vel)
    return new_pos, new_vel


class Batch:
    def __init__(self, rng):
        self.rng = rng
        self.e_pos = np.zeros((ENVS, 2))
        self.e_vel = np.zeros((ENVS, 2))
        self.p_pos = np.zeros((ENVS, PURSUERS, 2))
        self.p_vel = np.zeros((ENVS, PURSUERS, 2))
        self.t = np.zeros(ENVS, dtype=np.int64)
        self.reset(np.ones(ENVS, dtype=bool))

    def reset(self, mask):
        k = int(mask.sum())
        self.e_pos[mask] = self.rng.uniform(-L, L, (k, 2))
        self.p_pos[mask] = self.rng.uniform(-L, L, (k, PURSUERS, 2))
        self.e_vel[mask] = 0.0
        self.p_vel[mask] = 0.0
        self.t[mask] = 0

    def step(self, action):
        # Pure pursuit on the state before the step (everyone decides, then everyone moves).
        to_evader = self.e_pos[:, None, :] - self.p_pos
        desired = to_evader / np.maximum(np.linalg.norm(to_evader, axis=-1, keepdims=True), 1e-12)
        needed = (desired * PURSUER_VMAX - self.p_vel) / DT + self.p_vel * DRAG
        p_drive = clamp_norm(needed / PURSUER_ACCEL, 1.0)
        r0 = -to_evader
        self.e_pos, self.e_vel = advance(self.e_pos, self.e_vel, ACTIONS[action], EVADER_ACCEL, EVADER_VMAX)
        self.p_pos, self.p_vel = advance(self.p_pos, self.p_vel, p_drive, PURSUER_ACCEL, PURSUER_VMAX)
        # Swept capture: closest approach of the pursuer-evader offset over the step.
        r1 = self.p_pos - self.e_pos[:, None, :]
        d = r1 - r0
        tau = np.clip(-(r0 * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-12), 0.0, 1.0)
        min_dist = np.linalg.norm(r0 + d * tau[..., None], axis=-1).min(axis=1)
        self.t += 1
        done = (min_dist <= CAPTURE) | (self.t >= HORIZON)
        if done.any():
            self.reset(done)
        return min_dist, done


def main():
    rng = np.random.default_rng(0)
    env = Batch(rng)
    actions = rng.integers(0, 5, size=(BATCH_STEPS, ENVS))

    def run():
        for t in range(BATCH_STEPS):
            env.step(actions[t])

    common.report("numpy_pointmass_1024envs_3pure", common.median_rate(run, BATCH_STEPS * ENVS), "steps/s")


if __name__ == "__main__":
    main()
