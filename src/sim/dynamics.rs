//! How an agent moves under a drive command. Behind a trait so another body (a differential-drive
//! ground robot with a turn-rate limit, say) can replace the point mass without touching the game loop.

use super::num::{Cond, Real};
use super::vec2::{Vec2, V2};
use super::world::AgentState;

/// An agent's equations of motion.
pub trait Dynamics: Send + Sync {
    /// Advances `agent` by one step of `dt` seconds under `drive` (world frame, |drive| <= 1) in the
    /// arena `[-half_width, half_width]^2`.
    fn advance(&self, agent: &mut AgentState, drive: Vec2, dt: f64, half_width: f64);

    /// The largest speed this body can reach, m/s.
    fn max_speed(&self) -> f64;

    /// The drive acceleration at full command, m/s^2.
    fn drive_accel(&self) -> f64;

    /// Drag deceleration per unit speed, 1/s.
    fn drag_per_mass(&self) -> f64;
}

/// The paper's point mass: `a = u a_drive - (k_d / m) v`, explicit Euler (eqs. 15-16), speed clamp
/// (eq. 2), walls that stop the velocity component into them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointMass {
    /// a_drive, m/s^2: acceleration at |u| = 1 (thrust ratio x g).
    pub drive_accel: f64,
    /// k_d / m, 1/s: linear drag per unit mass.
    pub drag_per_mass: f64,
    /// v_max, m/s (eq. 2).
    pub max_speed: f64,
}

impl PointMass {
    /// One step of the point mass at `pos` moving with `vel`, in every game of `N`.
    #[inline(always)]
    pub(crate) fn step<N: Real>(
        &self,
        pos: &mut V2<N>,
        vel: &mut V2<N>,
        drive: V2<N>,
        dt: f64,
        half_width: f64,
    ) {
        let drive = drive.clamp_norm(1.0);
        let accel = drive * N::splat(self.drive_accel) - *vel * N::splat(self.drag_per_mass);
        let old_vel = *vel;
        // eq. 15: v <- v + a dt; eq. 2: |v| <= v_max
        let mut new_vel = (*vel + accel * N::splat(dt)).clamp_norm(self.max_speed);
        // eq. 16 as written: the position moves with the velocity at the start of the step.
        let mut new_pos = *pos + old_vel * N::splat(dt);
        wall(&mut new_pos.x, &mut new_vel.x, half_width);
        wall(&mut new_pos.y, &mut new_vel.y, half_width);
        *pos = new_pos;
        *vel = new_vel;
    }
}

/// A wall along one axis: an agent past it stops on it and loses the velocity component into it.
#[inline(always)]
fn wall<N: Real>(pos: &mut N, vel: &mut N, half_width: f64) {
    let (hi, lo) = (N::splat(half_width), N::splat(-half_width));
    let (past_hi, past_lo) = (pos.gt(hi), pos.lt(lo));
    // Away from the walls, the common case, nothing changes: the lone game branches here as a
    // plain `if` would, instead of computing both selects (docs/performance.md).
    if !(past_hi | past_lo).any() {
        return;
    }
    let zero = N::splat(0.0);
    *vel = N::select(
        past_hi,
        vel.min(zero),
        N::select(past_lo, vel.max(zero), *vel),
    );
    *pos = N::select(past_hi, hi, N::select(past_lo, lo, *pos));
}

impl Dynamics for PointMass {
    // Inlined into the game's step, as the separate scalar code was: it runs for every agent on
    // every step of a lone game (docs/performance.md, "Instructions per step").
    #[inline]
    fn advance(&self, agent: &mut AgentState, drive: Vec2, dt: f64, half_width: f64) {
        self.step(&mut agent.pos, &mut agent.vel, drive, dt, half_width);
    }

    fn max_speed(&self) -> f64 {
        self.max_speed
    }

    fn drive_accel(&self) -> f64 {
        self.drive_accel
    }

    fn drag_per_mass(&self) -> f64 {
        self.drag_per_mass
    }
}
