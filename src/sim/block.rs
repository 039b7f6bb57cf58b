//! [`WIDTH`] point-mass games stepped together, structure of arrays: the batched core's step.
//!
//! Each lane is one game and computes exactly what [`Rules::step`] computes for it, operation for
//! operation (see `sim::lanes`), so a lane's episode is the scalar [`super::Env`]'s bit for bit;
//! only where the scalar code branches, a block computes both sides and keeps one per lane. The
//! parts that are per-game bookkeeping (an action's drive, the polygon clipper's output order, the
//! observation's nearest-first layout) run lane by lane on the same structure.

use super::dynamics::PointMass;
use super::env::{Action, GameState, Rules};
use super::lanes::{select, F64s, Mask, Vec2s, WIDTH};
use super::pursuit::{Builtin, PursuitContext, PursuitStrategy};
use super::vec2::Vec2;
use super::voronoi::WALL;
use super::world::{AgentState, Outcome, World};
use crate::scenario::{ObservationLayout, PhaseWeights, Regime, Shaping, MAX_PURSUERS};

/// Position and velocity of one agent in every game of a block.
#[derive(Debug, Clone, Copy)]
struct Agents {
    pos: Vec2s,
    vel: Vec2s,
}

const ZERO: F64s = F64s([0.0; WIDTH]);
const ORIGIN: Vec2s = Vec2s { x: ZERO, y: ZERO };
const AT_REST: Agents = Agents {
    pos: ORIGIN,
    vel: ORIGIN,
};

/// The scalar game's cached potentials (`env::Potentials`) of every game of a block.
#[derive(Debug, Clone, Copy)]
struct PotentialsLanes {
    position: F64s,
    velocity: F64s,
    centre_distance: F64s,
    distances: [F64s; MAX_PURSUERS],
}

/// The [`GameState`] of [`WIDTH`] games of one scenario (the weights are the batch's, shared).
#[derive(Debug, Clone)]
pub(super) struct Block {
    evader: Agents,
    pursuers: [Agents; MAX_PURSUERS],
    step: [u32; WIDTH],
    time: F64s,
    start_distances: [F64s; MAX_PURSUERS],
    potentials: PotentialsLanes,
    outcome: [Option<Outcome>; WIDTH],
    closest: F64s,
}

/// A block step's working memory, kept between steps so a step neither zeroes nor copies it.
pub(super) struct Workspace {
    cells: [Cells; 2],
}

impl Workspace {
    pub(super) fn new() -> Workspace {
        let blank = Cells {
            vertices: [ORIGIN; CAPACITY],
            tags: [F64s::splat(WALL as f64); CAPACITY],
            len: [0; WIDTH],
        };
        Workspace {
            cells: [blank, blank],
        }
    }
}

/// What a block's step reports for each game.
pub(super) struct Stepped {
    pub rewards: F64s,
    pub outcomes: [Option<Outcome>; WIDTH],
}

impl Block {
    /// Every game at rest at the origin; load a state into each lane before stepping.
    pub(super) fn new() -> Block {
        Block {
            evader: AT_REST,
            pursuers: [AT_REST; MAX_PURSUERS],
            step: [0; WIDTH],
            time: ZERO,
            start_distances: [ZERO; MAX_PURSUERS],
            potentials: PotentialsLanes {
                position: ZERO,
                velocity: ZERO,
                centre_distance: ZERO,
                distances: [ZERO; MAX_PURSUERS],
            },
            outcome: [None; WIDTH],
            closest: ZERO,
        }
    }

    /// Makes game `lane` the point-mass game `st` (whose weights must be the batch's).
    pub(super) fn load(&mut self, lane: usize, st: &GameState) {
        let w = &st.world;
        self.evader.pos.set_lane(lane, w.evader.pos);
        self.evader.vel.set_lane(lane, w.evader.vel);
        for (agents, p) in self.pursuers.iter_mut().zip(w.pursuers()) {
            agents.pos.set_lane(lane, p.pos);
            agents.vel.set_lane(lane, p.vel);
        }
        self.step[lane] = w.step;
        self.time.0[lane] = w.time;
        for i in 0..MAX_PURSUERS {
            self.start_distances[i].0[lane] = st.start_distances[i];
            self.potentials.distances[i].0[lane] = st.potentials.distances[i];
        }
        self.potentials.position.0[lane] = st.potentials.position;
        self.potentials.velocity.0[lane] = st.potentials.velocity;
        self.potentials.centre_distance.0[lane] = st.potentials.centre_distance;
        self.outcome[lane] = st.outcome;
        self.closest.0[lane] = st.closest;
    }

    /// Game `lane`'s world, with `n` pursuers.
    pub(super) fn world(&self, lane: usize, n: usize) -> World {
        let agent = |a: &Agents| AgentState::new(a.pos.lane(lane), a.vel.lane(lane));
        let mut pursuers = [AgentState::default(); MAX_PURSUERS];
        for (p, a) in pursuers.iter_mut().zip(&self.pursuers[..n]) {
            *p = agent(a);
        }
        let mut world = World::new(agent(&self.evader), &pursuers[..n]);
        world.step = self.step[lane];
        world.time = self.time.0[lane];
        world
    }

    pub(super) fn outcome(&self, lane: usize) -> Option<Outcome> {
        self.outcome[lane]
    }

    pub(super) fn closest_approach(&self, lane: usize) -> f64 {
        self.closest.0[lane]
    }

    /// [`Rules::observe`] of the block's first `games` games into consecutive rows of `out`
    /// (`games` rows of `size`): `ObservationSpec::encode_scaled`'s entries, computed for every
    /// game at once, then written in each game's order.
    #[inline(always)]
    pub(super) fn observe_rows(
        &self,
        rules: &Rules<PointMass>,
        out: &mut [f32],
        size: usize,
        games: usize,
    ) {
        let spec = &rules.observation;
        let sc = &rules.scales;
        let n = rules.scenario.pursuers;
        let l = spec.half_width;
        let e = &self.evader;
        let single = |v: F64s| v.0.map(|x| x as f32);
        // The evader's entries, then each pursuer's by index (eqs. 17-19, or relative).
        let (head, head_len): ([[f32; WIDTH]; 6], usize) = match spec.layout {
            ObservationLayout::Paper => {
                let z = [0.0; WIDTH];
                let head = [
                    single(e.pos.x * sc.inv_l),
                    single(e.pos.y * sc.inv_l),
                    single(e.vel.x * sc.inv_ve),
                    single(e.vel.y * sc.inv_ve),
                    z,
                    z,
                ];
                (head, 4)
            }
            ObservationLayout::Relative => {
                let head = [
                    single(e.vel.x * sc.inv_ve),
                    single(e.vel.y * sc.inv_ve),
                    single((l - e.pos.x) * sc.inv_width),
                    single((e.pos.x + l) * sc.inv_width),
                    single((l - e.pos.y) * sc.inv_width),
                    single((e.pos.y + l) * sc.inv_width),
                ];
                (head, 6)
            }
        };
        let mut per = [[[0.0f32; WIDTH]; 4]; MAX_PURSUERS];
        let mut margin = [[0.0f32; WIDTH]; MAX_PURSUERS];
        for (i, p) in self.pursuers[..n].iter().enumerate() {
            per[i] = match spec.layout {
                ObservationLayout::Paper => [
                    single(p.pos.x * sc.inv_l),
                    single(p.pos.y * sc.inv_l),
                    single(p.vel.x * sc.inv_vp),
                    single(p.vel.y * sc.inv_vp),
                ],
                ObservationLayout::Relative => {
                    let dp = p.pos - e.pos;
                    let dv = p.vel - e.vel;
                    [
                        single(dp.x * sc.inv_width),
                        single(dp.y * sc.inv_width),
                        single(dv.x * sc.inv_rel_speed),
                        single(dv.y * sc.inv_rel_speed),
                    ]
                }
            };
            let opening = self.potentials.distances[i] - self.start_distances[i];
            margin[i] = single((opening * sc.inv_width).clamp(-1.0, 1.0));
        }
        let time = single((1.0 - self.time / spec.horizon).clamp(0.0, 1.0));
        // Each pursuer's place: by index, or nearest first with ties by index (the scalar
        // encoder's insertion sort): after the earlier ones no nearer, before the later farther.
        let d = &self.potentials.distances;
        let mut place = [[0usize; WIDTH]; MAX_PURSUERS];
        if spec.layout == ObservationLayout::Relative {
            for i in 0..n {
                for j in 0..n {
                    let before = if j < i { d[j].le(d[i]) } else { d[j].lt(d[i]) };
                    if j != i {
                        for (p, lane) in place[i].iter_mut().zip(0..WIDTH) {
                            *p += before.count(lane);
                        }
                    }
                }
            }
        } else {
            for (i, p) in place[..n].iter_mut().enumerate() {
                *p = [i; WIDTH];
            }
        }
        for (lane, row) in out.chunks_exact_mut(size).take(games).enumerate() {
            for (r, h) in row.iter_mut().zip(&head[..head_len]) {
                *r = h[lane];
            }
            for i in 0..n {
                let at = head_len + 4 * place[i][lane];
                for (r, v) in row[at..at + 4].iter_mut().zip(&per[i]) {
                    *r = v[lane];
                }
            }
            let mut k = head_len + 4 * n;
            if spec.start_margin {
                for i in 0..n {
                    row[k + place[i][lane]] = margin[i][lane];
                }
                k += n;
            }
            if spec.time_aware {
                row[k] = time[lane];
            }
        }
    }

    /// [`Rules::step`] of every game with its evader action and the built-in `strategy`. A game
    /// whose episode has ended steps too, into a state nobody reads; reset it afterwards.
    #[inline(always)]
    pub(super) fn step(
        &mut self,
        rules: &Rules<PointMass>,
        strategy: Builtin,
        weights: &PhaseWeights,
        actions: &[Action; WIDTH],
        workspace: &mut Workspace,
    ) -> Stepped {
        let s = &rules.scenario;
        let n = s.pursuers;
        let dt = s.time.dt;
        let l = s.arena.half_width;
        // Everyone's drive on s (Rules::decide).
        let frame = s.physics.action_frame;
        let mut evader_drive = ORIGIN;
        for (lane, a) in actions.iter().enumerate() {
            evader_drive.set_lane(lane, a.drive(frame, self.evader.vel.lane(lane)));
        }
        let mut targets = [ORIGIN; MAX_PURSUERS];
        self.targets(rules, strategy, &mut targets[..n], workspace);
        let mut drives = [ORIGIN; MAX_PURSUERS];
        for ((d, p), t) in drives.iter_mut().zip(&self.pursuers[..n]).zip(&targets) {
            *d = steer_towards(&rules.ctx, p, *t);
        }
        // Everyone moves (Rules::advance), then the swept capture check (eqs. 3-4).
        let evader_before = self.evader.pos;
        let mut before = [ORIGIN; MAX_PURSUERS];
        for (b, p) in before.iter_mut().zip(&self.pursuers[..n]) {
            *b = p.pos;
        }
        advance(&rules.evader_body, &mut self.evader, evader_drive, dt, l);
        for (p, d) in self.pursuers[..n].iter_mut().zip(&drives) {
            advance(&rules.pursuer_body, p, *d, dt, l);
        }
        let mut min_distance_sq = F64s::splat(f64::INFINITY);
        for (p0, p1) in before[..n].iter().zip(&self.pursuers[..n]) {
            let r0 = *p0 - evader_before;
            let d = swept_min_distance_sq(r0, p1.pos - self.evader.pos);
            min_distance_sq = min_distance_sq.min(d);
        }
        self.finish(rules, weights, min_distance_sq)
    }

    /// The point each pursuer heads for ([`PursuitStrategy::targets`]).
    #[inline(always)]
    fn targets(
        &self,
        rules: &Rules<PointMass>,
        strategy: Builtin,
        targets: &mut [Vec2s],
        workspace: &mut Workspace,
    ) {
        let ctx = &rules.ctx;
        let n = targets.len();
        let e = &self.evader;
        match strategy {
            Builtin::Pure(_) => targets.fill(e.pos),
            Builtin::Intercept(_) => {
                for (t, p) in targets.iter_mut().zip(&self.pursuers) {
                    *t = predicted_meeting(ctx, p.pos, e);
                }
            }
            Builtin::Voronoi(_) => {
                let cell = evader_cell(e.pos, &self.pursuers[..n], ctx.half_width, workspace);
                let centroid = cell.centroid();
                let near_range = F64s::splat(4.0 * ctx.capture_radius);
                for (i, (t, p)) in targets.iter_mut().zip(&self.pursuers).enumerate() {
                    let near = p.pos.distance(e.pos).lt(near_range);
                    let bordering = cell.borders(i as u8 + 1);
                    *t = Vec2s::select(!near & bordering, centroid, e.pos);
                }
            }
            // Angles and a sort: game by game, with the scalar strategy itself.
            Builtin::Encircle(mut encircle) => {
                let mut lane_targets = [Vec2::ZERO; MAX_PURSUERS];
                for lane in 0..WIDTH {
                    let world = self.world(lane, n);
                    encircle.targets(&world, ctx, &mut lane_targets[..n]);
                    for (t, v) in targets.iter_mut().zip(&lane_targets) {
                        t.set_lane(lane, *v);
                    }
                }
            }
        }
    }

    /// The clock, the closest approach, the potentials of s', the outcome and the reward
    /// (Rules::finish).
    #[inline(always)]
    fn finish(
        &mut self,
        rules: &Rules<PointMass>,
        weights: &PhaseWeights,
        min_distance_sq: F64s,
    ) -> Stepped {
        let s = &rules.scenario;
        let n = s.pursuers;
        let dt = s.time.dt;
        let mut reached_horizon = Mask::splat(false);
        let mut played_enough = Mask::splat(false);
        for lane in 0..WIDTH {
            self.step[lane] += 1;
            self.time.0[lane] = self.step[lane] as f64 * dt;
            reached_horizon.set(lane, self.step[lane] >= rules.horizon_steps);
            played_enough.set(lane, self.step[lane] >= rules.min_play_steps);
        }
        let min_distance = min_distance_sq.sqrt();
        self.closest = self.closest.min(min_distance);

        let after = self.potentials_of(rules);
        let captured = min_distance.le(F64s::splat(s.capture.radius));
        let (escaped, timeout) = match s.regime {
            Regime::Slow => (!captured & reached_horizon, Mask::splat(false)),
            Regime::Fast => {
                let mut farther = Mask::splat(true);
                for (now, start) in after.distances[..n].iter().zip(&self.start_distances) {
                    farther = farther & now.gt(*start);
                }
                let escaped = !captured & played_enough & farther;
                (escaped, !captured & !escaped & reached_horizon)
            }
        };
        let ended = captured | escaped | timeout;
        let rewards = self.reward(rules, weights, &after, escaped, ended);
        for lane in 0..WIDTH {
            self.outcome[lane] = if captured.lane(lane) {
                Some(Outcome::Captured)
            } else if escaped.lane(lane) {
                Some(Outcome::Escaped)
            } else if timeout.lane(lane) {
                Some(Outcome::Timeout)
            } else {
                None
            };
        }
        self.potentials = after;
        Stepped {
            rewards,
            outcomes: self.outcome,
        }
    }

    /// Rules::potentials_of every game's current world.
    #[inline(always)]
    fn potentials_of(&self, rules: &Rules<PointMass>) -> PotentialsLanes {
        let r = &rules.scenario.reward;
        let n = rules.scenario.pursuers;
        let e = &self.evader;
        let capture_radius = F64s::splat(rules.scenario.capture.radius);
        let influence = F64s::splat(r.influence_radius);
        let mut pot = PotentialsLanes {
            position: ZERO,
            velocity: ZERO,
            centre_distance: ZERO,
            distances: [ZERO; MAX_PURSUERS],
        };
        for (d, p) in pot.distances.iter_mut().zip(&self.pursuers[..n]) {
            let offset = e.pos - p.pos;
            let rho = offset.norm();
            *d = rho;
            // Both potentials vanish outside rho_0 (eqs. 22, 24).
            let inside = rho.le(influence);
            // Far from every game's evader, the common case: nothing to add.
            if !inside.any() {
                continue;
            }
            // eq. 22, rho clamped below at the capture radius.
            let u_g = r.position_gain * (1.0 / rho.max(capture_radius) - 1.0 / r.influence_radius);
            pot.position = select(inside, pot.position + u_g, pot.position);
            // eqs. 24-25: beta (g_e - g_p).(v_p - v_e) / |g_e - g_p|, 0 at rho = 0.
            let v_re = p.vel - e.vel;
            let u_v = select(rho.eq(ZERO), ZERO, r.velocity_gain * offset.dot(v_re) / rho);
            pot.velocity = select(inside, pot.velocity + u_v, pot.velocity);
        }
        // g_ce (eq. 27) and rho(g_e, g_ce).
        let mut sum = ORIGIN;
        for p in &self.pursuers[..n] {
            sum = sum + p.pos;
        }
        pot.centre_distance = e.pos.distance(sum / n as f64);
        pot
    }

    /// Rules::reward's total (eq. 31) for every game, from the cached potentials of s to `after`.
    #[inline(always)]
    fn reward(
        &self,
        rules: &Rules<PointMass>,
        weights: &PhaseWeights,
        after: &PotentialsLanes,
        escaped: Mask,
        ended: Mask,
    ) -> F64s {
        let before = &self.potentials;
        let s = &rules.scenario;
        let r = &s.reward;
        let n = s.pursuers;
        let (r_g, r_v) = match r.shaping {
            // eqs. 23, 26
            Shaping::Difference => (
                -(after.position - before.position),
                -(after.velocity - before.velocity),
            ),
            Shaping::PotentialBased => {
                let gamma = select(ended, ZERO, F64s::splat(r.shaping_discount));
                (
                    -(gamma * after.position - before.position),
                    -(gamma * after.velocity - before.velocity),
                )
            }
        };
        // eq. 21: escaped +c_2; captured or timed out -c_1.
        let r_c = select(
            escaped,
            F64s::splat(r.success_bonus),
            select(ended, F64s::splat(-r.fail_penalty), ZERO),
        );
        // eq. 28
        let r_ce = after.centre_distance - before.centre_distance;
        // eqs. 29-30: inside the pursuers' bounding box.
        let (mut lo, mut hi) = (
            Vec2s::splat(Vec2::new(f64::MAX, f64::MAX)),
            Vec2s::splat(Vec2::new(f64::MIN, f64::MIN)),
        );
        for p in &self.pursuers[..n] {
            lo.x = lo.x.min(p.pos.x);
            lo.y = lo.y.min(p.pos.y);
            hi.x = hi.x.max(p.pos.x);
            hi.y = hi.y.max(p.pos.y);
        }
        let e = self.evader.pos;
        let surrounded = lo.x.le(e.x) & e.x.le(hi.x) & lo.y.le(e.y) & e.y.le(hi.y);
        let r_su = select(
            surrounded,
            F64s::splat(-r.surround_weight),
            F64s::splat(r.surround_weight),
        );
        let r_m = if s.regime == Regime::Fast {
            // The scalar code's f64 `sum`, started from the same neutral element.
            let mut opening = F64s::splat(std::iter::empty::<f64>().sum());
            for (now, then) in after.distances[..n].iter().zip(&before.distances) {
                opening = opening + (*now - *then);
            }
            opening / rules.mobility_scale
        } else {
            ZERO
        };
        // eq. 31, RewardBreakdown::weighted_total's order.
        let mut total = rules.bias + weights.mobility * r_m;
        for (t, w) in [r_g, r_v, r_c, r_ce, r_su].iter().zip(weights.theta) {
            total = total + *t * w;
        }
        total
    }
}

/// [`PointMass`]'s step (eqs. 2, 15-16 and the walls) for one agent of every game.
#[inline(always)]
fn advance(body: &PointMass, agent: &mut Agents, drive: Vec2s, dt: f64, half_width: f64) {
    let drive = drive.clamp_norm(1.0);
    let accel = drive * body.drive_accel - agent.vel * body.drag_per_mass;
    let old_vel = agent.vel;
    let mut vel = (agent.vel + accel * dt).clamp_norm(body.max_speed); // eqs. 15, 2
    let mut pos = agent.pos + old_vel * dt; // eq. 16
    wall(&mut pos.x, &mut vel.x, half_width);
    wall(&mut pos.y, &mut vel.y, half_width);
    agent.pos = pos;
    agent.vel = vel;
}

/// Stops on a wall and loses the velocity component into it, along one axis.
#[inline(always)]
fn wall(pos: &mut F64s, vel: &mut F64s, half_width: f64) {
    let (hi, lo) = (F64s::splat(half_width), F64s::splat(-half_width));
    let (past_hi, past_lo) = (pos.gt(hi), pos.lt(lo));
    *vel = select(past_hi, vel.min(ZERO), select(past_lo, vel.max(ZERO), *vel));
    *pos = select(past_hi, hi, select(past_lo, lo, *pos));
}

/// [`super::capture::swept_min_distance_sq`] for every game.
#[inline(always)]
fn swept_min_distance_sq(r0: Vec2s, r1: Vec2s) -> F64s {
    let d = r1 - r0;
    let len_sq = d.norm_sq();
    let tau = (-r0.dot(d) / len_sq).clamp(0.0, 1.0);
    select(len_sq.eq(ZERO), r0.norm_sq(), (r0 + d * tau).norm_sq())
}

/// [`PursuitContext::steer_towards`] for one pursuer of every game.
#[inline(always)]
fn steer_towards(ctx: &PursuitContext, p: &Agents, target: Vec2s) -> Vec2s {
    let desired = (target - p.pos).normalized_or_zero() * ctx.pursuer_max_speed;
    let needed = (desired - p.vel) / ctx.dt + p.vel * ctx.pursuer_drag_per_mass;
    (needed / ctx.pursuer_drive_accel).clamp_norm(1.0)
}

/// PursuitContext::predicted_meeting for a pursuer at `from` in every game.
#[inline(always)]
fn predicted_meeting(ctx: &PursuitContext, from: Vec2s, evader: &Agents) -> Vec2s {
    let h = ctx.half_width;
    let mut t_go = from.distance(evader.pos) / ctx.pursuer_max_speed;
    let mut aim = evader.pos;
    for _ in 0..2 {
        let ahead = evader.pos + evader.vel * t_go;
        aim = Vec2s::new(ahead.x.clamp(-h, h), ahead.y.clamp(-h, h));
        t_go = from.distance(aim) / ctx.pursuer_max_speed;
    }
    aim
}

/// Vertex capacity of a cell: the 4 corners plus one per cut, as in `sim::voronoi`.
const CAPACITY: usize = 16;

/// The evader's Voronoi cell in every game (`sim::voronoi::ConvexPolygon`, one per lane): edge `k`
/// runs from vertex `k` to `k + 1` and carries the tag of the site whose bisector it lies on.
#[derive(Clone, Copy)]
struct Cells {
    vertices: [Vec2s; CAPACITY],
    tags: [F64s; CAPACITY],
    len: [usize; WIDTH],
}

/// `sim::voronoi::with_voronoi_cell` of the evader (site 0) among the pursuers (sites 1..=n),
/// built in the workspace's two buffers.
#[inline(always)]
fn evader_cell<'w>(
    me: Vec2s,
    pursuers: &[Agents],
    half_width: f64,
    workspace: &'w mut Workspace,
) -> &'w Cells {
    let h = half_width;
    let [first, second] = &mut workspace.cells;
    for (k, (x, y)) in [(-h, -h), (h, -h), (h, h), (-h, h)].into_iter().enumerate() {
        first.vertices[k] = Vec2s::splat(Vec2::new(x, y));
        first.tags[k] = F64s::splat(WALL as f64);
    }
    first.len = [4; WIDTH];
    let (mut front, mut back) = (first, second);
    for (j, p) in pursuers.iter().enumerate() {
        let other = p.pos;
        // 2 x.(other - me) <= |other|^2 - |me|^2. A site on top of the evader cuts nothing: its
        // sides are all 0, which keeps every vertex, as the scalar code's skip does.
        let normal = other - me;
        let offset = 0.5 * (other.norm_sq() - me.norm_sq());
        front.clip_into(normal, offset, (j + 1) as f64, back);
        std::mem::swap(&mut front, &mut back);
    }
    front
}

impl Cells {
    #[inline(always)]
    fn longest(&self) -> usize {
        self.len.iter().copied().max().unwrap_or(0)
    }

    /// Whether vertex `k` is game by game the last one (its edge wraps to vertex 0), and whether
    /// it exists at all.
    #[inline(always)]
    fn wraps(&self, k: usize) -> (Mask, Mask) {
        (
            Mask(std::array::from_fn(|lane| {
                Mask::bits(k + 1 == self.len[lane])
            })),
            Mask(std::array::from_fn(|lane| Mask::bits(k < self.len[lane]))),
        )
    }

    /// ConvexPolygon::clip_into without its early return: when the half-plane holds the whole
    /// cell, every vertex is kept with its tag and no crossing is added, which is the same cell.
    #[inline(always)]
    fn clip_into(&self, normal: Vec2s, offset: F64s, tag: f64, out: &mut Cells) {
        let m = self.longest();
        let side_of = |v: Vec2s| normal.dot(v) - offset;
        let first_side = side_of(self.vertices[0]);
        let mut sa = first_side;
        // Where each game's next output vertex goes: written unconditionally, advanced when
        // the clipper emits it, so a game's output is in the scalar clipper's order.
        let mut written = [0usize; WIDTH];
        for k in 0..m {
            let (last, exists) = self.wraps(k);
            let a = self.vertices[k];
            let b = Vec2s::select(last, self.vertices[0], self.vertices[k + 1]);
            let sb = select(last, first_side, side_of(self.vertices[k + 1]));
            let (a_in, b_in) = (sa.le(ZERO), sb.le(ZERO));
            let keeps = exists & a_in;
            let crosses = exists & ((a_in & !b_in) | (!a_in & b_in));
            // Written in every game but kept only where the edge crosses the cut.
            let crossing = if crosses.any() {
                a + (b - a) * (sa / (sa - sb))
            } else {
                a
            };
            // Leaving the half-plane the cut edge starts (the new tag); entering, the crossing
            // continues the original edge.
            let crossing_tag = select(a_in, F64s::splat(tag), self.tags[k]);
            for (lane, w) in written.iter_mut().enumerate() {
                // A convex cell cut by a line gains at most one vertex, so with at most eight
                // pursuers a cell has at most 12 of the 16 slots; the mask relies on that bound
                // and only spares the bounds checks.
                let at = *w % CAPACITY;
                out.vertices[at].set_lane(lane, a.lane(lane));
                out.tags[at].0[lane] = self.tags[k].0[lane];
                let at = (at + keeps.count(lane)) % CAPACITY;
                out.vertices[at].set_lane(lane, crossing.lane(lane));
                out.tags[at].0[lane] = crossing_tag.0[lane];
                *w = at + crosses.count(lane);
            }
            sa = sb;
        }
        out.len = written;
    }

    /// ConvexPolygon::centroid: the area centroid, the vertex mean for a degenerate cell.
    #[inline(always)]
    fn centroid(&self) -> Vec2s {
        let mut c = ORIGIN;
        let mut a = ZERO;
        let mut mean = ORIGIN;
        for k in 0..self.longest() {
            let (last, exists) = self.wraps(k);
            let p = self.vertices[k];
            let q = Vec2s::select(last, self.vertices[0], self.vertices[k + 1]);
            let w = p.cross(q);
            a = select(exists, a + w, a);
            c = Vec2s::select(exists, c + (p + q) * w, c);
            mean = Vec2s::select(exists, mean + p, mean);
        }
        let count = F64s(std::array::from_fn(|lane| self.len[lane].max(1) as f64));
        Vec2s::select(a.abs().lt(F64s::splat(1e-12)), mean / count, c / (3.0 * a))
    }

    /// ConvexPolygon::bisector_mask's bit `site`: an edge of positive length on its bisector.
    #[inline(always)]
    fn borders(&self, site: u8) -> Mask {
        let site = F64s::splat(site as f64);
        let mut found = Mask::splat(false);
        for k in 0..self.longest() {
            let (last, exists) = self.wraps(k);
            let next = Vec2s::select(last, self.vertices[0], self.vertices[k + 1]);
            let long = (next - self.vertices[k]).norm_sq().gt(F64s::splat(1e-18));
            found = found | (exists & long & self.tags[k].eq(site));
        }
        found
    }
}
