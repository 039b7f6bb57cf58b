//! Differential-drive robots on rapier2d: the rigid-body world of `physics.dynamics = "diff-drive"`
//! scenarios (`docs/robots.md`).
//!
//! Every agent is a dynamic disc with mass and moment of inertia, driven by two wheels. Each physics
//! substep, for every robot: the steering controller ([`steer`]) turns the desired velocity into a
//! forward speed and a turn rate, the wheels move towards them within their acceleration and speed
//! limits ([`drive_wheels`]), and the body's velocity is set to what the wheels give, along the
//! heading: the sideways velocity is cancelled (the usual top-down tyre model). Then rapier steps
//! the bodies and resolves contacts with the static walls and between robots.
//!
//! The tyre model's limit: a real tyre holds only so much sideways force and skids beyond it; here
//! the grip is perfect up to the sideways acceleration `v omega <= lateral_grip` that the turn-rate
//! limit enforces, and what rapier integrates in one substep is a straight move along the heading,
//! so between two substeps a turning robot slips sideways by at most `lateral_grip x substep` m/s
//! (in open space; a contact can push a body sideways, and the next substep cancels that).
//!
//! Determinism: rapier is deterministic on one machine for one build (no randomness, arena-ordered
//! sets, no threads without its `parallel` feature, which this crate leaves off); every
//! [`RobotWorld::load`] builds a fresh rapier world, so an episode depends only on its start state.

use super::vec2::Vec2;
use super::world::World;
use crate::scenario::{Scenario, MAX_PURSUERS};
use rapier2d_f64::prelude::{
    ColliderBuilder, ColliderSet, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle, Vector,
};

/// One robot's drive limits (the evader's and the pursuers' differ in speed and acceleration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveLimits {
    /// Largest wheel speed, m/s: the robot's top speed (its role's max speed).
    pub max_wheel_speed: f64,
    /// Largest change of a wheel's speed, m/s^2 (its role's drive acceleration).
    pub wheel_accel: f64,
    /// Largest sideways acceleration `v omega` the tyres hold, m/s^2 (the same drive acceleration).
    pub lateral_grip: f64,
    /// Largest turn rate, rad/s.
    pub max_turn_rate: f64,
    /// Distance between the wheels, m.
    pub wheel_base: f64,
}

impl DriveLimits {
    /// The evader's (`pursuer = false`) or a pursuer's limits in a robot scenario.
    pub fn of(scenario: &Scenario, pursuer: bool) -> DriveLimits {
        let p = &scenario.physics;
        let robot = scenario
            .robot
            .as_ref()
            .expect("a diff-drive scenario has a checked [robot] table");
        let (max_speed, thrust) = if pursuer {
            (p.pursuer_max_speed, p.pursuer_thrust_ratio)
        } else {
            (p.evader_max_speed, p.evader_thrust_ratio)
        };
        DriveLimits {
            max_wheel_speed: max_speed,
            wheel_accel: thrust * p.gravity,
            lateral_grip: thrust * p.gravity,
            max_turn_rate: robot.max_turn_rate,
            wheel_base: robot.wheel_base,
        }
    }

    /// The largest turn rate at forward speed `speed`: the cap, or the grip's `lateral_grip / |v|`.
    pub fn turn_rate_limit(&self, speed: f64) -> f64 {
        let s = speed.abs();
        if s * self.max_turn_rate > self.lateral_grip {
            self.lateral_grip / s
        } else {
            self.max_turn_rate
        }
    }

    /// The angular acceleration of both wheels at their limit in opposite directions, 2 a_w / b.
    pub fn angular_accel(&self) -> f64 {
        2.0 * self.wheel_accel / self.wheel_base
    }
}

/// What two wheels do, as the body's forward speed and turn rate (wheels `v -+ omega b / 2`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelMotion {
    /// Forward speed along the heading, m/s.
    pub speed: f64,
    /// Turn rate, rad/s, counter-clockwise positive.
    pub turn_rate: f64,
}

/// `angle` wrapped into [-pi, pi].
pub fn wrap_angle(angle: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let a = angle.rem_euclid(TAU);
    if a > PI {
        a - TAU
    } else {
        a
    }
}

/// The steering controller: the forward speed and turn rate a robot facing `heading` and moving
/// at `speed` aims for to follow `desired` (world frame, m/s). It turns towards the desired
/// direction as fast as the grip allows at its speed and as it can still stop the turn on target
/// (half the wheels' angular braking, for margin; the last `substep` closes the rest), and drives
/// at the desired speed times the cosine of the heading error: slower in sharp turns, where the
/// grip then allows a faster turn, and not at all beyond 90 degrees, where it turns first. A
/// (near-)zero desired velocity means stop.
pub fn steer(
    limits: &DriveLimits,
    heading: f64,
    speed: f64,
    desired: Vec2,
    substep: f64,
) -> WheelMotion {
    let want = desired.norm();
    if want < 1e-9 {
        return WheelMotion::default();
    }
    let error = wrap_angle(desired.angle() - heading);
    let braking = (limits.angular_accel() * error.abs()).sqrt();
    let turn_rate = error.signum()
        * limits
            .turn_rate_limit(speed)
            .min(braking)
            .min(error.abs() / substep);
    let wheel_room = limits.max_wheel_speed - turn_rate.abs() * limits.wheel_base / 2.0;
    WheelMotion {
        speed: (want * error.cos().max(0.0)).min(wheel_room).max(0.0),
        turn_rate,
    }
}

/// One substep of the wheels, from the body's `current` motion towards `target`, each wheel's
/// speed changing by at most `wheel_accel x h`: the turn takes what it needs of that first (a
/// turn-rate change of d costs each wheel d b / 2), the forward speed gets the rest. The wheels
/// then stay within `max_wheel_speed` (the forward speed gives way to the turn) and the turn rate
/// within [`DriveLimits::turn_rate_limit`] at the new speed.
pub fn drive_wheels(
    limits: &DriveLimits,
    current: WheelMotion,
    target: WheelMotion,
    h: f64,
) -> WheelMotion {
    let half = limits.wheel_base / 2.0;
    let dv = limits.wheel_accel * h;
    let turn_change = (target.turn_rate - current.turn_rate).clamp(-dv / half, dv / half);
    let room = dv - turn_change.abs() * half;
    let speed_change = (target.speed - current.speed).clamp(-room, room);
    let mut turn_rate = current.turn_rate + turn_change;
    let mut speed = current.speed + speed_change;
    // A wheel past its top speed (after a push, or a turn at speed) gives way: the turn first,
    // within what the wheels can do at all, then the forward speed.
    let w = limits.max_wheel_speed;
    turn_rate = turn_rate.clamp(-w / half, w / half);
    let speed_room = w - turn_rate.abs() * half;
    speed = speed.clamp(-speed_room, speed_room);
    let cap = limits.turn_rate_limit(speed);
    WheelMotion {
        speed,
        turn_rate: turn_rate.clamp(-cap, cap),
    }
}

fn to_rapier(v: Vec2) -> Vector {
    Vector::new(v.x, v.y)
}

fn from_rapier(v: Vector) -> Vec2 {
    Vec2::new(v.x, v.y)
}

/// The rigid-body world of one robot game: the robots (evader first) and the four walls.
pub struct RobotWorld {
    physics: PhysicsWorld,
    bodies: [RigidBodyHandle; MAX_PURSUERS + 1],
    /// Robots in the world: the evader and n pursuers.
    count: usize,
    evader: DriveLimits,
    pursuer: DriveLimits,
    body_radius: f64,
    mass: f64,
    half_width: f64,
    substep: f64,
    substeps: u32,
}

impl RobotWorld {
    /// The world of the robot scenario `scenario` (panics without a `[robot]` table); empty until
    /// [`RobotWorld::load`].
    pub fn new(scenario: &Scenario) -> RobotWorld {
        let robot = scenario
            .robot
            .as_ref()
            .expect("a diff-drive scenario has a checked [robot] table");
        RobotWorld {
            physics: PhysicsWorld::default(),
            bodies: [RigidBodyHandle::invalid(); MAX_PURSUERS + 1],
            count: 0,
            evader: DriveLimits::of(scenario, false),
            pursuer: DriveLimits::of(scenario, true),
            body_radius: robot.body_radius,
            mass: robot.mass,
            half_width: scenario.arena.half_width,
            substep: robot.substep,
            substeps: scenario.substeps(),
        }
    }

    /// The robots' disc radius, m.
    pub fn body_radius(&self) -> f64 {
        self.body_radius
    }

    /// The limits of robot `i` (0 the evader, 1.. the pursuers).
    pub fn limits(&self, i: usize) -> &DriveLimits {
        if i == 0 {
            &self.evader
        } else {
            &self.pursuer
        }
    }

    /// Builds a fresh rapier world holding `world`'s robots (position, heading, velocity, turn
    /// rate) inside the walls, so that what follows depends on this state alone.
    pub fn load(&mut self, world: &World) {
        let mut physics = PhysicsWorld {
            gravity: Vector::ZERO,
            ..PhysicsWorld::default()
        };
        physics.integration_parameters.dt = self.substep;
        add_walls(&mut physics.colliders, self.half_width);
        let agents = std::iter::once(&world.evader).chain(world.pursuers());
        self.count = 0;
        for (slot, a) in self.bodies.iter_mut().zip(agents) {
            let body = RigidBodyBuilder::dynamic()
                .translation(to_rapier(a.pos))
                .rotation(a.heading)
                .linvel(to_rapier(a.vel))
                .angvel(a.turn_rate)
                .can_sleep(false)
                .build();
            // Frictionless, inelastic bumpers: a contact pushes a disc through its centre and never
            // spins it, so only the wheels turn a robot.
            let collider = ColliderBuilder::ball(self.body_radius)
                .mass(self.mass)
                .friction(0.0)
                .restitution(0.0)
                .build();
            let handle = physics.bodies.insert(body);
            physics
                .colliders
                .insert_with_parent(collider, handle, &mut physics.bodies);
            *slot = handle;
            self.count += 1;
        }
        self.physics = physics;
    }

    /// Plays one decision step: every robot follows its desired velocity (`desired[0]` the
    /// evader's, then the pursuers') for all the substeps of `dt`. Writes the robots' new state
    /// into `world` (not its clock) and returns the smallest squared evader-pursuer distance over
    /// the step, swept along each substep's straight-line motion (eqs. 3-4).
    pub fn step(&mut self, world: &mut World, desired: &[Vec2]) -> f64 {
        debug_assert_eq!(desired.len(), self.count);
        let n = self.count;
        let mut before = [Vec2::ZERO; MAX_PURSUERS + 1];
        let mut min_distance_sq = f64::INFINITY;
        for (i, b) in before[..n].iter_mut().enumerate() {
            *b = self.position(i);
        }
        for _ in 0..self.substeps {
            for (i, (&handle, &want)) in self.bodies[..n].iter().zip(desired).enumerate() {
                let limits = *self.limits(i);
                let body = &mut self.physics.bodies[handle];
                let heading = body.rotation().angle();
                let forward = Vec2::from_angle(heading);
                let current = WheelMotion {
                    speed: from_rapier(body.linvel()).dot(forward),
                    turn_rate: body.angvel(),
                };
                let target = steer(&limits, heading, current.speed, want, self.substep);
                let next = drive_wheels(&limits, current, target, self.substep);
                // The tyre model: the velocity is the wheels', along the heading; sideways is gone.
                body.set_linvel(to_rapier(forward * next.speed), true);
                body.set_angvel(next.turn_rate, true);
            }
            self.physics.step();
            let evader_now = self.position(0);
            let evader_before = before[0];
            for (i, b) in before[..n].iter_mut().enumerate().skip(1) {
                let now = self.position(i);
                let d = super::capture::swept_sq(*b - evader_before, now - evader_now);
                min_distance_sq = min_distance_sq.min(d);
                *b = now;
            }
            before[0] = evader_now;
        }
        world.evader = self.agent_state(0);
        for (i, p) in world.pursuers_mut().iter_mut().enumerate() {
            *p = self.agent_state(i + 1);
        }
        min_distance_sq
    }

    fn position(&self, i: usize) -> Vec2 {
        from_rapier(self.physics.bodies[self.bodies[i]].translation())
    }

    fn agent_state(&self, i: usize) -> super::world::AgentState {
        let body = &self.physics.bodies[self.bodies[i]];
        super::world::AgentState::robot(
            from_rapier(body.translation()),
            from_rapier(body.linvel()),
            body.rotation().angle(),
            body.angvel(),
        )
    }
}

/// Four static boxes whose inner faces are the arena's walls `[-L, L]^2`, thick enough that no
/// robot reaches their far side.
fn add_walls(colliders: &mut ColliderSet, half_width: f64) {
    let thickness = 0.1 * half_width;
    let long = half_width + 2.0 * thickness;
    let offset = half_width + thickness;
    for (x, y, hx, hy) in [
        (offset, 0.0, thickness, long),
        (-offset, 0.0, thickness, long),
        (0.0, offset, long, thickness),
        (0.0, -offset, long, thickness),
    ] {
        colliders.insert(
            ColliderBuilder::cuboid(hx, hy)
                .translation(Vector::new(x, y))
                .friction(0.0)
                .restitution(0.0)
                .build(),
        );
    }
}
