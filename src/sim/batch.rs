//! Many games stepped in one call: the batched core behind the Python vector env, usable from Rust
//! training loops too.
//!
//! Every output lives in buffers the caller owns (structure of arrays over environments: one
//! observation matrix, one reward vector, ...), so a step allocates nothing. Environments reset
//! themselves in Gymnasium's *next-step* mode: the step that ends an episode reports it
//! (`terminated`, the outcome, the last observation); the following step ignores that env's
//! action, starts its next episode and reports the first observation with reward 0.
//!
//! Env `i` reset with seed `s_i` plays the episodes `seeds::stream_episode_seed(s_i, 0, 1, ...)`,
//! the same as one [`Env`] reset with those seeds in turn. With `threads > 1` the envs are split
//! into up to that many contiguous chunks (of whole lane groups for point-mass games, see
//! [`Games`]): the calling thread steps the first chunk and a private rayon pool of `threads - 1`
//! the others; the results do not depend on the thread count, since each env only touches its own
//! state and rows.

use super::block::{Block, Stepped, Workspace};
use super::dynamics::PointMass;
use super::env::{Action, GameState};
use super::lanes::WIDTH;
use super::pursuit::Builtin;
use super::robot::RobotWorld;
use super::rules::Rules;
use super::world::{Outcome, World};
use crate::scenario::{PhaseWeights, Scenario};
use crate::sim::seeds::stream_episode_seed;

/// An outcome as one byte, for the batched `outcome` buffer: 0 while the episode runs.
pub fn outcome_code(outcome: Option<Outcome>) -> u8 {
    match outcome {
        None => 0,
        Some(Outcome::Captured) => 1,
        Some(Outcome::Escaped) => 2,
        Some(Outcome::Timeout) => 3,
    }
}

/// One env's seed stream.
#[derive(Debug, Clone, Copy)]
struct Stream {
    seed: u64,
    episode: u64,
    /// The last step ended the episode: the next step resets instead (next-step autoreset).
    needs_reset: bool,
}

impl Stream {
    fn start(seed: u64) -> Stream {
        Stream {
            seed,
            episode: 0,
            needs_reset: false,
        }
    }

    /// The seed of the stream's next episode.
    fn next_episode(&mut self) -> u64 {
        self.episode += 1;
        self.needs_reset = false;
        stream_episode_seed(self.seed, self.episode)
    }
}

/// [`WIDTH`] point-mass envs stepped together (`sim::block`), each with its seed stream.
struct LaneGroup {
    block: Block,
    streams: [Stream; WIDTH],
}

impl LaneGroup {
    /// Resets lane `lane` from `seed` through the scalar reset, with `scratch` as its workspace.
    fn reset_lane(&mut self, rules: &Rules, scratch: &mut GameState, lane: usize, seed: u64) {
        rules.reset(scratch, None, seed);
        self.block.load(lane, scratch);
    }
}

/// A robot env: its game state, its rigid-body world and its seed stream.
struct Slot {
    state: GameState,
    robots: Box<RobotWorld>,
    stream: Stream,
}

/// The games of a batch. Point-mass games are stepped [`WIDTH`] at a time, structure of arrays; the
/// last group is padded with games that play on unseen. Robot games step one by one, each in its
/// own rigid-body world.
enum Games {
    Blocks(Vec<LaneGroup>),
    Robots(Vec<Slot>),
}

impl Games {
    /// How many games a thread takes at a time: a lane group, or one robot game.
    fn unit(&self) -> usize {
        match self {
            Games::Blocks(_) => WIDTH,
            Games::Robots(_) => 1,
        }
    }
}

/// The caller's output buffers for one batched call, one row or entry per env.
pub struct BatchOutput<'a> {
    /// `num_envs x observation_size`, row-major.
    pub observations: &'a mut [f32],
    pub rewards: &'a mut [f64],
    pub terminated: &'a mut [bool],
    /// Always false: the game never truncates (`docs/game.md`); kept for Gymnasium's API.
    pub truncated: &'a mut [bool],
    /// [`outcome_code`] of the episode's end on the step that ended it, else 0.
    pub outcomes: &'a mut [u8],
}

impl BatchOutput<'_> {
    fn check(&self, n: usize, obs: usize) {
        assert_eq!(
            self.observations.len(),
            n * obs,
            "observations: num_envs x size"
        );
        assert_eq!(self.rewards.len(), n, "rewards: one per env");
        assert_eq!(self.terminated.len(), n, "terminated: one per env");
        assert_eq!(self.truncated.len(), n, "truncated: one per env");
        assert_eq!(self.outcomes.len(), n, "outcomes: one per env");
    }

    /// Env `i`'s results for a step that started its next episode.
    fn put_reset(&mut self, i: usize) {
        self.rewards[i] = 0.0;
        self.terminated[i] = false;
        self.truncated[i] = false;
        self.outcomes[i] = 0;
    }

    /// Env `i`'s results for a played step.
    fn put_step(&mut self, i: usize, reward: f64, outcome: Option<Outcome>) {
        self.rewards[i] = reward;
        self.terminated[i] = outcome.is_some();
        self.truncated[i] = false;
        self.outcomes[i] = outcome_code(outcome);
    }
}

/// `num_envs` games of one scenario.
pub struct BatchEnv {
    rules: Rules,
    strategy: Builtin,
    /// The reward's weights: the schedule's first phase, for every game.
    weights: PhaseWeights,
    games: Games,
    num_envs: usize,
    observation_size: usize,
    pool: Option<rayon::ThreadPool>,
    threads: usize,
    extension: VectorExtension,
}

impl BatchEnv {
    /// `num_envs` games of `scenario`, stepped on up to `threads` threads (1: the calling thread
    /// only; point-mass games are shared out in groups of [`WIDTH`], so at most one thread per
    /// group; [`BatchEnv::threads`] says how many).
    /// Each env starts as if reset with seed `i`; call [`BatchEnv::reset`] before stepping.
    pub fn new(scenario: &Scenario, num_envs: usize, threads: usize) -> BatchEnv {
        assert!(num_envs >= 1, "at least one env");
        assert!(threads >= 1, "at least one thread");
        let rules = Rules::point_mass(scenario);
        let mut scratch = rules.placeholder_state();
        let games = match rules.robot_world() {
            None => Games::Blocks(
                (0..num_envs.div_ceil(WIDTH))
                    .map(|b| {
                        let mut lanes = LaneGroup {
                            block: Block::new(),
                            streams: [Stream::start(0); WIDTH],
                        };
                        for lane in 0..WIDTH {
                            let seed = (b * WIDTH + lane) as u64;
                            lanes.streams[lane] = Stream::start(seed);
                            lanes.reset_lane(&rules, &mut scratch, lane, seed);
                        }
                        lanes
                    })
                    .collect(),
            ),
            Some(_) => Games::Robots(
                (0..num_envs)
                    .map(|i| {
                        let mut slot = Slot {
                            state: rules.placeholder_state(),
                            robots: Box::new(rules.robot_world().expect("a robot scenario")),
                            stream: Stream::start(i as u64),
                        };
                        rules.reset(&mut slot.state, Some(&mut slot.robots), i as u64);
                        slot
                    })
                    .collect(),
            ),
        };
        let threads = threads.min(num_envs.div_ceil(games.unit()));
        let pool = (threads > 1).then(|| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads - 1)
                .build()
                .expect("a rayon pool for the batch")
        });
        BatchEnv {
            strategy: Builtin::new(scenario.strategy),
            weights: scenario.reward.schedule.first_weights(),
            observation_size: rules.observation_size(),
            rules,
            games,
            num_envs,
            pool,
            threads,
            extension: VectorExtension::best(),
        }
    }

    pub fn num_envs(&self) -> usize {
        self.num_envs
    }

    pub fn observation_size(&self) -> usize {
        self.observation_size
    }

    pub fn threads(&self) -> usize {
        self.threads
    }

    pub fn scenario(&self) -> &Scenario {
        self.rules.scenario()
    }

    /// The vector extension point-mass steps run on ([`VectorExtension::best`] unless set).
    pub fn vector_extension(&self) -> VectorExtension {
        self.extension
    }

    /// Runs point-mass steps on `extension` from now on (to compare extensions: the results are
    /// the same on every one), if this CPU has it.
    pub fn set_vector_extension(
        &mut self,
        extension: VectorExtension,
    ) -> Result<(), UnavailableExtension> {
        if !extension.is_available() {
            return Err(UnavailableExtension(extension));
        }
        self.extension = extension;
        Ok(())
    }

    /// Env `i`'s game state as it is now.
    pub fn world(&self, i: usize) -> World {
        match &self.games {
            Games::Blocks(groups) => groups[i / WIDTH]
                .block
                .world(i % WIDTH, self.rules.scenario().pursuers),
            Games::Robots(slots) => *slots[i].state.world(),
        }
    }

    /// [`BatchEnv::world`] written over `world`, which must have the scenario's pursuer count: no
    /// copy of a whole world per call, for a caller that keeps every game's world.
    pub fn world_into(&self, i: usize, world: &mut World) {
        match &self.games {
            Games::Blocks(groups) => groups[i / WIDTH].block.world_into(i % WIDTH, world),
            Games::Robots(slots) => *world = *slots[i].state.world(),
        }
    }

    /// Env `i`'s outcome, once its episode has ended (until the step that resets it).
    pub fn outcome(&self, i: usize) -> Option<Outcome> {
        match &self.games {
            Games::Blocks(groups) => groups[i / WIDTH].block.outcome(i % WIDTH),
            Games::Robots(slots) => slots[i].state.outcome(),
        }
    }

    /// Env `i`'s smallest evader-pursuer distance so far this episode.
    pub fn closest_approach(&self, i: usize) -> f64 {
        match &self.games {
            Games::Blocks(groups) => groups[i / WIDTH].block.closest_approach(i % WIDTH),
            Games::Robots(slots) => slots[i].state.closest_approach(),
        }
    }

    /// Starts env `i`'s seed stream at `seeds[i]` and writes every first observation.
    pub fn reset(&mut self, seeds: &[u64], observations: &mut [f32]) {
        let (n, size) = (self.num_envs, self.observation_size);
        assert_eq!(seeds.len(), n, "one seed per env");
        assert_eq!(
            observations.len(),
            n * size,
            "observations: num_envs x size"
        );
        let rules = &self.rules;
        match &mut self.games {
            Games::Blocks(groups) => {
                let mut scratch = rules.placeholder_state();
                let group_rows = observations.chunks_mut(WIDTH * size);
                for ((lanes, seeds), rows) in
                    groups.iter_mut().zip(seeds.chunks(WIDTH)).zip(group_rows)
                {
                    for (lane, &seed) in seeds.iter().enumerate() {
                        lanes.streams[lane] = Stream::start(seed);
                        lanes.reset_lane(rules, &mut scratch, lane, seed);
                    }
                    lanes.block.observe_rows(rules, rows, size, seeds.len());
                }
            }
            Games::Robots(slots) => {
                let rows = observations.chunks_exact_mut(size);
                for ((slot, &seed), row) in slots.iter_mut().zip(seeds).zip(rows) {
                    slot.stream = Stream::start(seed);
                    rules.reset(&mut slot.state, Some(&mut slot.robots), seed);
                    rules.observe(&slot.state, row);
                }
            }
        }
    }

    /// Starts env `i`'s next episode now, from `seed` (outside its seed stream), and writes its
    /// first observation into `row`: a trainer that numbers its own episodes resets an env on the
    /// step that ended it, so the next [`BatchEnv::step`] plays the new episode.
    pub fn reset_env(&mut self, i: usize, seed: u64, row: &mut [f32]) {
        self.put_env(i, seed, None, row);
    }

    /// Env `i` mid-episode: the episode started from `seed`, then `world` installed as its state
    /// (what [`Env::restore_mid_episode`] does for one game); its observation goes into `row`.
    pub fn restore_env(&mut self, i: usize, seed: u64, world: World, row: &mut [f32]) {
        self.put_env(i, seed, Some(world), row);
    }

    fn put_env(&mut self, i: usize, seed: u64, world: Option<World>, row: &mut [f32]) {
        assert!(i < self.num_envs, "env {i} of {}", self.num_envs);
        assert_eq!(row.len(), self.observation_size, "one observation row");
        let rules = &self.rules;
        match &mut self.games {
            Games::Blocks(groups) => {
                let mut scratch = rules.placeholder_state();
                rules.reset(&mut scratch, None, seed);
                if let Some(world) = world {
                    rules.restore_mid_episode(&mut scratch, None, world);
                }
                rules.observe(&scratch, row);
                let lanes = &mut groups[i / WIDTH];
                lanes.block.load(i % WIDTH, &scratch);
                lanes.streams[i % WIDTH].needs_reset = false;
            }
            Games::Robots(slots) => {
                let slot = &mut slots[i];
                let weights = slot.state.weights;
                rules.reset(&mut slot.state, Some(&mut slot.robots), seed);
                if let Some(world) = world {
                    rules.restore_mid_episode(&mut slot.state, Some(&mut slot.robots), world);
                }
                slot.state.weights = weights;
                slot.stream.needs_reset = false;
                rules.observe(&slot.state, row);
            }
        }
    }

    /// The weights every game's reward uses from now on (the reward schedule's current phase).
    pub fn set_weights(&mut self, weights: PhaseWeights) {
        self.weights = weights;
        if let Games::Robots(slots) = &mut self.games {
            for slot in slots {
                slot.state.weights = weights;
            }
        }
    }

    /// Steps every env with its action (ignored by an env that resets on this step) and writes the
    /// results into `out`. Allocation-free on one thread; on several, the pool's job for each
    /// chunk past the first is one small record (rayon's `spawn`), once per call.
    pub fn step(&mut self, actions: &[Action], out: BatchOutput<'_>) {
        let (n, size) = (self.num_envs, self.observation_size);
        assert_eq!(actions.len(), n, "one action per env");
        out.check(n, size);
        let job = Job {
            rules: &self.rules,
            strategy: self.strategy,
            weights: &self.weights,
            size,
            extension: self.extension,
        };
        let Some(pool) = &self.pool else {
            match &mut self.games {
                Games::Blocks(groups) => job.step_lanes(groups, actions, out),
                Games::Robots(slots) => job.step_robots(slots, actions, out),
            }
            return;
        };
        // Contiguous chunks of whole units (lane groups, or robot games), one per thread: the
        // calling thread steps the first while the pool's threads step the others, so a round
        // waits for no wake-up of its own.
        let unit = self.games.unit();
        let units_per_thread = n.div_ceil(unit).div_ceil(self.threads);
        let envs = units_per_thread * unit;
        let chunks = out
            .observations
            .chunks_mut(envs * size)
            .zip(out.rewards.chunks_mut(envs))
            .zip(out.terminated.chunks_mut(envs))
            .zip(out.truncated.chunks_mut(envs))
            .zip(out.outcomes.chunks_mut(envs))
            .zip(actions.chunks(envs))
            .map(
                |(((((observations, rewards), terminated), truncated), outcomes), actions)| {
                    let out = BatchOutput {
                        observations,
                        rewards,
                        terminated,
                        truncated,
                        outcomes,
                    };
                    (actions, out)
                },
            );
        let job = &job;
        match &mut self.games {
            Games::Blocks(groups) => {
                share_out(pool, groups, units_per_thread, chunks, |g, a, o| {
                    job.step_lanes(g, a, o)
                })
            }
            Games::Robots(slots) => share_out(pool, slots, envs, chunks, |g, a, o| {
                job.step_robots(g, a, o)
            }),
        }
    }
}

/// Steps `units` in chunks of `per_chunk`, each with its actions and output rows from `outputs`:
/// the calling thread the first chunk, `pool` the others at the same time.
fn share_out<'a, T: Send>(
    pool: &rayon::ThreadPool,
    units: &'a mut [T],
    per_chunk: usize,
    outputs: impl Iterator<Item = (&'a [Action], BatchOutput<'a>)>,
    step: impl Fn(&mut [T], &[Action], BatchOutput<'_>) + Sync,
) {
    let mut work = units.chunks_mut(per_chunk).zip(outputs);
    let first = work.next();
    let step = &step;
    pool.in_place_scope(|s| {
        for (units, (actions, out)) in work {
            s.spawn(move |_| step(units, actions, out));
        }
        if let Some((units, (actions, out))) = first {
            step(units, actions, out);
        }
    });
}

/// The vector extension the batched core's lane arithmetic runs on. The block step is compiled
/// once for each, and a batch takes the widest this CPU has: the same operations in the same order,
/// so the same results, in fewer instructions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VectorExtension {
    /// The target's baseline (SSE2 on x86-64).
    Portable,
    /// x86-64 AVX2.
    Avx2,
    /// x86-64 AVX-512 (foundation).
    Avx512,
}

/// [`BatchEnv::set_vector_extension`] with an extension this CPU lacks.
#[derive(Debug, thiserror::Error)]
#[error("this CPU has no {}", .0.name())]
pub struct UnavailableExtension(pub VectorExtension);

impl VectorExtension {
    /// The widest extension this CPU has.
    pub fn best() -> VectorExtension {
        [VectorExtension::Avx512, VectorExtension::Avx2]
            .into_iter()
            .find(|e| e.is_available())
            .unwrap_or(VectorExtension::Portable)
    }

    /// Whether this CPU has the extension.
    pub fn is_available(self) -> bool {
        match self {
            VectorExtension::Portable => true,
            #[cfg(target_arch = "x86_64")]
            VectorExtension::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            VectorExtension::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            VectorExtension::Portable => "portable",
            VectorExtension::Avx2 => "avx2",
            VectorExtension::Avx512 => "avx512",
        }
    }
}

/// What every chunk of a batched step shares.
#[derive(Clone, Copy)]
struct Job<'a> {
    rules: &'a Rules<PointMass>,
    strategy: Builtin,
    weights: &'a PhaseWeights,
    size: usize,
    extension: VectorExtension,
}

impl Job<'_> {
    /// Steps a contiguous run of lane groups; `actions` and `out` cover their real envs.
    fn step_lanes(&self, groups: &mut [LaneGroup], actions: &[Action], out: BatchOutput<'_>) {
        match self.extension {
            // SAFETY: a batch only takes an extension this CPU has (`is_available`).
            #[cfg(target_arch = "x86_64")]
            VectorExtension::Avx512 => unsafe { self.step_lanes_avx512(groups, actions, out) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            VectorExtension::Avx2 => unsafe { self.step_lanes_avx2(groups, actions, out) },
            _ => self.step_lanes_portable(groups, actions, out),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn step_lanes_avx512(
        &self,
        groups: &mut [LaneGroup],
        actions: &[Action],
        out: BatchOutput<'_>,
    ) {
        self.step_lanes_portable(groups, actions, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn step_lanes_avx2(&self, groups: &mut [LaneGroup], actions: &[Action], out: BatchOutput<'_>) {
        self.step_lanes_portable(groups, actions, out)
    }

    #[inline(always)]
    fn step_lanes_portable(
        &self,
        groups: &mut [LaneGroup],
        actions: &[Action],
        mut out: BatchOutput<'_>,
    ) {
        let mut scratch = self.rules.placeholder_state();
        let mut workspace = Workspace::new();
        for (g, lanes) in groups.iter_mut().enumerate() {
            let first = g * WIDTH;
            let real = actions.len().saturating_sub(first).min(WIDTH);
            let mut group_actions = [Action::Idle; WIDTH];
            group_actions[..real].copy_from_slice(&actions[first..first + real]);
            let Stepped { rewards, outcomes } = lanes.block.step(
                self.rules,
                self.strategy,
                self.weights,
                &group_actions,
                &mut workspace,
            );
            for (lane, outcome) in outcomes.into_iter().enumerate() {
                let i = first + lane;
                let stream = &mut lanes.streams[lane];
                if stream.needs_reset {
                    let seed = stream.next_episode();
                    lanes.reset_lane(self.rules, &mut scratch, lane, seed);
                    if lane < real {
                        out.put_reset(i);
                    }
                } else {
                    stream.needs_reset = outcome.is_some();
                    if lane < real {
                        out.put_step(i, rewards.0[lane], outcome);
                    }
                }
            }
            let rows = &mut out.observations[first * self.size..(first + real) * self.size];
            lanes.block.observe_rows(self.rules, rows, self.size, real);
        }
    }

    /// Steps a contiguous run of robot envs, one by one.
    fn step_robots(&self, slots: &mut [Slot], actions: &[Action], mut out: BatchOutput<'_>) {
        let mut strategy = self.strategy;
        for (i, (slot, &action)) in slots.iter_mut().zip(actions).enumerate() {
            if slot.stream.needs_reset {
                let seed = slot.stream.next_episode();
                self.rules
                    .reset(&mut slot.state, Some(&mut slot.robots), seed);
                out.put_reset(i);
            } else {
                let r = self.rules.step(
                    &mut slot.state,
                    &mut strategy,
                    Some(&mut slot.robots),
                    action,
                    None,
                );
                slot.stream.needs_reset = r.terminated;
                out.put_step(i, r.reward.total, r.outcome);
            }
            let row = &mut out.observations[i * self.size..(i + 1) * self.size];
            self.rules.observe(&slot.state, row);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Env;

    struct Buffers {
        obs: Vec<f32>,
        rew: Vec<f64>,
        term: Vec<bool>,
        trunc: Vec<bool>,
        outcome: Vec<u8>,
    }

    impl Buffers {
        fn new(n: usize, size: usize) -> Self {
            Buffers {
                obs: vec![0.0; n * size],
                rew: vec![0.0; n],
                term: vec![false; n],
                trunc: vec![false; n],
                outcome: vec![0; n],
            }
        }
        fn out(&mut self) -> BatchOutput<'_> {
            BatchOutput {
                observations: &mut self.obs,
                rewards: &mut self.rew,
                terminated: &mut self.term,
                truncated: &mut self.trunc,
                outcomes: &mut self.outcome,
            }
        }
    }

    fn action(t: usize, i: usize) -> Action {
        Action::from_index((t * 7 + i * 3 + t / 11) % 5)
    }

    /// Env i of the batch equals a lone Env fed the stream's seeds, across autoresets.
    #[test]
    fn each_env_is_a_lone_env_on_its_seed_stream() {
        let s = Scenario::load("slow-3").unwrap();
        let n = 5;
        let mut batch = BatchEnv::new(&s, n, 1);
        let size = batch.observation_size();
        let mut b = Buffers::new(n, size);
        let seeds: Vec<u64> = (0..n as u64).map(|i| 40 + i).collect();
        batch.reset(&seeds, &mut b.obs);
        let mut lone: Vec<Env> = (0..n).map(|_| Env::new(&s)).collect();
        let mut episodes = vec![0u64; n];
        let mut pending_reset = vec![false; n];
        for (i, e) in lone.iter_mut().enumerate() {
            e.reset(seeds[i]);
        }
        let mut expect = vec![0.0f32; size];
        let mut ends = 0;
        for t in 0..1500 {
            let actions: Vec<Action> = (0..n).map(|i| action(t, i)).collect();
            batch.step(&actions, b.out());
            for i in 0..n {
                if pending_reset[i] {
                    episodes[i] += 1;
                    lone[i].reset(stream_episode_seed(seeds[i], episodes[i]));
                    pending_reset[i] = false;
                    assert_eq!(b.rew[i], 0.0);
                    assert!(!b.term[i]);
                } else {
                    let r = lone[i].step(actions[i]);
                    assert_eq!(b.rew[i], r.reward.total, "env {i} step {t}");
                    assert_eq!(b.term[i], r.terminated);
                    assert_eq!(b.outcome[i], outcome_code(r.outcome));
                    pending_reset[i] = r.terminated;
                    ends += usize::from(r.terminated);
                }
                lone[i].observe(&mut expect);
                assert_eq!(
                    &b.obs[i * size..(i + 1) * size],
                    &expect[..],
                    "env {i} step {t}"
                );
                assert!(!b.trunc[i]);
            }
        }
        assert!(
            ends >= 2 * n,
            "several autoresets were exercised, got {ends}"
        );
    }

    /// Point-mass scenarios covering every branch of the lane step: both regimes and layouts,
    /// each strategy, one, three and eight pursuers, both shapings, the time and start-margin
    /// observations, body-frame drives and the bias an escape keeps.
    fn variants() -> Vec<(String, Scenario)> {
        let swap = |text: &str, from: &str, to: &str| {
            assert!(text.contains(from), "{from} is in the scenario");
            text.replace(from, to)
        };
        let mut out = Vec::new();
        for name in [
            "paper-slow",
            "paper-fast",
            "slow-3",
            "slow-4",
            "fast-3",
            "fast-4",
        ] {
            let (_, text) = crate::scenario::BUILTIN
                .iter()
                .find(|(n, _)| *n == name)
                .unwrap();
            for strategy in ["pure", "intercept", "encircle", "voronoi"] {
                let text = swap(
                    text,
                    "strategy = \"voronoi\"",
                    &format!("strategy = \"{strategy}\""),
                );
                for n in [1, 3, 8] {
                    let s = Scenario::from_toml(&text, name).unwrap();
                    out.push((
                        format!("{name} {strategy} n={n}"),
                        s.with_pursuers(n).unwrap(),
                    ));
                }
            }
            let changes = [
                ("shaping = \"difference\"", "shaping = \"potential-based\""),
                (
                    "time_aware = false",
                    "time_aware = true\nstart_margin = true",
                ),
                ("action_frame = \"world\"", "action_frame = \"body\""),
                (
                    "shaping = \"difference\"",
                    "shaping = \"difference\"\nescape_keeps_bias = true",
                ),
            ];
            for (from, to) in changes {
                let s = Scenario::from_toml(&swap(text, from, to), name).unwrap();
                out.push((format!("{name} {to}"), s));
            }
        }
        out
    }

    /// Every env of a batch, stepped with every vector extension this CPU has, equals a lone Env on its seed stream bit for bit: observations, rewards, outcomes.
    #[test]
    fn lanes_are_lone_envs_bit_for_bit_in_every_variant() {
        let n = WIDTH + 3; // a padded last lane group
        let extensions: Vec<VectorExtension> = [
            VectorExtension::Avx512,
            VectorExtension::Avx2,
            VectorExtension::Portable,
        ]
        .into_iter()
        .filter(|e| e.is_available())
        .collect();
        let mut episodes_ended = 0;
        for (label, s) in variants() {
            let size = Env::new(&s).observation_size();
            let seeds: Vec<u64> = (0..n as u64).map(|i| 1000 + 17 * i).collect();
            // The lone envs' trace.
            let mut lone: Vec<Env> = seeds
                .iter()
                .map(|&seed| {
                    let mut e = Env::new(&s);
                    e.reset(seed);
                    e
                })
                .collect();
            let mut streams: Vec<(u64, bool)> = vec![(0, false); n];
            let mut expect = Vec::new();
            let mut row = vec![0.0f32; size];
            for t in 0..450 {
                for i in 0..n {
                    let (episode, pending) = &mut streams[i];
                    if *pending {
                        *episode += 1;
                        lone[i].reset(stream_episode_seed(seeds[i], *episode));
                        *pending = false;
                        expect.push((0.0f64.to_bits(), 0u8));
                    } else {
                        let r = lone[i].step(action(t, i));
                        *pending = r.terminated;
                        episodes_ended += usize::from(r.terminated);
                        expect.push((r.reward.total.to_bits(), outcome_code(r.outcome)));
                    }
                    lone[i].observe(&mut row);
                    expect.extend(row.iter().map(|v| (v.to_bits() as u64, 9)));
                }
            }
            for &extension in &extensions {
                let mut batch = BatchEnv::new(&s, n, 1);
                batch.set_vector_extension(extension).unwrap();
                let mut b = Buffers::new(n, size);
                batch.reset(&seeds, &mut b.obs);
                let mut got = Vec::with_capacity(expect.len());
                for t in 0..450 {
                    let actions: Vec<Action> = (0..n).map(|i| action(t, i)).collect();
                    batch.step(&actions, b.out());
                    for i in 0..n {
                        got.push((b.rew[i].to_bits(), b.outcome[i]));
                        let obs = &b.obs[i * size..(i + 1) * size];
                        got.extend(obs.iter().map(|v| (v.to_bits() as u64, 9)));
                    }
                }
                if let Some(k) = (0..expect.len()).find(|&k| got[k] != expect[k]) {
                    panic!("{label}, {extension:?}: entry {k} differs");
                }
            }
        }
        assert!(
            episodes_ended > 1000,
            "autoresets exercised: {episodes_ended}"
        );
    }

    #[test]
    fn only_an_available_extension_is_taken() {
        let s = Scenario::load("slow-3").unwrap();
        let mut batch = BatchEnv::new(&s, 3, 1);
        assert_eq!(batch.vector_extension(), VectorExtension::best());
        assert!(VectorExtension::best().is_available());
        for e in [
            VectorExtension::Portable,
            VectorExtension::Avx2,
            VectorExtension::Avx512,
        ] {
            match batch.set_vector_extension(e) {
                Ok(()) => assert!(e.is_available() && batch.vector_extension() == e),
                Err(err) => {
                    assert!(!e.is_available());
                    assert_eq!(err.to_string(), format!("this CPU has no {}", e.name()));
                }
            }
        }
        assert_eq!(
            UnavailableExtension(VectorExtension::Avx2).to_string(),
            "this CPU has no avx2"
        );
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let s = Scenario::load("fast-4").unwrap();
        let one = threaded_trace(&s, 37, 1, 600);
        assert_eq!(one, threaded_trace(&s, 37, 2, 600));
        assert_eq!(one, threaded_trace(&s, 37, 3, 600));
    }

    /// Robot games are shared out one by one: every requested thread up to one per game.
    #[test]
    fn robot_batches_use_a_thread_per_game_and_do_not_depend_on_it() {
        let s = Scenario::load("robot-fast-3").unwrap();
        let one = threaded_trace(&s, 5, 1, 150);
        assert_eq!(one, threaded_trace(&s, 5, 2, 150));
        assert_eq!(one, threaded_trace(&s, 5, 5, 150));
        assert_eq!(
            BatchEnv::new(&Scenario::load("slow-3").unwrap(), 9, 4).threads(),
            2
        );
    }

    /// Observations, rewards and outcomes of `n` envs of `s` on `threads` threads over `steps`
    /// steps, as bits; checks the batch took every thread it could (one per unit of work).
    fn threaded_trace(s: &Scenario, n: usize, threads: usize, steps: usize) -> Vec<u64> {
        let mut batch = BatchEnv::new(s, n, threads);
        let unit = batch.games.unit();
        assert_eq!(batch.threads(), threads.min(n.div_ceil(unit)));
        let mut b = Buffers::new(n, batch.observation_size());
        let seeds: Vec<u64> = (0..n as u64).collect();
        batch.reset(&seeds, &mut b.obs);
        let mut trace = Vec::new();
        for t in 0..steps {
            let actions: Vec<Action> = (0..n).map(|i| action(t, i)).collect();
            batch.step(&actions, b.out());
            trace.extend(b.obs.iter().map(|v| v.to_bits() as u64));
            trace.extend(b.rew.iter().map(|v| v.to_bits()));
            trace.extend(b.outcome.iter().map(|&v| v as u64));
        }
        trace
    }

    #[test]
    fn the_step_after_an_end_resets_and_ignores_the_action() {
        let s = Scenario::load("slow-3").unwrap();
        let mut batch = BatchEnv::new(&s, 1, 1);
        let size = batch.observation_size();
        let mut b = Buffers::new(1, size);
        batch.reset(&[3], &mut b.obs);
        let mut t = 0;
        while !b.term[0] {
            batch.step(&[Action::Idle], b.out());
            t += 1;
            assert!(t <= 400, "an episode ends by the horizon");
        }
        assert_ne!(b.outcome[0], 0);
        batch.step(&[Action::Right], b.out());
        let mut fresh = Env::new(&s);
        fresh.reset(stream_episode_seed(3, 1));
        let mut expect = vec![0.0f32; size];
        fresh.observe(&mut expect);
        assert_eq!(
            b.obs, expect,
            "the first observation of episode 1, the action ignored"
        );
        assert_eq!((b.rew[0], b.term[0], b.outcome[0]), (0.0, false, 0));
        assert_eq!(batch.world(0).step, 0);
    }
}
