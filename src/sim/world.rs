//! The game state: one evader, up to [`MAX_PURSUERS`] pursuers, the clock.

use super::num::Real;
use super::vec2::{Vec2, V2};
use crate::scenario::MAX_PURSUERS;
use serde::{Deserialize, Serialize};

/// One agent: position g (m) and velocity v (m/s), eqs. 17-18; a robot also has a heading and a
/// turn rate (both stay 0 for a point mass, which has neither).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AgentState {
    pub pos: Vec2,
    pub vel: Vec2,
    /// Robots: the body's heading, radians counter-clockwise from +x, in (-pi, pi]. Not in the
    /// serialized form, which the checkpoints written before robots existed fix: a robot run
    /// resumed mid-episode restarts its robots facing +x (`docs/robots.md`).
    #[serde(skip)]
    pub heading: f64,
    /// Robots: the body's turn rate, rad/s (serialized like `heading`).
    #[serde(skip)]
    pub turn_rate: f64,
}

impl AgentState {
    /// A point-mass agent (no heading).
    pub const fn new(pos: Vec2, vel: Vec2) -> Self {
        AgentState {
            pos,
            vel,
            heading: 0.0,
            turn_rate: 0.0,
        }
    }

    /// A robot at `pos` facing `heading`, with velocity `vel` and turn rate `turn_rate`.
    pub const fn robot(pos: Vec2, vel: Vec2, heading: f64, turn_rate: f64) -> Self {
        AgentState {
            pos,
            vel,
            heading,
            turn_rate,
        }
    }
}

/// An agent's position and velocity in every game of `N`, for the formulas written once for one
/// game and for a block of games (`sim::num`).
pub(crate) trait Kinematics {
    type N: Real;
    fn pos(&self) -> V2<Self::N>;
    fn vel(&self) -> V2<Self::N>;
}

impl Kinematics for AgentState {
    type N = f64;

    #[inline(always)]
    fn pos(&self) -> Vec2 {
        self.pos
    }

    #[inline(always)]
    fn vel(&self) -> Vec2 {
        self.vel
    }
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// A pursuer came within the capture radius (failure).
    Captured,
    /// The regime's success: survived to T (slow), or got farther from every pursuer than at the
    /// start after t_min (fast).
    Escaped,
    /// Fast regime only: T reached without success (failure).
    Timeout,
}

impl Outcome {
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Captured => "captured",
            Outcome::Escaped => "escaped",
            Outcome::Timeout => "timeout",
        }
    }

    pub fn is_success(self) -> bool {
        self == Outcome::Escaped
    }
}

/// Everything that moves, at one instant. Fixed-size so a step never allocates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct World {
    pub evader: AgentState,
    pursuers: [AgentState; MAX_PURSUERS],
    n: usize,
    /// Steps taken since the start.
    pub step: u32,
    /// Seconds since the start, `step * dt`.
    pub time: f64,
}

impl World {
    /// A world at time 0; `pursuers.len()` must be at most [`MAX_PURSUERS`].
    pub fn new(evader: AgentState, pursuers: &[AgentState]) -> Self {
        assert!(
            !pursuers.is_empty() && pursuers.len() <= MAX_PURSUERS,
            "1..={MAX_PURSUERS} pursuers"
        );
        let mut all = [AgentState::default(); MAX_PURSUERS];
        all[..pursuers.len()].copy_from_slice(pursuers);
        World {
            evader,
            pursuers: all,
            n: pursuers.len(),
            step: 0,
            time: 0.0,
        }
    }

    #[inline]
    pub fn pursuers(&self) -> &[AgentState] {
        &self.pursuers[..self.n]
    }

    #[inline]
    pub fn pursuers_mut(&mut self) -> &mut [AgentState] {
        &mut self.pursuers[..self.n]
    }

    #[inline]
    pub fn pursuer_count(&self) -> usize {
        self.n
    }

    /// rho_i for every pursuer (eq. 4), into `out[..n]`.
    pub fn distances(&self, out: &mut [f64; MAX_PURSUERS]) {
        for (d, p) in out.iter_mut().zip(self.pursuers()) {
            *d = self.evader.pos.distance(p.pos);
        }
    }

    /// The smallest evader-pursuer distance now.
    pub fn nearest_distance(&self) -> f64 {
        self.pursuers()
            .iter()
            .map(|p| self.evader.pos.distance(p.pos))
            .fold(f64::INFINITY, f64::min)
    }
}
