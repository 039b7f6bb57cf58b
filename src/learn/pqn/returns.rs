//! Q(lambda) targets of one game's decisions in a rollout, computed backwards once per rollout
//! with the online network's values (PQN has no target network):
//!
//! `G_j = R_j + omega^(L_j) [(1 - lambda) max_a Q(s_(j+1), a) + lambda G_(j+1)]`,
//!
//! where decision `j` held its action `L_j` env steps for the return `R_j` (eq. 14 over held
//! decisions). A decision on which the task ended has `G_j = R_j`: nothing past the episode's
//! end, neither its bootstrap nor the next episode's return, flows into it. A decision on which
//! the episode was cut short by its time limit (not by the task) bootstraps from the state after
//! it but takes no lambda of the next episode's return: `G_j = R_j + omega^(L_j) max_a Q(s', a)`.
//! The last decision of the rollout has no `G_(j+1)`, so its target is that one-step one too,
//! seeded from the state after it.

use serde::{Deserialize, Serialize};

/// How a decision's last step left its episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum End {
    /// The episode goes on: the next decision of the game is the next of this episode.
    Continues,
    /// The episode was cut short (truncated) on it: the state after it still has a value, but
    /// the game's next decision belongs to another episode.
    Truncated,
    /// The task ended on it (capture, or survival to the horizon): nothing follows it.
    Terminal,
}

/// One decision, as the recursion reads it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// R, the discounted return over its steps.
    pub reward: f32,
    /// omega^L, the discount of what follows it.
    pub discount: f32,
    pub end: End,
    /// max_a Q(s', a) of the state after it (unread when `Terminal`).
    pub next_value: f32,
}

/// Writes the lambda-return of every decision of one game's rollout, in order, into `out`.
pub fn lambda_returns(decisions: &[Decision], lambda: f32, out: &mut [f32]) {
    assert_eq!(decisions.len(), out.len(), "one target per decision");
    // G_(j+1) of the decision after, if the rollout has one.
    let mut later: Option<f32> = None;
    for (d, g) in decisions.iter().zip(out.iter_mut()).rev() {
        *g = match (d.end, later) {
            (End::Terminal, _) => d.reward,
            (End::Continues, Some(next)) => {
                d.reward + d.discount * ((1.0 - lambda) * d.next_value + lambda * next)
            }
            (End::Continues, None) | (End::Truncated, _) => d.reward + d.discount * d.next_value,
        };
        later = Some(*g);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(reward: f32, end: End, next_value: f32) -> Decision {
        Decision {
            reward,
            discount: 0.5,
            end,
            next_value,
        }
    }

    /// By hand, omega^L = 0.5, lambda = 0.5, three decisions, none terminal:
    /// G_2 = 1 + 0.5 * 4 = 3 (seeded from the state after the rollout's last decision, not one
    /// decision late: the last decision's own bootstrap is what is used);
    /// G_1 = 2 + 0.5 (0.5 * 6 + 0.5 * 3) = 4.25; G_0 = 0 + 0.5 (0.5 * 8 + 0.5 * 4.25) = 3.0625.
    #[test]
    fn returns_by_hand_seeded_at_the_last_decision() {
        let d = [
            step(0.0, End::Continues, 8.0),
            step(2.0, End::Continues, 6.0),
            step(1.0, End::Continues, 4.0),
        ];
        let mut g = [0.0; 3];
        lambda_returns(&d, 0.5, &mut g);
        assert_eq!(g, [3.0625, 4.25, 3.0]);
        // lambda 0: one-step targets; lambda 1: the bootstrap only at the rollout's end.
        lambda_returns(&d, 0.0, &mut g);
        assert_eq!(g, [4.0, 5.0, 3.0]);
        lambda_returns(&d, 1.0, &mut g);
        assert_eq!(g, [1.75, 3.5, 3.0]);
    }

    /// An episode ends at decision 1: its target is its reward alone, and decision 0 takes
    /// lambda of it; the next episode's return (decision 2, G = 101) leaks into neither.
    #[test]
    fn no_return_leaks_across_an_episode_end() {
        let d = [
            step(1.0, End::Continues, 10.0),
            step(-5.0, End::Terminal, 99.0),
            step(1.0, End::Continues, 200.0),
        ];
        let mut g = [0.0; 3];
        lambda_returns(&d, 0.5, &mut g);
        assert_eq!(g[2], 101.0);
        assert_eq!(g[1], -5.0);
        // 1 + 0.5 (0.5 * 10 + 0.5 * -5) = 2.25
        assert_eq!(g[0], 2.25);
    }

    /// An episode is cut short at decision 1: its target bootstraps from its own next state
    /// (1 + 0.5 * 6 = 4) and takes no lambda of the next episode's return (decision 2, G = 101);
    /// decision 0 takes lambda of decision 1's: 2 + 0.5 (0.5 * 8 + 0.5 * 4) = 5.
    #[test]
    fn a_truncated_decision_bootstraps_but_takes_nothing_of_the_next_episode() {
        let d = [
            step(2.0, End::Continues, 8.0),
            step(1.0, End::Truncated, 6.0),
            step(1.0, End::Continues, 200.0),
        ];
        let mut g = [0.0; 3];
        lambda_returns(&d, 0.5, &mut g);
        assert_eq!(g, [5.0, 4.0, 101.0]);
    }
}
