//! How an agent moves under a drive command. Behind a trait so another body (a differential-drive
//! ground robot with a turn-rate limit, say) can replace the point mass without touching the game loop.

use super::vec2::Vec2;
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

impl Dynamics for PointMass {
    fn advance(&self, agent: &mut AgentState, drive: Vec2, dt: f64, half_width: f64) {
        let drive = drive.clamp_norm(1.0);
        let accel = drive * self.drive_accel - agent.vel * self.drag_per_mass;
        let old_vel = agent.vel;
        // eq. 15: v <- v + a dt; eq. 2: |v| <= v_max
        let mut vel = (agent.vel + accel * dt).clamp_norm(self.max_speed);
        // eq. 16 as written: the position moves with the velocity at the start of the step.
        let mut pos = agent.pos + old_vel * dt;
        // Walls: stop on the wall and lose the velocity component into it.
        if pos.x > half_width {
            pos.x = half_width;
            vel.x = vel.x.min(0.0);
        } else if pos.x < -half_width {
            pos.x = -half_width;
            vel.x = vel.x.max(0.0);
        }
        if pos.y > half_width {
            pos.y = half_width;
            vel.y = vel.y.min(0.0);
        } else if pos.y < -half_width {
            pos.y = -half_width;
            vel.y = vel.y.max(0.0);
        }
        agent.pos = pos;
        agent.vel = vel;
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
