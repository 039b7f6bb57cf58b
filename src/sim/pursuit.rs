//! Pursuit strategies: how the pursuers choose their drive each step. One trait, four strategies.

use super::dynamics::Dynamics;
use super::num::Real;
use super::vec2::{Vec2, V2};
use super::voronoi::with_voronoi_cell;
use super::world::{AgentState, World};
use crate::scenario::{StrategyKind, MAX_PURSUERS};

/// What a strategy may know besides the world: the arena and the bodies' limits.
#[derive(Debug, Clone, Copy)]
pub struct PursuitContext {
    pub half_width: f64,
    pub dt: f64,
    pub capture_radius: f64,
    pub evader_max_speed: f64,
    pub pursuer_max_speed: f64,
    pub pursuer_drive_accel: f64,
    pub pursuer_drag_per_mass: f64,
}

impl PursuitContext {
    pub fn new(
        half_width: f64,
        dt: f64,
        capture_radius: f64,
        evader: &dyn Dynamics,
        pursuer: &dyn Dynamics,
    ) -> Self {
        PursuitContext {
            half_width,
            dt,
            capture_radius,
            evader_max_speed: evader.max_speed(),
            pursuer_max_speed: pursuer.max_speed(),
            pursuer_drive_accel: pursuer.drive_accel(),
            pursuer_drag_per_mass: pursuer.drag_per_mass(),
        }
    }

    /// The drive that steers `p` towards flying at full speed straight for `target`: a velocity
    /// tracker with drag feed-forward, saturated at |u| = 1.
    // Inlined into each strategy's drives: it runs for every pursuer on every step.
    #[inline]
    pub fn steer_towards(&self, p: &AgentState, target: Vec2) -> Vec2 {
        self.steer(p.pos, p.vel, target)
    }

    /// [`PursuitContext::steer_towards`] for a pursuer at `pos` moving with `vel` in every game
    /// of `N`.
    #[inline(always)]
    pub(crate) fn steer<N: Real>(&self, pos: V2<N>, vel: V2<N>, target: V2<N>) -> V2<N> {
        let desired = self.desired(pos, target);
        let needed =
            (desired - vel) / N::splat(self.dt) + vel * N::splat(self.pursuer_drag_per_mass);
        (needed / N::splat(self.pursuer_drive_accel)).clamp_norm(1.0)
    }

    /// The velocity a pursuer at `p` wants: full speed straight for `target`.
    pub fn desired_towards(&self, p: &AgentState, target: Vec2) -> Vec2 {
        self.desired(p.pos, target)
    }

    #[inline(always)]
    fn desired<N: Real>(&self, pos: V2<N>, target: V2<N>) -> V2<N> {
        (target - pos).normalized_or_zero() * N::splat(self.pursuer_max_speed)
    }

    #[inline(always)]
    fn clamp_to_arena<N: Real>(&self, p: V2<N>) -> V2<N> {
        let h = self.half_width;
        V2::new(p.x.clamp(-h, h), p.y.clamp(-h, h))
    }

    /// Where the evader at `evader` moving with `evader_vel` will be when a pursuer at full speed
    /// from `from` could get there, assuming the evader keeps its velocity (two fixed-point
    /// iterations of the time to go), in every game of `N`.
    #[inline(always)]
    pub(crate) fn predicted_meeting<N: Real>(
        &self,
        from: V2<N>,
        evader: V2<N>,
        evader_vel: V2<N>,
    ) -> V2<N> {
        let speed = N::splat(self.pursuer_max_speed);
        let mut t_go = from.distance(evader) / speed;
        let mut aim = evader;
        for _ in 0..2 {
            aim = self.clamp_to_arena(evader + evader_vel * t_go);
            t_go = from.distance(aim) / speed;
        }
        aim
    }

    /// [`VoronoiPursuit`]'s target for a pursuer at `pursuer`, in every game of `N`: the centroid
    /// of the evader's cell if the pursuer's cell borders it (`bordering`), else the evader.
    #[inline(always)]
    pub(crate) fn voronoi_target<N: Real>(
        &self,
        pursuer: V2<N>,
        evader: V2<N>,
        centroid: V2<N>,
        bordering: N::Mask,
    ) -> V2<N> {
        // Close to the evader, the centroid and the evader nearly coincide; aim at the evader
        // itself so the last metres are not spent on a shrinking cell.
        let near = pursuer
            .distance(evader)
            .lt(N::splat(4.0 * self.capture_radius));
        V2::select(!near & bordering, centroid, evader)
    }
}

/// A pursuit strategy: picks the point every pursuer heads for at full speed. A point mass steers
/// there with [`PursuitContext::steer_towards`]; a robot is handed the desired velocity
/// [`PursuitContext::desired_towards`] and steers with its own controller.
pub trait PursuitStrategy: Send {
    /// Fills `targets[i]` (world frame) for every pursuer.
    fn targets(&mut self, world: &World, ctx: &PursuitContext, targets: &mut [Vec2]);

    /// Fills `drives[i]` (|drive| <= 1, world frame) for every pursuer.
    fn drives(&mut self, world: &World, ctx: &PursuitContext, drives: &mut [Vec2]) {
        let mut targets = [Vec2::ZERO; MAX_PURSUERS];
        let targets = &mut targets[..drives.len()];
        self.targets(world, ctx, targets);
        for ((d, p), t) in drives.iter_mut().zip(world.pursuers()).zip(targets.iter()) {
            *d = ctx.steer_towards(p, *t);
        }
    }

    /// Fills `velocities[i]` with the velocity each pursuer wants.
    fn desired_velocities(&mut self, world: &World, ctx: &PursuitContext, velocities: &mut [Vec2]) {
        let mut targets = [Vec2::ZERO; MAX_PURSUERS];
        let targets = &mut targets[..velocities.len()];
        self.targets(world, ctx, targets);
        for ((v, p), t) in velocities
            .iter_mut()
            .zip(world.pursuers())
            .zip(targets.iter())
        {
            *v = ctx.desired_towards(p, *t);
        }
    }
}

/// One of the built-in strategies by value, dispatched without a virtual call. None of them keeps
/// anything between steps, so one value can serve any number of games of a scenario.
#[derive(Debug, Clone, Copy)]
pub enum Builtin {
    Pure(Pure),
    Intercept(Intercept),
    Encircle(Encircle),
    Voronoi(VoronoiPursuit),
}

impl Builtin {
    /// The strategy a scenario names, as [`build`] makes it.
    pub fn new(kind: StrategyKind) -> Self {
        match kind {
            StrategyKind::Pure => Builtin::Pure(Pure),
            StrategyKind::Intercept => Builtin::Intercept(Intercept),
            StrategyKind::Encircle => Builtin::Encircle(Encircle::default()),
            StrategyKind::Voronoi => Builtin::Voronoi(VoronoiPursuit),
        }
    }
}

impl PursuitStrategy for Builtin {
    fn targets(&mut self, world: &World, ctx: &PursuitContext, targets: &mut [Vec2]) {
        match self {
            Builtin::Pure(s) => s.targets(world, ctx, targets),
            Builtin::Intercept(s) => s.targets(world, ctx, targets),
            Builtin::Encircle(s) => s.targets(world, ctx, targets),
            Builtin::Voronoi(s) => s.targets(world, ctx, targets),
        }
    }
}

/// Pure pursuit: every pursuer heads for the evader's current position.
#[derive(Debug, Default, Clone, Copy)]
pub struct Pure;

impl PursuitStrategy for Pure {
    fn targets(&mut self, world: &World, _ctx: &PursuitContext, targets: &mut [Vec2]) {
        targets.fill(world.evader.pos);
    }
}

/// Interception: every pursuer heads for the evader's predicted position.
#[derive(Debug, Default, Clone, Copy)]
pub struct Intercept;

impl PursuitStrategy for Intercept {
    fn targets(&mut self, world: &World, ctx: &PursuitContext, targets: &mut [Vec2]) {
        for (t, p) in targets.iter_mut().zip(world.pursuers()) {
            *t = ctx.predicted_meeting(p.pos, world.evader.pos, world.evader.vel);
        }
    }
}

/// Encirclement: pursuers keep their angular order around the evader, take evenly spread slots in
/// that order, and aim at a point on their slot's ray at a fraction of their current range, so the
/// ring tightens as it closes. Near the evader a pursuer intercepts directly.
#[derive(Debug, Clone, Copy)]
pub struct Encircle {
    /// Fraction of its current range at which a pursuer aims along its slot's ray.
    pub closing_fraction: f64,
    /// Within this many capture radii a pursuer stops holding its slot and intercepts.
    pub strike_radii: f64,
}

impl Default for Encircle {
    fn default() -> Self {
        Encircle {
            closing_fraction: 0.6,
            strike_radii: 8.0,
        }
    }
}

impl PursuitStrategy for Encircle {
    fn targets(&mut self, world: &World, ctx: &PursuitContext, targets: &mut [Vec2]) {
        let e = world.evader.pos;
        let pursuers = world.pursuers();
        let n = pursuers.len();
        let mut bearing = [0.0f64; MAX_PURSUERS];
        let mut order = [0usize; MAX_PURSUERS];
        for i in 0..n {
            bearing[i] = (pursuers[i].pos - e).angle();
            order[i] = i;
        }
        order[..n].sort_unstable_by(|&a, &b| bearing[a].total_cmp(&bearing[b]));
        // Rotate the slot pattern to sit as close as possible to where the pursuers already are:
        // the circular mean of (bearing of the k-th pursuer - 2 pi k / n).
        let spacing = std::f64::consts::TAU / n as f64;
        let mut phase = Vec2::ZERO;
        for (k, &i) in order[..n].iter().enumerate() {
            phase += Vec2::from_angle(bearing[i] - spacing * k as f64);
        }
        let phase = phase.angle();
        for (k, &i) in order[..n].iter().enumerate() {
            let p = &pursuers[i];
            let range = p.pos.distance(e);
            targets[i] = if range < self.strike_radii * ctx.capture_radius {
                ctx.predicted_meeting(p.pos, world.evader.pos, world.evader.vel)
            } else {
                let slot = Vec2::from_angle(phase + spacing * k as f64);
                ctx.clamp_to_arena(e + slot * (self.closing_fraction * range))
            };
        }
    }
}

/// Voronoi pursuit: a pursuer whose Voronoi cell borders the evader's heads for the centroid of the
/// evader's cell (clipped to the arena), which shrinks that cell; a pursuer not bordering it heads
/// for the evader.
#[derive(Debug, Default, Clone, Copy)]
pub struct VoronoiPursuit;

impl PursuitStrategy for VoronoiPursuit {
    fn targets(&mut self, world: &World, ctx: &PursuitContext, targets: &mut [Vec2]) {
        let pursuers = world.pursuers();
        let mut sites = [Vec2::ZERO; MAX_PURSUERS + 1];
        sites[0] = world.evader.pos;
        for (s, p) in sites[1..].iter_mut().zip(pursuers) {
            *s = p.pos;
        }
        let sites = &sites[..=pursuers.len()];
        let (centroid, bordering) = with_voronoi_cell(sites, 0, ctx.half_width, |cell| {
            (cell.centroid(), cell.bisector_mask())
        });
        for (i, p) in pursuers.iter().enumerate() {
            let borders = bordering & (1 << (i + 1)) != 0;
            targets[i] = ctx.voronoi_target(p.pos, world.evader.pos, centroid, borders);
        }
    }
}
