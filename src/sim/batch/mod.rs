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

mod kernels;
mod simd;
mod threads;

pub use simd::{UnavailableExtension, VectorExtension};

use super::block::Block;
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
        threads::step_shared(pool, self.threads, &mut self.games, &job, actions, out);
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

#[cfg(test)]
mod tests;
