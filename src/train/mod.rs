//! The training loop, one env step at a time, so the headless runner and the dashboard drive the
//! same code. It owns everything a run's future depends on: the environment, the learner, the
//! reward schedule, the agent RNG and the counters.

pub mod schedule;
pub mod selection;

use crate::agent::{ActMode, Learner, Percept, Transition};
use crate::scenario::Phase;
use crate::scenario::Scenario;
use crate::seeds::{agent_seed, train_episode_seed};
use crate::sim::{Env, Outcome};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use schedule::{PhaseSwitch, RewardSchedule};
use serde::{Deserialize, Serialize};

/// How a training episode ended: the game's three ends, or cut off by the step budget.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EpisodeEnd {
    /// A pursuer came within the capture radius.
    Captured,
    /// The regime's success.
    Escaped,
    /// Fast regime: the horizon came first.
    Timeout,
    /// The run's step budget ended the episode; it counts in no rate.
    Truncated,
}

impl EpisodeEnd {
    pub fn as_str(self) -> &'static str {
        match self {
            EpisodeEnd::Captured => "captured",
            EpisodeEnd::Escaped => "escaped",
            EpisodeEnd::Timeout => "timeout",
            EpisodeEnd::Truncated => "truncated",
        }
    }

    /// The regime's success (`escaped`).
    pub fn is_success(self) -> bool {
        self == EpisodeEnd::Escaped
    }

    /// The episode ended inside the task (not cut off by the budget), so it counts in rates.
    pub fn is_complete(self) -> bool {
        self != EpisodeEnd::Truncated
    }

    /// The game's outcome, for an episode the game ended.
    pub fn outcome(self) -> Option<Outcome> {
        match self {
            EpisodeEnd::Captured => Some(Outcome::Captured),
            EpisodeEnd::Escaped => Some(Outcome::Escaped),
            EpisodeEnd::Timeout => Some(Outcome::Timeout),
            EpisodeEnd::Truncated => None,
        }
    }
}

impl From<Outcome> for EpisodeEnd {
    fn from(o: Outcome) -> Self {
        match o {
            Outcome::Captured => EpisodeEnd::Captured,
            Outcome::Escaped => EpisodeEnd::Escaped,
            Outcome::Timeout => EpisodeEnd::Timeout,
        }
    }
}

/// One finished training episode: a row of a run's `metrics.csv` (the field order is the
/// column order) and what the dashboard plots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// 0-based episode index.
    pub episode: u64,
    /// Env steps so far, this episode included.
    pub env_steps: u64,
    #[serde(rename = "return")]
    pub episode_return: f64,
    /// Steps in this episode.
    pub length: u32,
    pub outcome: EpisodeEnd,
    pub epsilon: f64,
    /// Mean TD loss over the episode's updates (empty if none).
    pub td_loss: Option<f64>,
    /// Mean Q of the episode's updates (empty if none).
    pub q_mean: Option<f64>,
    /// Reward phase the episode was played in.
    pub phase: Phase,
    /// Seconds of training so far (summed over resumed sessions), to the millisecond; the run
    /// folder stamps it (the trainer leaves 0). The one column that differs between two runs of
    /// the same command.
    pub wall_s: f64,
}

impl EpisodeRecord {
    /// The episode reached the regime's success.
    pub fn is_success(&self) -> bool {
        self.outcome.is_success()
    }

    /// The episode ended inside the task, so it counts in rates.
    pub fn is_complete(&self) -> bool {
        self.outcome.is_complete()
    }
}

/// What one call to [`Trainer::step`] produced.
#[derive(Debug, Clone, PartialEq)]
pub struct StepEvent {
    /// Set when this step ended an episode.
    pub episode_end: Option<EpisodeRecord>,
    /// Set when that episode end switched the reward phase.
    pub phase_switch: Option<PhaseSwitch>,
    /// The world at the episode's end, set with `episode_end`: by the time `step` returns the env
    /// has already been reset for the next episode, so this is the only view of the final state
    /// (a capture, an escape) that a recorder can draw.
    pub final_world: Option<crate::sim::World>,
}

/// The counters and RNG of a run, everything besides the learner that a checkpoint must hold.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrainerState {
    pub run_seed: u64,
    pub env_steps: u64,
    pub episodes: u64,
    pub schedule: RewardSchedule,
    pub rng: ChaCha8Rng,
    /// Episode in progress: its steps, return, loss sums, and the env's world.
    pub episode_steps: u32,
    pub episode_return: f64,
    pub loss_sum: f64,
    pub q_sum: f64,
    pub updates_in_episode: u64,
    pub world: crate::sim::World,
    /// The seed the episode in progress started from; on restore it gives back the start
    /// distances of the fast-regime rule.
    pub episode_seed: u64,
}

/// A training run in progress.
pub struct Trainer {
    pub env: Env,
    pub learner: Box<dyn Learner>,
    pub state: TrainerState,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
}

impl Trainer {
    /// A fresh run of `learner` on `scenario` from `run_seed`.
    pub fn new(scenario: &Scenario, learner: Box<dyn Learner>, run_seed: u64) -> Self {
        let mut env = Env::new(scenario);
        let schedule = RewardSchedule::new(&scenario.reward.schedule);
        env.set_weights(schedule.weights());
        let episode_seed = train_episode_seed(run_seed, 0);
        env.reset(episode_seed);
        let n = env.observation_size();
        let state = TrainerState {
            run_seed,
            env_steps: 0,
            episodes: 0,
            schedule,
            rng: ChaCha8Rng::seed_from_u64(agent_seed(run_seed)),
            episode_steps: 0,
            episode_return: 0.0,
            loss_sum: 0.0,
            q_sum: 0.0,
            updates_in_episode: 0,
            world: *env.world(),
            episode_seed,
        };
        let mut t = Trainer {
            env,
            learner,
            state,
            obs: vec![0.0; n],
            next_obs: vec![0.0; n],
        };
        t.env.observe(&mut t.obs);
        t
    }

    /// Resumes from a saved state: the env is reset from the episode's seed, which restores the
    /// fast-regime start distances, and the saved mid-episode world is put back. The episode's
    /// closest approach restarts from that world; training never reads it.
    /// Whether a saved `state` (from a checkpoint) can resume on `scenario`: its episode's world
    /// has the scenario's pursuers, finite positions and velocities, and is within the horizon.
    pub fn check_state(scenario: &Scenario, state: &TrainerState) -> Result<(), String> {
        let w = &state.world;
        if w.pursuer_count() != scenario.pursuers {
            return Err(format!(
                "the episode in progress has {} pursuers, the scenario {}",
                w.pursuer_count(),
                scenario.pursuers
            ));
        }
        let finite = std::iter::once(&w.evader).chain(w.pursuers()).all(|a| {
            a.pos.x.is_finite() && a.pos.y.is_finite() && a.vel.x.is_finite() && a.vel.y.is_finite()
        });
        if !finite || !w.time.is_finite() {
            return Err(
                "the episode in progress has a non-finite position, velocity or time".into(),
            );
        }
        if w.step > scenario.horizon_steps() {
            return Err(format!(
                "the episode in progress is at step {}, past the horizon of {} steps",
                w.step,
                scenario.horizon_steps()
            ));
        }
        Ok(())
    }

    pub fn resume(scenario: &Scenario, learner: Box<dyn Learner>, state: TrainerState) -> Self {
        let mut env = Env::new(scenario);
        env.set_weights(state.schedule.weights());
        env.reset(state.episode_seed);
        let n = env.observation_size();
        let mut t = Trainer {
            env,
            learner,
            state,
            obs: vec![0.0; n],
            next_obs: vec![0.0; n],
        };
        t.restore_episode_world();
        t.env.observe(&mut t.obs);
        t
    }

    fn restore_episode_world(&mut self) {
        // The fast-regime rule compares with the distances at the episode's start, which `reset`
        // recomputed; the mid-episode state itself is then put back as saved.
        if self.state.world.step > 0 {
            self.env.restore_mid_episode(self.state.world);
        }
    }

    /// One env step: act (exploring), step, learn, and on an episode end advance the schedule and
    /// start the next episode.
    pub fn step(&mut self) -> StepEvent {
        let action = self.learner.act(
            &Percept {
                observation: &self.obs,
                world: self.env.world(),
            },
            ActMode::Explore,
            &mut self.state.rng,
        );
        let result = self.env.step(action);
        self.env.observe(&mut self.next_obs);
        let report = self.learner.learn(
            &Transition {
                observation: &self.obs,
                action,
                reward: result.reward.total,
                next_observation: &self.next_obs,
                terminated: result.terminated,
                // The game never cuts an episode off; the budget's cut is `Trainer::truncate`.
                truncated: false,
            },
            &mut self.state.rng,
        );
        std::mem::swap(&mut self.obs, &mut self.next_obs); // obs = next_obs
        let s = &mut self.state;
        s.env_steps += 1;
        s.episode_steps += 1;
        s.episode_return += result.reward.total;
        if let Some(loss) = report.td_loss {
            s.loss_sum += loss;
            s.q_sum += report.q_mean.unwrap_or(0.0);
            s.updates_in_episode += 1;
        }
        let mut event = StepEvent {
            episode_end: None,
            phase_switch: None,
            final_world: None,
        };
        if let Some(outcome) = result.outcome {
            self.learner.end_episode();
            event.final_world = Some(*self.env.world());
            let record = self.finish_episode(outcome.into());
            event.phase_switch = self
                .state
                .schedule
                .on_episode_end(outcome != Outcome::Captured);
            self.env.set_weights(self.state.schedule.weights());
            event.episode_end = Some(record);
            self.start_episode();
        }
        self.state.world = *self.env.world();
        event
    }

    /// Closes the episode in progress as cut off by the step budget (`truncated`), if it has steps.
    pub fn truncate(&mut self) -> Option<EpisodeRecord> {
        (self.state.episode_steps > 0).then(|| self.finish_episode(EpisodeEnd::Truncated))
    }

    fn finish_episode(&mut self, outcome: EpisodeEnd) -> EpisodeRecord {
        let s = &mut self.state;
        let updates = s.updates_in_episode;
        let record = EpisodeRecord {
            episode: s.episodes,
            env_steps: s.env_steps,
            episode_return: s.episode_return,
            length: s.episode_steps,
            outcome,
            epsilon: self.learner.epsilon(),
            td_loss: (updates > 0).then(|| s.loss_sum / updates as f64),
            q_mean: (updates > 0).then(|| s.q_sum / updates as f64),
            phase: s.schedule.phase(),
            wall_s: 0.0,
        };
        s.episodes += 1;
        record
    }

    fn start_episode(&mut self) {
        let s = &mut self.state;
        s.episode_steps = 0;
        s.episode_return = 0.0;
        s.loss_sum = 0.0;
        s.q_sum = 0.0;
        s.updates_in_episode = 0;
        s.episode_seed = train_episode_seed(s.run_seed, s.episodes);
        self.env.reset(s.episode_seed);
        self.env.observe(&mut self.obs);
    }
}
