//! Munchausen targets (Vieillard et al. 2020), an option on eq. 14's `Q_target`.
//!
//! With `pi = softmax(Q(s, .; lambda^-) / tau)`, the target network's Boltzmann policy at
//! temperature `tau`, the target of a transition `(s, a, r, s')` is
//!
//! `y = r + alpha tau clip(log pi(a | s), l0, 0)
//!        + omega (1 - terminated) sum_a' pi(a' | s') (Q(s', a'; lambda^-) - tau log pi(a' | s'))`:
//!
//! the soft (entropy-regularised) value of `s'` in place of eq. 14's max, and a bonus for having
//! taken `a`, largest (0) for the action the target network prefers. Bootstrapped over many
//! decisions the bonus widens the gap between the best action and the others, which in this game
//! is small: most drives keep the evader alive for the next seconds, and only their sum over a
//! minute tells them apart. With n-step returns of held decisions `r` is the n-step return and
//! `omega` is `omega^(n k)`; the bonus is the first decision's, the one the sample trains.

use faer::MatRef;
use serde::{Deserialize, Serialize};

/// Settings of Munchausen targets (`[dqn.munchausen]`); the defaults are Vieillard et al.'s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MunchausenConfig {
    /// alpha: the weight of the bonus (0: soft DQN without it).
    pub scale: f32,
    /// tau: the temperature of the target network's policy, in the units of Q (of rewards
    /// times `reward_scale`).
    pub temperature: f32,
    /// l0: the bonus's log-policy is clipped below at this, so that an action the target policy
    /// almost never takes does not drive its target to minus infinity.
    pub log_policy_floor: f32,
}

impl Default for MunchausenConfig {
    fn default() -> Self {
        MunchausenConfig {
            scale: 0.9,
            temperature: 0.03,
            log_policy_floor: -1.0,
        }
    }
}

impl MunchausenConfig {
    /// The first setting that cannot work, as `(key, message)`; the key is the one under `dqn`.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        if !(self.scale.is_finite() && (0.0..=1.0).contains(&self.scale)) {
            return Some((
                "munchausen.scale",
                format!("must be in [0, 1], got {}", self.scale),
            ));
        }
        if !(self.temperature.is_finite() && self.temperature > 0.0) {
            return Some((
                "munchausen.temperature",
                format!("must be > 0, got {}", self.temperature),
            ));
        }
        if !(self.log_policy_floor.is_finite() && self.log_policy_floor < 0.0) {
            return Some((
                "munchausen.log_policy_floor",
                format!("must be < 0, got {}", self.log_policy_floor),
            ));
        }
        None
    }
}

/// `tau log softmax(q / tau)` at every action of one column, written into `out`; computed from
/// the column's largest value so that no exponential overflows.
fn scaled_log_policy(q: &[f32], temperature: f32, out: &mut [f32]) {
    let max = q.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let sum: f32 = q.iter().map(|&v| ((v - max) / temperature).exp()).sum();
    let log_sum = temperature * sum.ln();
    for (o, &v) in out.iter_mut().zip(q) {
        *o = v - max - log_sum;
    }
}

/// Most actions a column may have (the drives of eq. 20, and room for a dueling head's).
const MAX_ACTIONS: usize = 16;

/// Munchausen targets `y_j` (see the module's formula), written into `targets`.
///
/// `q_target_now` and `q_target_next` are the target network's Q-values on the observations
/// and next observations (`n_actions x B`), `actions[j]` the action taken in sample `j`,
/// `discount` the bootstrap's (omega^(n k)).
///
/// # Panics
/// If the lengths and shapes disagree, or there are more than 16 actions.
#[allow(clippy::too_many_arguments)]
pub fn munchausen_targets(
    config: &MunchausenConfig,
    q_target_now: MatRef<'_, f32>,
    q_target_next: MatRef<'_, f32>,
    actions: &[u32],
    rewards: &[f32],
    terminated: &[bool],
    discount: f32,
    targets: &mut [f32],
) {
    let (n_actions, batch) = (q_target_next.nrows(), q_target_next.ncols());
    assert!(n_actions <= MAX_ACTIONS, "at most {MAX_ACTIONS} actions");
    assert_eq!(
        (q_target_now.nrows(), q_target_now.ncols()),
        (n_actions, batch),
        "Q-value shapes differ"
    );
    assert_eq!(actions.len(), batch, "one action per sample");
    assert_eq!(rewards.len(), batch, "one reward per sample");
    assert_eq!(terminated.len(), batch, "one terminated flag per sample");
    assert_eq!(targets.len(), batch, "one target per sample");
    let tau = config.temperature;
    let (mut q, mut log_pi) = ([0.0f32; MAX_ACTIONS], [0.0f32; MAX_ACTIONS]);
    let (q, log_pi) = (&mut q[..n_actions], &mut log_pi[..n_actions]);
    for j in 0..batch {
        for (a, v) in q.iter_mut().enumerate() {
            *v = q_target_now[(a, j)];
        }
        scaled_log_policy(q, tau, log_pi);
        let bonus =
            config.scale * log_pi[actions[j] as usize].clamp(tau * config.log_policy_floor, 0.0);
        let soft_value = if terminated[j] {
            0.0
        } else {
            for (a, v) in q.iter_mut().enumerate() {
                *v = q_target_next[(a, j)];
            }
            scaled_log_policy(q, tau, log_pi);
            // sum_a' pi(a') (Q(a') - tau log pi(a')), with pi(a') = exp(tau log pi / tau).
            q.iter()
                .zip(log_pi.iter())
                .map(|(&v, &l)| (l / tau).exp() * (v - l))
                .sum()
        };
        targets[j] = rewards[j] + bonus + discount * soft_value;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    #[test]
    fn targets_by_hand() {
        // Two actions a gap of tau ln 3 apart, so that the policy is (3/4, 1/4).
        let tau = 0.5f32;
        let gap = tau * 3f32.ln();
        let config = MunchausenConfig {
            scale: 0.9,
            temperature: tau,
            log_policy_floor: -1.0,
        };
        // Sample 0 took the preferred action 0; sample 1 took action 1 (log pi = ln 1/4 = -1.386,
        // clipped at l0 = -1); sample 2 took it too and is terminated.
        let now = Mat::from_fn(2, 3, |i, _| if i == 0 { 2.0 + gap } else { 2.0 });
        let next = Mat::from_fn(2, 3, |i, _| if i == 0 { 1.0 } else { 1.0 + gap });
        let (actions, rewards) = ([0u32, 1, 1], [0.5f32, -1.0, 3.0]);
        let mut y = [0.0; 3];
        munchausen_targets(
            &config,
            now.as_ref(),
            next.as_ref(),
            &actions,
            &rewards,
            &[false, false, true],
            0.9,
            &mut y,
        );
        // Next state: pi = (1/4, 3/4), soft value = 1/4 (1 - tau ln 1/4) + 3/4 (1 + gap - tau ln 3/4).
        let soft = 0.25 * (1.0 - tau * 0.25f32.ln()) + 0.75 * (1.0 + gap - tau * 0.75f32.ln());
        let bonus0 = 0.9 * tau * 0.75f32.ln();
        // Clipped at the floor l0 = -1: alpha tau l0.
        let floor = -1.0;
        let bonus1 = 0.9 * tau * floor;
        let want = [
            0.5 + bonus0 + 0.9 * soft,
            -1.0 + bonus1 + 0.9 * soft,
            3.0 + bonus1,
        ];
        for j in 0..3 {
            assert!(
                (y[j] - want[j]).abs() < 1e-5,
                "sample {j}: {} vs {}",
                y[j],
                want[j]
            );
        }
    }

    #[test]
    fn a_cold_policy_without_the_bonus_is_eq_14s_max() {
        // As tau -> 0 the soft value is the max and the log-policy of the best action is 0.
        let config = MunchausenConfig {
            scale: 0.0,
            temperature: 1e-3,
            ..MunchausenConfig::default()
        };
        let next = Mat::from_fn(3, 1, |i, _| [1.0f32, 4.0, -1.0][i]);
        let mut y = [0.0];
        munchausen_targets(
            &config,
            next.as_ref(),
            next.as_ref(),
            &[2],
            &[1.0],
            &[false],
            0.9,
            &mut y,
        );
        assert!((y[0] - (1.0 + 0.9 * 4.0)).abs() < 1e-4, "{}", y[0]);
    }

    #[test]
    fn large_values_do_not_overflow() {
        let config = MunchausenConfig::default();
        let q = Mat::from_fn(5, 1, |i, _| 500.0 + i as f32);
        let mut y = [0.0];
        munchausen_targets(
            &config,
            q.as_ref(),
            q.as_ref(),
            &[0],
            &[0.0],
            &[false],
            1.0,
            &mut y,
        );
        // The soft value of a cold policy is within tau ln 5 of the max; the bonus is clipped.
        assert!(y[0].is_finite());
        assert!(
            (y[0] - (504.0 - 0.9 * 0.03)).abs() < 0.03 * 5f32.ln() + 1e-3,
            "{}",
            y[0]
        );
    }

    #[test]
    fn impossible_settings_are_named() {
        for (config, key) in [
            (
                MunchausenConfig {
                    scale: 1.5,
                    ..MunchausenConfig::default()
                },
                "munchausen.scale",
            ),
            (
                MunchausenConfig {
                    temperature: 0.0,
                    ..MunchausenConfig::default()
                },
                "munchausen.temperature",
            ),
            (
                MunchausenConfig {
                    log_policy_floor: 0.0,
                    ..MunchausenConfig::default()
                },
                "munchausen.log_policy_floor",
            ),
        ] {
            assert_eq!(config.problem().map(|p| p.0), Some(key));
        }
        assert_eq!(MunchausenConfig::default().problem(), None);
    }
}
