//! What one game is made of besides its rules: the evader's action (eq. 20), what a step reports,
//! and what a game changes from step to step.

use super::reward::RewardBreakdown;
use super::transition::Potentials;
use super::vec2::Vec2;
use super::world::{Outcome, World};
use crate::scenario::{ActionFrame, PhaseWeights, MAX_PURSUERS};

/// The evader's five manoeuvres (eq. 20).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Action {
    /// E0: no drive.
    Idle = 0,
    /// E1: forward (+y in the world frame).
    Forward = 1,
    /// E2: backward (-y).
    Backward = 2,
    /// E3: left (-x).
    Left = 3,
    /// E4: right (+x).
    Right = 4,
}

impl Action {
    /// Size of the action set.
    pub const COUNT: usize = 5;
    pub const ALL: [Action; 5] = [
        Action::Idle,
        Action::Forward,
        Action::Backward,
        Action::Left,
        Action::Right,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    /// The action with this index; panics past [`Action::COUNT`].
    pub fn from_index(i: usize) -> Action {
        Action::ALL[i]
    }

    /// The unit drive this action commands, in the world frame, for an evader moving with `vel`.
    #[inline]
    pub fn drive(self, frame: ActionFrame, vel: Vec2) -> Vec2 {
        let (forward, left) = match frame {
            ActionFrame::World => (Vec2::new(0.0, 1.0), Vec2::new(-1.0, 0.0)),
            ActionFrame::Body => {
                // Forward is along the velocity; at rest the body faces +y.
                let f = if vel.norm() > 1e-9 {
                    vel.normalized_or_zero()
                } else {
                    Vec2::new(0.0, 1.0)
                };
                (f, f.perp())
            }
        };
        match self {
            Action::Idle => Vec2::ZERO,
            Action::Forward => forward,
            Action::Backward => -forward,
            Action::Left => left,
            Action::Right => -left,
        }
    }
}

/// What one step reports (Gymnasium's `(reward, terminated, info)`; the game itself never
/// truncates: a cut-off comes from outside, from a step budget or a wrapper).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    pub reward: RewardBreakdown,
    /// Set on the step that ended the episode.
    pub outcome: Option<Outcome>,
    /// The task ended (captured, escaped, timeout): do not bootstrap.
    pub terminated: bool,
    /// The smallest evader-pursuer distance during this step (swept).
    pub min_distance: f64,
}

/// What one game changes from step to step (a robot game also has its rigid-body world).
#[derive(Debug, Clone, Copy)]
pub(crate) struct GameState {
    pub(super) world: World,
    pub(super) start_distances: [f64; MAX_PURSUERS],
    pub(super) potentials: Potentials,
    pub(super) weights: PhaseWeights,
    pub(super) outcome: Option<Outcome>,
    pub(super) closest: f64,
}

impl GameState {
    pub(crate) fn world(&self) -> &World {
        &self.world
    }

    pub(crate) fn outcome(&self) -> Option<Outcome> {
        self.outcome
    }

    pub(crate) fn closest_approach(&self) -> f64 {
        self.closest
    }
}
