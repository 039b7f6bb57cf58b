//! Quantile regression targets (QR-DQN, Dabney et al. 2018), a distributional option on
//! eq. 14.
//!
//! The network outputs, for each action, `N` values `theta_1 .. theta_N`: estimates of the
//! quantiles of the return at the midpoints `tau_i = (2i - 1) / (2N)`, and `Q(s, a)` is their
//! mean, which is what acting, the target's choice of `a*` and the reported mean Q read. For a
//! transition `(s, a, r, s')` each of the target network's quantiles at `s'` and
//! `a* = argmax_a' Q(s', a'; lambda^-)` is one sample of the target distribution,
//! `T_k = r + omega (1 - terminated) theta_k(s', a*; lambda^-)` (eq. 14's target, one per
//! quantile), and the loss of the sample is
//!
//! `sum_i (1/N) sum_k |tau_i - 1{u_ik < 0}| L_kappa(u_ik) / kappa`, with `u_ik = T_k - theta_i(s, a)`
//!
//! where `L_kappa` is the Huber loss of threshold kappa. Its minimiser puts `theta_i` at the
//! `tau_i` quantile of the targets. The mean is the DQN's value; what the distribution adds is a
//! loss whose gradient each quantile feels whatever the scale of the return: a capture's
//! penalty far in one tail moves its own quantiles, not the whole value.

use crate::learn::nn::kernels::quantile_pair_sums;
use faer::{Mat, MatMut, MatRef};
use serde::{Deserialize, Serialize};

/// Most quantiles an action may have (`[dqn.quantile] count`).
pub const MAX_QUANTILES: usize = 256;

/// Settings of quantile targets (`[dqn.quantile]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QuantileConfig {
    /// N: quantiles per action.
    pub count: usize,
    /// kappa: the Huber threshold of the quantile loss, in the units of Q (Dabney et al.: 1).
    pub kappa: f32,
}

impl Default for QuantileConfig {
    fn default() -> Self {
        QuantileConfig {
            count: 32,
            kappa: 1.0,
        }
    }
}

impl QuantileConfig {
    /// The first setting that cannot work, as `(key, message)`; the key is the one under `dqn`.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        if !(2..=MAX_QUANTILES).contains(&self.count) {
            return Some((
                "quantile.count",
                format!("must be in 2..={MAX_QUANTILES}, got {}", self.count),
            ));
        }
        if !(self.kappa.is_finite() && self.kappa > 0.0) {
            return Some(("quantile.kappa", format!("must be > 0, got {}", self.kappa)));
        }
        None
    }
}

/// `Q(s, a)` of one column: each action's mean over its `n` quantiles (rows `a n .. (a + 1) n`).
pub fn action_mean(raw: &[f32], n: usize, action: usize) -> f32 {
    raw[action * n..(action + 1) * n].iter().sum::<f32>() / n as f32
}

/// The target samples `T_k` of every sample (the module's formula), written into `targets`
/// (`n x B`, one column per sample).
///
/// `next_raw` is the target network's output on the next observations (`n_actions n x B`);
/// `next_choice` the Q-values (`n_actions x B`) whose argmax is `a*`: the target network's means
/// (eq. 14), or the online network's (Double DQN). `discount` is the bootstrap's (omega^(n k)).
///
/// # Panics
/// If the lengths and shapes disagree.
pub fn quantile_targets(
    next_raw: MatRef<'_, f32>,
    next_choice: MatRef<'_, f32>,
    rewards: &[f32],
    terminated: &[bool],
    discount: f32,
    mut targets: MatMut<'_, f32>,
) {
    let (n, batch) = (targets.nrows(), targets.ncols());
    let n_actions = next_choice.nrows();
    assert_eq!(next_raw.nrows(), n_actions * n, "n quantiles per action");
    assert_eq!(next_raw.ncols(), batch, "one column per sample");
    assert_eq!(next_choice.ncols(), batch, "one column per sample");
    assert_eq!(rewards.len(), batch, "one reward per sample");
    assert_eq!(terminated.len(), batch, "one terminated flag per sample");
    for j in 0..batch {
        if terminated[j] {
            for k in 0..n {
                targets[(k, j)] = rewards[j];
            }
            continue;
        }
        let mut best = 0;
        for a in 1..n_actions {
            if next_choice[(a, j)] > next_choice[(best, j)] {
                best = a;
            }
        }
        for k in 0..n {
            // eq. 14, one target per quantile: T_k = r + omega theta_k(s', a*; lambda^-)
            targets[(k, j)] = rewards[j] + discount * next_raw[(best * n + k, j)];
        }
    }
}

/// Mean quantile Huber loss over the batch (the module's formula), and its gradient with respect
/// to the network's output written into `d_raw` (zero except at the taken action's quantiles).
///
/// `raw` is the online network's output on the batch (`n_actions n x B`), `actions[j]` the
/// action taken in sample `j`, `targets` the target samples of [`quantile_targets`] (`n x B`).
///
/// # Panics
/// If the shapes or lengths disagree or an action is out of range.
pub fn quantile_loss(
    kappa: f32,
    raw: MatRef<'_, f32>,
    actions: &[u32],
    targets: MatRef<'_, f32>,
    mut d_raw: MatMut<'_, f32>,
) -> f32 {
    let (n, batch) = (targets.nrows(), targets.ncols());
    assert_eq!(raw.ncols(), batch, "one column per sample");
    assert_eq!(actions.len(), batch, "one action per sample");
    assert_eq!(raw.nrows() % n, 0, "n quantiles per action");
    assert_eq!(
        (d_raw.nrows(), d_raw.ncols()),
        (raw.nrows(), batch),
        "d_raw must have raw's shape"
    );
    d_raw.fill(0.0);
    if batch == 0 {
        return 0.0;
    }
    let n_actions = raw.nrows() / n;
    let per_target = 1.0 / n as f32;
    let per_sample = 1.0 / batch as f32;
    let mut total = 0.0f32;
    for j in 0..batch {
        let a = actions[j] as usize;
        assert!(
            a < n_actions,
            "action {a} out of range for {n_actions} actions"
        );
        let column = targets.col(j).try_as_col_major().expect("unit row stride");
        let column = column.as_slice();
        for i in 0..n {
            let tau = (2 * i + 1) as f32 / (2 * n) as f32;
            let (loss, grad) = quantile_pair_sums(column, raw[(a * n + i, j)], tau, kappa);
            total += loss / kappa * per_target;
            d_raw[(a * n + i, j)] = -grad / kappa * per_target * per_sample;
        }
    }
    total * per_sample
}

/// Each action's mean over its quantiles, for a batch (`n_actions x B` from `n_actions n x B`).
pub fn means_into(raw: MatRef<'_, f32>, n: usize, out: &mut Mat<f32>) {
    let (n_actions, batch) = (raw.nrows() / n, raw.ncols());
    assert!(
        out.nrows() == n_actions && out.ncols() >= batch,
        "Q buffer shape"
    );
    for j in 0..batch {
        for a in 0..n_actions {
            out[(a, j)] = (0..n).map(|i| raw[(a * n + i, j)]).sum::<f32>() / n as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_take_the_best_mean_and_stop_at_termination() {
        // Two actions of two quantiles; sample 0's target network prefers action 1 (mean 3
        // against 1), sample 1 is terminated.
        let next_raw = Mat::from_fn(4, 2, |i, _| [0.0, 2.0, 1.0, 5.0][i]);
        let mut choice = Mat::zeros(2, 2);
        means_into(next_raw.as_ref(), 2, &mut choice);
        assert_eq!([choice[(0, 0)], choice[(1, 0)]], [1.0, 3.0]);
        let mut t = Mat::zeros(2, 2);
        quantile_targets(
            next_raw.as_ref(),
            choice.as_ref(),
            &[0.5, -1.0],
            &[false, true],
            0.5,
            t.as_mut(),
        );
        assert_eq!([t[(0, 0)], t[(1, 0)]], [0.5 + 0.5, 0.5 + 2.5]);
        assert_eq!([t[(0, 1)], t[(1, 1)]], [-1.0, -1.0]);
        // Double DQN's choice: another network prefers action 0.
        let other = Mat::from_fn(2, 2, |i, _| [1.0, 0.0][i]);
        quantile_targets(
            next_raw.as_ref(),
            other.as_ref(),
            &[0.5, -1.0],
            &[false, false],
            0.5,
            t.as_mut(),
        );
        assert_eq!([t[(0, 0)], t[(1, 0)]], [0.5, 1.5]);
    }

    #[test]
    fn loss_by_hand() {
        // One sample, one action of two quantiles (tau 1/4, 3/4) at theta = (0, 0), targets
        // (0.5, 3), kappa 1. theta_1 (tau 1/4): u = 0.5 -> 1/4 * 0.125; u = 3 -> 1/4 * 2.5.
        // theta_2 (tau 3/4): 3/4 * 0.125 + 3/4 * 2.5. Each sum over k is halved (1/N).
        let raw = Mat::zeros(2, 1);
        let targets = Mat::from_fn(2, 1, |i, _| [0.5, 3.0][i]);
        let mut d = Mat::from_fn(2, 1, |_, _| 9.0f32);
        let loss = quantile_loss(1.0, raw.as_ref(), &[0], targets.as_ref(), d.as_mut());
        let want = 0.5 * (0.25 * 2.625) + 0.5 * (0.75 * 2.625);
        assert!((loss - want).abs() < 1e-6, "{loss} against {want}");
        // Gradients: -(1/N) sum_k tau clamp(u): -(1/2) tau (0.5 + 1).
        assert!((d[(0, 0)] + 0.5 * 0.25 * 1.5).abs() < 1e-6);
        assert!((d[(1, 0)] + 0.5 * 0.75 * 1.5).abs() < 1e-6);
        // A quantile above every target is pushed down by weight 1 - tau.
        let raw = Mat::from_fn(2, 1, |i, _| [10.0, 0.0][i]);
        quantile_loss(1.0, raw.as_ref(), &[0], targets.as_ref(), d.as_mut());
        assert!((d[(0, 0)] - 0.5 * 0.75 * 2.0).abs() < 1e-6);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        // Three actions of four quantiles, two samples; kappa 0.7 so that both Huber branches
        // are met.
        let (n, actions) = (4, [2u32, 0]);
        let raw0 = Mat::from_fn(12, 2, |i, j| ((i * 7 + j * 3) % 11) as f32 * 0.37 - 1.6);
        let targets = Mat::from_fn(4, 2, |k, j| ((k * 5 + j) % 7) as f32 * 0.45 - 1.1);
        let loss_at = |raw: &Mat<f32>| {
            let mut d = Mat::zeros(12, 2);
            quantile_loss(0.7, raw.as_ref(), &actions, targets.as_ref(), d.as_mut()) as f64
        };
        let mut d = Mat::zeros(12, 2);
        quantile_loss(0.7, raw0.as_ref(), &actions, targets.as_ref(), d.as_mut());
        let h = 1e-3f32;
        for j in 0..2 {
            for r in 0..12 {
                let (mut up, mut down) = (raw0.clone(), raw0.clone());
                up[(r, j)] += h;
                down[(r, j)] -= h;
                let fd = (loss_at(&up) - loss_at(&down)) / (2.0 * h as f64);
                assert!(
                    (fd - d[(r, j)] as f64).abs() < 2e-4,
                    "output {r}, sample {j}: finite difference {fd}, gradient {}",
                    d[(r, j)]
                );
                if r / n != actions[j] as usize {
                    assert_eq!(d[(r, j)], 0.0, "only the taken action's quantiles move");
                }
            }
        }
    }

    #[test]
    fn descent_puts_each_quantile_at_its_level() {
        // Targets 0, 1, .., 9 at every step, and ten quantiles of the taken action (of three):
        // tau_i = (2i + 1) / 20 lies between the i-th and (i+1)-th target's level (i / 10 and
        // (i + 1) / 10 of them below), so gradient descent on the loss puts quantile i at target
        // i (within the Huber smoothing of kappa 0.1).
        let targets = Mat::from_fn(10, 1, |k, _| k as f32);
        let mut theta = Mat::zeros(30, 1);
        let mut d = Mat::zeros(30, 1);
        for _ in 0..20_000 {
            quantile_loss(0.1, theta.as_ref(), &[0], targets.as_ref(), d.as_mut());
            for r in 0..30 {
                theta[(r, 0)] -= 0.05 * d[(r, 0)];
            }
        }
        for i in 0..10 {
            assert!(
                (theta[(i, 0)] - i as f32).abs() < 0.15,
                "quantile {i} at {}",
                theta[(i, 0)]
            );
        }
        let column = theta.col(0).try_as_col_major().unwrap();
        assert!((action_mean(column.as_slice(), 10, 0) - 4.5).abs() < 0.1);
        assert_eq!(
            action_mean(column.as_slice(), 10, 1),
            0.0,
            "untaken actions stay"
        );
    }
}
