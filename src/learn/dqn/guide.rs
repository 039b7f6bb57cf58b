//! A guide for the DQN: a trained network whose greedy choice the learner is held towards while
//! it learns its own values, by the large-margin loss of DQfD (Hester et al. 2018) on every
//! replayed state, its weight falling to zero (as kickstarting does, Schmitt et al. 2018).
//!
//! For a state `s` whose guide chooses `a_E`, the loss is
//!
//! `J_E(Q) = max_a [Q(s, a) + l(a_E, a)] - Q(s, a_E)`, with `l(a_E, a) = margin` for `a != a_E`, 0 else,
//!
//! zero once `Q(s, a_E)` leads every other action by the margin, and its gradient is `+1` on
//! the maximising action and `-1` on `a_E` (nothing when they are the same). The TD loss of eq.
//! 14 is unchanged beside it: the values move to the returns' scale while the margin keeps the
//! guide's ranking, so a learner started from a distilled student does not lose the student's
//! play to its first updates (`docs/study.md`, "The teacher inside learning"). The weight falls
//! linearly over `steps` env steps to `weight_end`, by default 0: the learner is then the DQN
//! alone.

use super::head::QHead;
use super::net::{QNet, QWorkspace};
use crate::learn::linear::LinearSchedule;
use crate::learn::nn::mlp::argmax;
use faer::{Mat, MatMut, MatRef};
use serde::{Deserialize, Serialize};

/// Settings of the guide's margin loss (`[dqn.guide]`); the guide itself is a policy file
/// (`evasion train --guide`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GuideConfig {
    /// lambda_E at the first update: the margin loss's weight beside the TD loss.
    pub weight: f32,
    /// l: how far the guide's choice must lead every other action, in the units of Q.
    pub margin: f32,
    /// Env steps over which the weight falls linearly to `weight_end`.
    pub steps: u64,
    /// The weight from `steps` on (0: the learner is the DQN alone after them; above 0, held
    /// towards the guide for the whole run, as DQfD holds it towards its demonstrations).
    pub weight_end: f32,
}

impl Default for GuideConfig {
    fn default() -> Self {
        GuideConfig {
            weight: 1.0,
            margin: 0.8, // DQfD's
            steps: 2_000_000,
            weight_end: 0.0,
        }
    }
}

impl GuideConfig {
    /// The first setting that cannot work, as `(key, message)`; the key is the one under `dqn`.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        if !(self.weight.is_finite() && self.weight > 0.0) {
            return Some(("guide.weight", format!("must be > 0, got {}", self.weight)));
        }
        if !(self.margin.is_finite() && self.margin > 0.0) {
            return Some(("guide.margin", format!("must be > 0, got {}", self.margin)));
        }
        if self.steps == 0 {
            return Some(("guide.steps", "must be >= 1, got 0".into()));
        }
        if !(self.weight_end.is_finite() && (0.0..=self.weight).contains(&self.weight_end)) {
            return Some((
                "guide.weight_end",
                format!(
                    "must be in [0, weight = {}], got {}",
                    self.weight, self.weight_end
                ),
            ));
        }
        None
    }

    /// lambda_E after `env_steps` env steps.
    pub fn weight_at(&self, env_steps: u64) -> f32 {
        LinearSchedule::new(self.weight, self.weight_end, self.steps).at(env_steps)
    }
}

/// The batch's mean margin loss `(weight / B) sum_j J_E(Q(s_j))` for the guide's choices
/// `expert`, its gradient with respect to `q` (`n_actions x B`) added into `d_q`.
///
/// # Panics
/// If the shapes disagree or a choice is out of range.
pub fn margin_loss(
    q: MatRef<'_, f32>,
    expert: &[u32],
    margin: f32,
    weight: f32,
    d_q: MatMut<'_, f32>,
) -> f32 {
    let (actions, batch) = (q.nrows(), q.ncols());
    assert_eq!(expert.len(), batch, "one guide choice per sample");
    assert_eq!(
        (d_q.nrows(), d_q.ncols()),
        (actions, batch),
        "d_q has q's shape"
    );
    let mut d_q = d_q;
    if batch == 0 || weight == 0.0 {
        return 0.0;
    }
    let scale = weight / batch as f32;
    let mut total = 0.0f32;
    for j in 0..batch {
        let e = expert[j] as usize;
        assert!(e < actions, "guide choice {e} of {actions} actions");
        // max_a [Q(s, a) + l(a_E, a)], the first maximiser on ties, a_E itself when it leads.
        let (mut best, mut best_value) = (e, q[(e, j)]);
        for a in (0..actions).filter(|&a| a != e) {
            let v = q[(a, j)] + margin;
            if v > best_value {
                (best, best_value) = (a, v);
            }
        }
        if best != e {
            total += best_value - q[(e, j)];
            d_q[(best, j)] += scale;
            d_q[(e, j)] -= scale;
        }
    }
    total * scale
}

/// The guide's network and what choosing with it on a batch needs.
pub struct Guide {
    config: GuideConfig,
    head: QHead,
    net: QNet,
    ws: QWorkspace,
    q: Mat<f32>,
    choices: Vec<u32>,
}

impl Guide {
    /// The guide `net` (its outputs read through `head`) for batches of up to `batch` states.
    pub fn new(config: GuideConfig, head: QHead, net: QNet, batch: usize, actions: usize) -> Guide {
        Guide {
            config,
            head,
            ws: QWorkspace::new(&net, batch),
            q: Mat::zeros(actions, batch),
            choices: vec![0; batch],
            net,
        }
    }

    pub fn config(&self) -> &GuideConfig {
        &self.config
    }

    pub fn n_inputs(&self) -> usize {
        self.net.n_inputs()
    }

    /// The guide's greedy choice on each column of `obs`.
    pub fn choose(&mut self, obs: MatRef<'_, f32>) -> &[u32] {
        let b = obs.ncols();
        self.net.forward(obs, &mut self.ws);
        let q = self.head.q_batch(self.ws.output(), &mut self.q);
        for j in 0..b {
            let col = q.col(j).try_as_col_major().expect("unit row stride");
            self.choices[j] = argmax(col.as_slice()) as u32;
        }
        &self.choices[..b]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q_of(columns: &[[f32; 3]]) -> Mat<f32> {
        Mat::from_fn(3, columns.len(), |i, j| columns[j][i])
    }

    #[test]
    fn the_margin_loss_by_hand() {
        // Column 0: the guide's action 1 leads by 1.0 > margin 0.5: no loss.
        // Column 1: action 0 at 2.0 + 0.5 beats the guide's action 2 at 1.0: J = 1.5.
        // Column 2: the guide's action 0 at 1.0 against 0.7 + 0.5: J = 0.2 (action 1 maximises).
        let q = q_of(&[[0.0, 1.0, 0.0], [2.0, 0.0, 1.0], [1.0, 0.7, 0.1]]);
        let mut d = Mat::<f32>::zeros(3, 3);
        d[(2, 2)] = 7.0; // added to, not overwritten
        let loss = margin_loss(q.as_ref(), &[1, 2, 0], 0.5, 2.0, d.as_mut());
        assert!((loss - 2.0 * (1.5 + 0.2) / 3.0).abs() < 1e-6, "{loss}");
        let s = 2.0 / 3.0;
        let want = [[0.0, 0.0, 0.0], [s, 0.0, -s], [-s, s, 7.0]];
        for (j, col) in want.iter().enumerate() {
            for (i, &w) in col.iter().enumerate() {
                assert!((d[(i, j)] - w).abs() < 1e-6, "d[{i},{j}] = {}", d[(i, j)]);
            }
        }
    }

    #[test]
    fn the_margin_gradient_matches_finite_differences() {
        let q = q_of(&[[0.3, -0.2, 0.9], [1.4, 1.1, -0.5]]);
        let expert = [1u32, 2];
        let mut d = Mat::<f32>::zeros(3, 2);
        margin_loss(q.as_ref(), &expert, 0.8, 1.5, d.as_mut());
        let h = 1e-3f32;
        for j in 0..2 {
            for i in 0..3 {
                let mut scratch = Mat::<f32>::zeros(3, 2);
                let (mut up, mut down) = (q.clone(), q.clone());
                up[(i, j)] += h;
                down[(i, j)] -= h;
                let lu = margin_loss(up.as_ref(), &expert, 0.8, 1.5, scratch.as_mut());
                let ld = margin_loss(down.as_ref(), &expert, 0.8, 1.5, scratch.as_mut());
                let numeric = (lu - ld) / (2.0 * h);
                assert!(
                    (numeric - d[(i, j)]).abs() < 1e-3,
                    "({i},{j}) {numeric} vs {}",
                    d[(i, j)]
                );
            }
        }
    }

    #[test]
    fn the_weight_falls_to_zero_and_the_settings_are_checked() {
        let c = GuideConfig {
            weight: 2.0,
            margin: 0.8,
            steps: 100,
            weight_end: 0.0,
        };
        assert_eq!(c.weight_at(0), 2.0);
        assert_eq!(c.weight_at(25), 1.5);
        assert_eq!(c.weight_at(100), 0.0);
        assert_eq!(c.weight_at(1_000), 0.0);
        assert_eq!(c.problem(), None);
        let floor = GuideConfig {
            weight_end: 0.5,
            ..c
        };
        assert_eq!(floor.weight_at(50), 1.25);
        assert_eq!(floor.weight_at(1_000), 0.5);
        let bad = |f: fn(&mut GuideConfig)| {
            let mut c = GuideConfig::default();
            f(&mut c);
            c.problem().map(|(key, _)| key)
        };
        assert_eq!(bad(|c| c.weight = 0.0), Some("guide.weight"));
        assert_eq!(bad(|c| c.margin = f32::NAN), Some("guide.margin"));
        assert_eq!(bad(|c| c.steps = 0), Some("guide.steps"));
        assert_eq!(bad(|c| c.weight_end = 1.5), Some("guide.weight_end"));
        assert_eq!(bad(|c| c.weight_end = -0.1), Some("guide.weight_end"));
    }
}
