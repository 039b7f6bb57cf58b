//! [`WIDTH`] point-mass games stepped together, structure of arrays: the batched core's step.
//!
//! Each lane is one game. Every formula of the step is the lone game's own, written once over
//! [`Real`](super::num::Real) (`sim::num`) and called here with one `F64s` per quantity, so a
//! lane's episode is the scalar [`super::Env`]'s bit for bit. What stays here is per-game
//! bookkeeping that a lane type cannot share with one game's code: an action's drive (an enum per
//! game), the step counters, the outcome enums, the encircling strategy (angles and a sort), the
//! polygon clipper's output order and the observation's nearest-first layout, each run lane by
//! lane on the same structure.

use super::capture::nearest_swept_sq;
use super::dynamics::PointMass;
use super::env::{Action, GameState};
use super::lanes::{F64s, Mask, Vec2s, WIDTH};
use super::num::Real;
use super::observation::margin_entry;
use super::pursuit::{Builtin, PursuitStrategy};
use super::rules::Rules;
use super::transition::{Clock, Ends, Potentials};
use super::vec2::{Vec2, V2};
use super::voronoi::{
    arena_corners, bisector, centroid_of, centroid_terms, crossing_tag, cut_edge, has_length,
    side_of, CAPACITY, WALL,
};
use super::world::{AgentState, Kinematics, Outcome, World};
use crate::scenario::{ObservationLayout, PhaseWeights, MAX_PURSUERS};

/// Position and velocity of one agent in every game of a block.
#[derive(Debug, Clone, Copy)]
struct Agents {
    pos: Vec2s,
    vel: Vec2s,
}

impl Kinematics for Agents {
    type N = F64s;

    #[inline(always)]
    fn pos(&self) -> Vec2s {
        self.pos
    }

    #[inline(always)]
    fn vel(&self) -> Vec2s {
        self.vel
    }
}

const ZERO: F64s = F64s([0.0; WIDTH]);
const ORIGIN: Vec2s = V2 { x: ZERO, y: ZERO };
const AT_REST: Agents = Agents {
    pos: ORIGIN,
    vel: ORIGIN,
};

/// The [`GameState`] of [`WIDTH`] games of one scenario (the weights are the batch's, shared).
#[derive(Debug, Clone)]
pub(super) struct Block {
    evader: Agents,
    pursuers: [Agents; MAX_PURSUERS],
    step: [u32; WIDTH],
    time: F64s,
    start_distances: [F64s; MAX_PURSUERS],
    potentials: Potentials<F64s>,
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
            potentials: Potentials {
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

    /// [`Block::world`] written over `world` in place (its pursuer count is kept).
    pub(super) fn world_into(&self, lane: usize, world: &mut World) {
        world.evader = AgentState::new(self.evader.pos.lane(lane), self.evader.vel.lane(lane));
        for (p, a) in world.pursuers_mut().iter_mut().zip(&self.pursuers) {
            *p = AgentState::new(a.pos.lane(lane), a.vel.lane(lane));
        }
        world.step = self.step[lane];
        world.time = self.time.0[lane];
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
        let e = &self.evader;
        let single = |v: F64s| v.0.map(|x| x as f32);
        // The evader's entries, then each pursuer's by index (eqs. 17-19, or relative).
        let (head, head_len) = spec.evader_entries(sc, e.pos, e.vel);
        let head = head.map(single);
        let mut per = [[[0.0f32; WIDTH]; 4]; MAX_PURSUERS];
        let mut margin = [[0.0f32; WIDTH]; MAX_PURSUERS];
        for (i, p) in self.pursuers[..n].iter().enumerate() {
            per[i] = spec
                .pursuer_entries(sc, p.pos, p.vel, e.pos, e.vel)
                .map(single);
            margin[i] = single(margin_entry(
                sc,
                self.potentials.distances[i],
                self.start_distances[i],
            ));
        }
        let time = single(spec.time_entry(self.time));
        // Each pursuer's place: by index, or nearest first with ties by index, the order of the
        // scalar encoder's insertion sort. A sort moves each game's entries differently, so a
        // block ranks instead: a pursuer comes after the earlier ones no nearer and the later
        // ones nearer.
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
            *d = rules.ctx.steer(p.pos, p.vel, *t);
        }
        // Everyone moves (Rules::advance), then the swept capture check (eqs. 3-4).
        let evader_before = self.evader.pos;
        let mut before = [ORIGIN; MAX_PURSUERS];
        for (b, p) in before.iter_mut().zip(&self.pursuers[..n]) {
            *b = p.pos;
        }
        let e = &mut self.evader;
        rules
            .evader_body
            .step(&mut e.pos, &mut e.vel, evader_drive, dt, l);
        for (p, d) in self.pursuers[..n].iter_mut().zip(&drives) {
            rules.pursuer_body.step(&mut p.pos, &mut p.vel, *d, dt, l);
        }
        let after = self.pursuers[..n].iter().map(|p| p.pos);
        let min_distance_sq = nearest_swept_sq(
            evader_before,
            self.evader.pos,
            before[..n].iter().copied().zip(after),
        );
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
                    *t = ctx.predicted_meeting(p.pos, e.pos, e.vel);
                }
            }
            Builtin::Voronoi(_) => {
                let cell = evader_cell(e.pos, &self.pursuers[..n], ctx.half_width, workspace);
                let centroid = cell.centroid();
                for (i, (t, p)) in targets.iter_mut().zip(&self.pursuers).enumerate() {
                    let bordering = cell.borders(i as u8 + 1);
                    *t = ctx.voronoi_target(p.pos, e.pos, centroid, bordering);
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

    /// The clock, then Rules::transition: the closest approach, the potentials of s', the
    /// outcome and the reward (Rules::finish).
    #[inline(always)]
    fn finish(
        &mut self,
        rules: &Rules<PointMass>,
        weights: &PhaseWeights,
        min_distance_sq: F64s,
    ) -> Stepped {
        let n = rules.scenario.pursuers;
        let mut clock = Clock {
            reached_horizon: Mask::splat(false),
            played_enough: Mask::splat(false),
            steps_left: F64s::splat(0.0),
        };
        for lane in 0..WIDTH {
            let c = rules.tick(&mut self.step[lane], &mut self.time.0[lane]);
            clock.reached_horizon.set(lane, c.reached_horizon);
            clock.played_enough.set(lane, c.played_enough);
            clock.steps_left.0[lane] = c.steps_left;
        }
        let t = rules.transition(
            &self.evader,
            &self.pursuers[..n],
            &self.start_distances,
            &self.potentials,
            min_distance_sq,
            &mut self.closest,
            clock,
        );
        for (lane, outcome) in self.outcome.iter_mut().enumerate() {
            let ends = Ends {
                captured: t.ends.captured.lane(lane),
                escaped: t.ends.escaped.lane(lane),
                timeout: t.ends.timeout.lane(lane),
            };
            *outcome = ends.outcome();
        }
        self.potentials = t.after;
        Stepped {
            rewards: t.terms.total(weights), // eq. 31
            outcomes: self.outcome,
        }
    }
}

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
    let [first, second] = &mut workspace.cells;
    for (k, corner) in arena_corners(half_width).into_iter().enumerate() {
        first.vertices[k] = Vec2s::splat(corner);
        first.tags[k] = F64s::splat(WALL as f64);
    }
    first.len = [4; WIDTH];
    let (mut front, mut back) = (first, second);
    for (j, p) in pursuers.iter().enumerate() {
        // A site on top of the evader cuts nothing: its bisector's sides are all 0, which keeps
        // every vertex, as the scalar code's skip does.
        let (normal, offset) = bisector(me, p.pos);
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
    /// The cut of each edge and its crossing's tag are the scalar clipper's ([`cut_edge`],
    /// [`crossing_tag`]); only the output order is kept here, as each game's own count of
    /// vertices written so far.
    #[inline(always)]
    fn clip_into(&self, normal: Vec2s, offset: F64s, tag: f64, out: &mut Cells) {
        let m = self.longest();
        let first_side = side_of(normal, offset, self.vertices[0]);
        let mut sa = first_side;
        // Where each game's next output vertex goes: written unconditionally, advanced when
        // the clipper emits it, so a game's output is in the scalar clipper's order.
        let mut written = [0usize; WIDTH];
        for k in 0..m {
            let (last, exists) = self.wraps(k);
            let a = self.vertices[k];
            let b = Vec2s::select(last, self.vertices[0], self.vertices[k + 1]);
            let sb = F64s::select(
                last,
                first_side,
                side_of(normal, offset, self.vertices[k + 1]),
            );
            let cut = cut_edge(a, b, sa, sb);
            let keeps = exists & cut.keeps;
            let crosses = exists & cut.crosses;
            let new_tag = crossing_tag(cut.keeps, F64s::splat(tag), self.tags[k]);
            for (lane, w) in written.iter_mut().enumerate() {
                // A convex cell cut by a line gains at most one vertex, so with at most eight
                // pursuers a cell has at most 12 of the 16 slots; the mask relies on that bound
                // and only spares the bounds checks.
                let at = *w % CAPACITY;
                out.vertices[at].set_lane(lane, a.lane(lane));
                out.tags[at].0[lane] = self.tags[k].0[lane];
                let at = (at + keeps.count(lane)) % CAPACITY;
                out.vertices[at].set_lane(lane, cut.crossing.lane(lane));
                out.tags[at].0[lane] = new_tag.0[lane];
                *w = at + crosses.count(lane);
            }
            sa = sb;
        }
        out.len = written;
    }

    /// ConvexPolygon::centroid: the area centroid, the vertex mean for a degenerate cell.
    #[inline(always)]
    fn centroid(&self) -> Vec2s {
        let mut moment = ORIGIN;
        let mut twice_area = ZERO;
        let mut mean = ORIGIN;
        for k in 0..self.longest() {
            let (last, exists) = self.wraps(k);
            let p = self.vertices[k];
            let q = Vec2s::select(last, self.vertices[0], self.vertices[k + 1]);
            let (w, m) = centroid_terms(p, q);
            twice_area = F64s::select(exists, twice_area + w, twice_area);
            moment = Vec2s::select(exists, moment + m, moment);
            mean = Vec2s::select(exists, mean + p, mean);
        }
        let count = F64s(std::array::from_fn(|lane| self.len[lane] as f64));
        centroid_of(twice_area, moment, mean, count)
    }

    /// ConvexPolygon::bisector_mask's bit `site`: an edge of positive length on its bisector.
    #[inline(always)]
    fn borders(&self, site: u8) -> Mask {
        let site = F64s::splat(site as f64);
        let mut found = Mask::splat(false);
        for k in 0..self.longest() {
            let (last, exists) = self.wraps(k);
            let next = Vec2s::select(last, self.vertices[0], self.vertices[k + 1]);
            let long = has_length(self.vertices[k], next);
            found = found | (exists & long & self.tags[k].eq(site));
        }
        found
    }
}
