//! Held decisions (action repeat, `decision_interval` k > 1): a decision is taken at steps 0, k,
//! 2k, .. of an episode and its action played until the next. A learner turns the steps played
//! under one decision into one transition whose return is sum_j omega^j r_j and whose bootstrap
//! is discounted by omega^len (eqs. 13 and 14 over decisions instead of steps).

use crate::sim::Action;
use serde::{Deserialize, Serialize};

/// Longest a decision may hold its action (`decision_interval`), in env steps.
pub const MAX_DECISION_INTERVAL: usize = 1000;

/// A training decision in progress: what it was taken on (`state`), its action, and the
/// discounted return of the steps played under it so far. The one held-decision protocol of
/// every learner: the learner writes `state` and `action` when a decision opens
/// ([`HeldDecision::is_open`] is false), then every env step goes in through
/// [`HeldDecision::play`], and a finished decision, or nothing, comes out.
///
/// # Truncation
/// A decision ends when its k steps are played or the task ends (terminated: the return is
/// complete and nothing is bootstrapped). A decision **cut short by truncation** (a budget's
/// cut-off after fewer than k steps) is dropped: its steps estimate the value of holding the
/// action for fewer than k steps and then re-deciding, not the value Q(s, a) of holding it for
/// k, so learning from it would pull Q(s, a) toward another action's value; and the k-step
/// continuation that would make it an honest sample is what the truncation took away. A
/// decision whose k-th step is the truncated one is whole and finishes as usual, bootstrapping
/// from the state after it (with k = 1 every step is such a decision).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct HeldDecision<S, A> {
    pub(crate) state: S,
    pub(crate) action: A,
    /// sum_j omega^j r_j over the `len` steps played under this decision.
    pub(crate) reward: f64,
    pub(crate) len: usize,
}

/// A decision that [`HeldDecision::play`] closed: its return over `len` steps (the held
/// decision's `state` and `action` still hold what it was taken on and did).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Finished {
    /// sum_j omega^j r_j over its steps.
    pub(crate) reward: f64,
    /// Env steps it was held for (k, or fewer if the task ended first).
    pub(crate) len: usize,
    /// The task ended on its last step: its target does not bootstrap.
    pub(crate) terminal: bool,
}

/// One env step played under a held decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HeldStep {
    /// k, the env steps a decision holds for.
    pub(crate) interval: usize,
    /// omega, per env step.
    pub(crate) discount: f64,
    pub(crate) reward: f64,
    pub(crate) terminated: bool,
    pub(crate) truncated: bool,
}

impl<S, A> HeldDecision<S, A> {
    /// Whether a decision is being held (a step has been played under it).
    pub(crate) fn is_open(&self) -> bool {
        self.len > 0
    }

    /// The action to replay while exploring: the held one, while a decision is open.
    pub(crate) fn replay(&self) -> Option<A>
    where
        A: Copy,
    {
        self.is_open().then_some(self.action)
    }

    /// Whether a checkpoint's decision can be taken up under decisions of `interval` steps:
    /// fewer than k steps in, with a finite return so far (what it was taken on and its action
    /// the learner checks).
    pub(crate) fn resumable(&self, interval: usize) -> bool {
        self.len < interval && self.reward.is_finite()
    }

    /// Plays one step under the decision (which the caller has opened): the finished decision
    /// once its k steps are played or the task ends, `None` while it holds or when a
    /// truncation drops it (see the type's docs).
    pub(crate) fn play(&mut self, step: HeldStep) -> Option<Finished> {
        if step.interval == 1 {
            // Every step is a whole decision, whose return is the step's reward itself (the sum
            // below, 0 + 1 * r, would turn a reward of -0 into +0).
            return Some(Finished {
                reward: step.reward,
                len: 1,
                terminal: step.terminated,
            });
        }
        self.reward += step.discount.powi(self.len as i32) * step.reward;
        self.len += 1;
        let whole = self.len >= step.interval;
        if !(whole || step.terminated || step.truncated) {
            return None;
        }
        let finished = Finished {
            reward: self.reward,
            len: self.len,
            terminal: step.terminated,
        };
        self.len = 0;
        self.reward = 0.0;
        (whole || step.terminated).then_some(finished)
    }
}

/// omega^len, the discount of what follows a decision held `len` env steps (eqs. 13 and 14 over
/// decisions).
pub(crate) fn discount_after(omega: f64, len: usize) -> f64 {
    omega.powi(len as i32)
}

/// A greedy player's held decision: what it chose at the last decision step (an action, or a
/// distilled student's choice, `learn::distill`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct GreedyHold<A = Action> {
    interval: u64,
    action: Option<A>,
}

impl<A: Copy> GreedyHold<A> {
    pub(crate) fn new(interval: usize) -> GreedyHold<A> {
        GreedyHold {
            interval: interval as u64,
            action: None,
        }
    }

    /// The held choice at env step `step`, or `None` on a decision step (0, k, 2k, ..), where a
    /// decision is always taken afresh.
    pub(crate) fn at(&self, step: u32) -> Option<A> {
        self.action
            .filter(|_| !u64::from(step).is_multiple_of(self.interval))
    }

    /// Holds `action` until the next decision step, and returns it.
    pub(crate) fn hold(&mut self, action: A) -> A {
        self.action = Some(action);
        action
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(reward: f64, terminated: bool, truncated: bool) -> HeldStep {
        HeldStep {
            interval: 3,
            discount: 0.5,
            reward,
            terminated,
            truncated,
        }
    }

    /// By hand, k = 3, omega = 0.5: 1 + 0.5 * 2 + 0.25 * 4 = 3 after three steps; a terminal
    /// second step closes at 1 + 0.5 * 2 = 2; a truncation after two steps drops the decision,
    /// one on the third step closes it whole.
    #[test]
    fn a_step_goes_in_and_a_finished_decision_or_nothing_comes_out() {
        let mut held = HeldDecision::<usize, usize>::default();
        assert_eq!(held.play(step(1.0, false, false)), None);
        assert!(held.is_open());
        assert_eq!(held.play(step(2.0, false, false)), None);
        let done = held.play(step(4.0, false, false)).unwrap();
        assert_eq!((done.reward, done.len, done.terminal), (3.0, 3, false));
        assert!(!held.is_open());

        assert_eq!(held.play(step(1.0, false, false)), None);
        let done = held.play(step(2.0, true, false)).unwrap();
        assert_eq!((done.reward, done.len, done.terminal), (2.0, 2, true));

        assert_eq!(held.play(step(1.0, false, false)), None);
        assert_eq!(held.play(step(2.0, false, true)), None);
        assert!(!held.is_open(), "a decision cut short is dropped");

        held.play(step(1.0, false, false));
        held.play(step(1.0, false, false));
        let done = held.play(step(1.0, false, true)).unwrap();
        assert_eq!((done.reward, done.len, done.terminal), (1.75, 3, false));
    }

    /// With k = 1 every step is a whole decision returning the step's reward bit for bit (a -0
    /// stays -0), a truncated one included; nothing stays open.
    #[test]
    fn with_k_1_every_step_is_a_decision_of_its_own_reward() {
        let mut held = HeldDecision::<usize, usize>::default();
        for (reward, terminated, truncated) in
            [(-0.0, false, false), (0.3, false, true), (2.0, true, false)]
        {
            let done = held
                .play(HeldStep {
                    interval: 1,
                    ..step(reward, terminated, truncated)
                })
                .unwrap();
            assert_eq!(done.reward.to_bits(), f64::to_bits(reward));
            assert_eq!((done.len, done.terminal), (1, terminated));
            assert!(!held.is_open());
        }
    }

    /// The held action is replayed only while a decision is open; a checkpoint's decision is
    /// taken up only fewer than k steps in with a finite return.
    #[test]
    fn replay_and_resume_follow_the_open_decision() {
        let mut held = HeldDecision::<usize, u8> {
            action: 4,
            ..Default::default()
        };
        assert_eq!(held.replay(), None);
        assert!(held.resumable(3));
        held.play(step(1.0, false, false));
        assert_eq!(held.replay(), Some(4));
        held.play(step(1.0, false, false));
        assert!(held.resumable(3));
        assert!(
            !held.resumable(2),
            "k steps in is not a decision in progress"
        );
        held.reward = f64::NAN;
        assert!(!held.resumable(3));
    }

    /// omega^len as `powi` computes it: 0.5^3 = 0.125, and omega^1 is omega itself.
    #[test]
    fn the_discount_after_a_decision_is_omega_to_its_length() {
        assert_eq!(discount_after(0.5, 3), 0.125);
        assert_eq!(discount_after(0.9, 1), 0.9);
        assert_eq!(discount_after(0.9, 0), 1.0);
        assert_eq!(discount_after(0.9, 4), 0.9f64.powi(4));
    }
}
