//! How the network's last layer becomes Q-values: directly (eq. 14's `Q(s, a; theta)` is the
//! output), or through a dueling head (Wang et al. 2016), whose last layer outputs a state value
//! `V(s)` first and one advantage `A(s, a)` per action after it, combined as
//! `Q(s, a) = V(s) + A(s, a) - (1/n) sum_b A(s, b)`.
//!
//! The dueling split lets every transition move `V(s)`, the part of Q that does not depend on
//! the action, which in a game where most states are safe whatever the evader does is most of
//! it. The combination is linear, so its backward pass is exact and cheap:
//! `dL/dV = sum_a dL/dQ_a` and `dL/dA_a = dL/dQ_a - (1/n) sum_b dL/dQ_b`.
//!
//! A quantile head ([`super::quantile`]) outputs `N` quantiles of the return per action, and
//! `Q(s, a)` is their mean; its loss is written on the quantiles themselves, so it has no
//! backward map from dL/dQ either.

use faer::{Mat, MatMut, MatRef};

use super::quantile;
use crate::learn::nn::mlp::argmax;

/// The Q-value head on top of the MLP's linear output layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QHead {
    /// The output is Q (one value per action).
    Plain,
    /// The output is `[V, A_0, .., A_(n-1)]`, combined into Q as above.
    Dueling,
    /// The output is this many quantiles of each action in turn (action 0's first), and Q is
    /// each action's mean.
    Quantile(usize),
}

impl QHead {
    /// The head the settings ask for (a setting has at most one of the two).
    pub fn new(dueling: bool, quantiles: Option<usize>) -> QHead {
        match (dueling, quantiles) {
            (_, Some(n)) => QHead::Quantile(n),
            (true, None) => QHead::Dueling,
            (false, None) => QHead::Plain,
        }
    }

    /// Output width of the network for `n_actions` actions.
    pub fn outputs(self, n_actions: usize) -> usize {
        match self {
            QHead::Plain => n_actions,
            QHead::Dueling => n_actions + 1,
            QHead::Quantile(n) => n_actions * n,
        }
    }

    /// Q-values of a batch (`n_actions x B`) from the network's output (`outputs x B`). The plain
    /// head returns the output itself; the others write into `buf` and return it.
    ///
    /// # Panics
    /// If the shapes disagree.
    pub fn q_batch<'a>(self, raw: MatRef<'a, f32>, buf: &'a mut Mat<f32>) -> MatRef<'a, f32> {
        match self {
            QHead::Plain => raw,
            QHead::Dueling => {
                let (n, b) = (raw.nrows() - 1, raw.ncols());
                assert!(buf.nrows() == n && buf.ncols() >= b, "Q buffer shape");
                for j in 0..b {
                    let col = raw.col(j);
                    let mean_a = (1..=n).map(|a| col[a]).sum::<f32>() / n as f32;
                    for a in 0..n {
                        buf[(a, j)] = col[0] + col[a + 1] - mean_a;
                    }
                }
                buf.as_ref().subcols(0, b)
            }
            QHead::Quantile(n) => {
                let b = raw.ncols();
                quantile::means_into(raw, n, buf);
                buf.as_ref().subcols(0, b)
            }
        }
    }

    /// dL/d(output) from dL/dQ for the dueling head (the plain head's is dL/dQ itself, so it is
    /// not called for it).
    ///
    /// # Panics
    /// If the shapes disagree, or for the plain head.
    pub fn backward(self, d_q: MatRef<'_, f32>, mut d_raw: MatMut<'_, f32>) {
        assert_eq!(self, QHead::Dueling, "the plain head has no backward map");
        let (n, b) = (d_q.nrows(), d_q.ncols());
        assert!(
            d_raw.nrows() == n + 1 && d_raw.ncols() == b,
            "gradient shape"
        );
        for j in 0..b {
            let col = d_q.col(j);
            let sum: f32 = (0..n).map(|a| col[a]).sum();
            d_raw[(0, j)] = sum;
            for a in 0..n {
                d_raw[(a + 1, j)] = col[a] - sum / n as f32;
            }
        }
    }

    /// Q-values of one observation from the network's output, into `out` (length `n_actions`).
    pub fn q_single(self, raw: &[f32], out: &mut [f32]) {
        match self {
            QHead::Plain => out.copy_from_slice(&raw[..out.len()]),
            QHead::Dueling => {
                let n = out.len();
                let mean_a = raw[1..=n].iter().sum::<f32>() / n as f32;
                for a in 0..n {
                    out[a] = raw[0] + raw[a + 1] - mean_a;
                }
            }
            QHead::Quantile(n) => {
                for (a, q) in out.iter_mut().enumerate() {
                    *q = quantile::action_mean(raw, n, a);
                }
            }
        }
    }

    /// The greedy action from the network's output: the largest Q, which for the dueling head is
    /// the largest advantage (V and the mean are the same for every action), and for the
    /// quantile head the largest mean (lowest among ties, as [`argmax`]).
    pub fn greedy(self, raw: &[f32]) -> usize {
        match self {
            QHead::Plain => argmax(raw),
            QHead::Dueling => argmax(&raw[1..]),
            QHead::Quantile(n) => {
                let mut best = (0, f32::NEG_INFINITY);
                for a in 0..raw.len() / n {
                    let q = quantile::action_mean(raw, n, a);
                    if q > best.1 {
                        best = (a, q);
                    }
                }
                best.0
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dueling_q_is_value_plus_centred_advantage() {
        // V = 2, A = [1, 3, -1]: mean A = 1, Q = [2, 4, 0].
        let raw = Mat::from_fn(4, 1, |i, _| [2.0, 1.0, 3.0, -1.0][i]);
        let mut buf = Mat::zeros(3, 1);
        let q = QHead::Dueling.q_batch(raw.as_ref(), &mut buf);
        assert_eq!([q[(0, 0)], q[(1, 0)], q[(2, 0)]], [2.0, 4.0, 0.0]);
        let mut single = [0.0; 3];
        QHead::Dueling.q_single(&[2.0, 1.0, 3.0, -1.0], &mut single);
        assert_eq!(single, [2.0, 4.0, 0.0]);
        assert_eq!(QHead::Dueling.greedy(&[2.0, 1.0, 3.0, -1.0]), 1);
        assert_eq!(QHead::Plain.greedy(&[2.0, 1.0, 3.0, -1.0]), 2);
    }

    #[test]
    fn quantile_q_is_each_actions_mean() {
        // Two actions of two quantiles: action 0 (1, 5) has mean 3, action 1 (4, 0) mean 2, so
        // the largest single output (5) and the greedy action (0) disagree with a plain reading.
        let raw = [1.0, 5.0, 4.0, 0.0];
        let head = QHead::Quantile(2);
        assert_eq!(head.outputs(2), 4);
        let mut single = [0.0; 2];
        head.q_single(&raw, &mut single);
        assert_eq!(single, [3.0, 2.0]);
        assert_eq!(head.greedy(&raw), 0);
        let batch = Mat::from_fn(4, 1, |i, _| raw[i]);
        let mut buf = Mat::zeros(2, 1);
        let q = head.q_batch(batch.as_ref(), &mut buf);
        assert_eq!([q[(0, 0)], q[(1, 0)]], [3.0, 2.0]);
        // Ties go to the lower action, as the plain head's argmax.
        assert_eq!(head.greedy(&[1.0, 1.0, 0.0, 2.0]), 0);
    }

    #[test]
    fn dueling_backward_matches_finite_differences() {
        // L = sum_a w_a Q_a, so dL/dQ = w; compare the head's map with central differences of L
        // in each raw output.
        let w = [0.5f32, -1.5, 2.0, 0.25, 1.0];
        let raw0 = [0.3f32, -0.7, 1.1, 0.2, -0.4, 0.9];
        let loss = |raw: &[f32]| {
            let mut q = [0.0f32; 5];
            QHead::Dueling.q_single(raw, &mut q);
            q.iter()
                .zip(&w)
                .map(|(q, w)| (*q as f64) * (*w as f64))
                .sum::<f64>()
        };
        let d_q = Mat::from_fn(5, 1, |i, _| w[i]);
        let mut d_raw = Mat::zeros(6, 1);
        QHead::Dueling.backward(d_q.as_ref(), d_raw.as_mut());
        let h = 1e-2f32;
        for k in 0..6 {
            let (mut up, mut down) = (raw0, raw0);
            up[k] += h;
            down[k] -= h;
            let fd = (loss(&up) - loss(&down)) / (2.0 * h as f64);
            assert!(
                (fd - d_raw[(k, 0)] as f64).abs() < 1e-4,
                "output {k}: finite difference {fd}, backward {}",
                d_raw[(k, 0)]
            );
        }
        // The advantages' gradient sums to zero: the head cannot shift all advantages at once.
        let adv_sum: f32 = (1..6).map(|k| d_raw[(k, 0)]).sum();
        assert!(adv_sum.abs() < 1e-6);
    }
}
