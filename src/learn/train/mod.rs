//! The training loop, one env step at a time, so the headless runner and the dashboard drive the
//! same code. It owns everything a run's future depends on: the environments, the learner, the
//! reward schedule, the agent RNG and the counters.
//!
//! # Several environments
//!
//! A learner whose [`Learner::envs`] is K > 1 (the DQN's, the Q-table's or PQN's `envs`) is
//! trained on K environments, one [`BatchEnv`](crate::sim::batch::BatchEnv) (the batched simulator core), handed out
//! round-robin, one env step per [`Trainer::step`]: at a round's start every environment's
//! action comes from one call ([`Learner::act_envs`], one batched forward pass) on the
//! observations they have then, and one batched call steps all K games; the round then gives
//! environment 0, 1, .., K - 1 its transition in turn ([`Learner::learn_env`], whose n-step window
//! or held decision is that environment's). Each game only reads its own action, and the batched
//! games are lone [`Env`](crate::sim::Env)s bit for bit, so this is stepping them in turn. `env_steps` counts every
//! environment's steps, so updates come at the rate per env step that one environment has. What
//! is per episode stays well defined:
//!
//! - Episodes are numbered (the `episode` column of `metrics.csv`) in the order they end, and an
//!   episode's row, its reward-schedule step and the learner's `end_episode` happen at the env
//!   step that ends it. Its `td_loss` and `q_mean` average the updates its own steps triggered.
//!   At the budget, the episodes still in progress are cut off in environment order.
//! - Episode seeds are numbered in the order episodes start: environment i's first episode is
//!   `train_episode_seed(run_seed, i)`, and each later one, started when an episode ends, takes
//!   the next number. So every training episode of a run has a seed of its own, a function of
//!   the run seed and of the (deterministic) order of episode ends.
//! - A reward-phase switch applies to every environment from the next round, episodes in
//!   progress included (the round's batched step has already been played); a row's `phase` is
//!   the phase at the episode's end.
//!
//! With K = 1 all of this is what one environment has always done, step for step.

mod games;
mod round;
pub mod schedule;
pub mod selection;

use games::Games;
pub use round::RoundAhead;

use crate::agents::{ActMode, Learner, Percept, Transition};
use crate::scenario::Phase;
use crate::scenario::Scenario;
use crate::sim::seeds::{agent_seed, train_episode_seed};
use crate::sim::{Action, Outcome, World};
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
    /// The environment this step stepped (0 unless the learner collects from several).
    pub env: usize,
    /// Set when this step ended an episode.
    pub episode_end: Option<EpisodeRecord>,
    /// Set when that episode end switched the reward phase.
    pub phase_switch: Option<PhaseSwitch>,
    /// The world at the episode's end, set with `episode_end`: by the time `step` returns the env
    /// has already been reset for the next episode, so this is the only view of the final state
    /// (a capture, an escape) that a recorder can draw.
    pub final_world: Option<World>,
}

/// One environment's episode in progress: its steps, return, loss sums, and the env's world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvEpisode {
    pub episode_steps: u32,
    pub episode_return: f64,
    pub loss_sum: f64,
    pub q_sum: f64,
    pub updates_in_episode: u64,
    pub world: World,
    /// The seed the episode started from; on restore it gives back the start distances of the
    /// fast-regime rule.
    pub episode_seed: u64,
}

impl EnvEpisode {
    fn start(world: World, episode_seed: u64) -> Self {
        EnvEpisode {
            episode_steps: 0,
            episode_return: 0.0,
            loss_sum: 0.0,
            q_sum: 0.0,
            updates_in_episode: 0,
            world,
            episode_seed,
        }
    }
}

/// The counters and RNG of a run, everything besides the learner that a checkpoint must hold.
///
/// Its serialized form is the one-environment layout of checkpoint format v1 (environment 0's
/// episode only); with several environments a checkpoint writes
/// [`TrainerState::other_envs`] after it and puts it back with [`TrainerState::with_other_envs`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "OneEnvState", into = "OneEnvState")]
pub struct TrainerState {
    pub run_seed: u64,
    pub env_steps: u64,
    /// Episodes finished, over all environments: the next row's `episode`.
    pub episodes: u64,
    pub schedule: RewardSchedule,
    pub rng: ChaCha8Rng,
    /// Each environment's episode in progress, environment 0 first.
    pub in_progress: Vec<EnvEpisode>,
    /// The environment the next step steps.
    pub next_env: usize,
    /// With several environments: the round's actions, chosen for all of them at its start (empty
    /// with one).
    pub round_actions: Vec<Action>,
    /// Episodes started so far: the next one starts from `train_episode_seed(run_seed, this)`.
    pub episodes_started: u64,
}

/// How [`TrainerState`] serializes: the one-environment layout of checkpoint format v1.
#[derive(Serialize, Deserialize)]
struct OneEnvState {
    run_seed: u64,
    env_steps: u64,
    episodes: u64,
    schedule: RewardSchedule,
    rng: ChaCha8Rng,
    /// Laid out as the flat fields it replaced (bincode writes a nested struct's fields in place).
    episode: EnvEpisode,
}

impl From<TrainerState> for OneEnvState {
    fn from(s: TrainerState) -> Self {
        OneEnvState {
            run_seed: s.run_seed,
            env_steps: s.env_steps,
            episodes: s.episodes,
            schedule: s.schedule,
            rng: s.rng,
            episode: s
                .in_progress
                .into_iter()
                .next()
                .expect("at least one environment"),
        }
    }
}

impl From<OneEnvState> for TrainerState {
    fn from(s: OneEnvState) -> Self {
        TrainerState {
            run_seed: s.run_seed,
            env_steps: s.env_steps,
            // With one environment the episode in progress is the one after those finished.
            episodes_started: s.episodes + 1,
            episodes: s.episodes,
            schedule: s.schedule,
            rng: s.rng,
            in_progress: vec![s.episode],
            next_env: 0,
            round_actions: Vec::new(),
        }
    }
}

/// The part of a [`TrainerState`] of several environments that its serialized form leaves out.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct OtherEnvs {
    /// Environments 1.. (environment 0's is in the state's own layout).
    in_progress: Vec<EnvEpisode>,
    next_env: u64,
    round_actions: Vec<u8>,
    episodes_started: u64,
}

impl TrainerState {
    /// Environments this state trains on.
    pub fn envs(&self) -> usize {
        self.in_progress.len()
    }

    /// What a checkpoint writes after the serialized state: `None` for one environment.
    pub fn other_envs(&self) -> Option<OtherEnvs> {
        (self.envs() > 1).then(|| OtherEnvs {
            in_progress: self.in_progress[1..].to_vec(),
            next_env: self.next_env as u64,
            round_actions: self.round_actions.iter().map(|a| a.index() as u8).collect(),
            episodes_started: self.episodes_started,
        })
    }

    /// A deserialized state (environment 0 only) with the other environments put back.
    pub fn with_other_envs(mut self, others: OtherEnvs) -> Result<TrainerState, String> {
        if let Some(&bad) = others
            .round_actions
            .iter()
            .find(|&&a| usize::from(a) >= Action::COUNT)
        {
            return Err(format!("the round in progress has action index {bad}"));
        }
        self.in_progress.extend(others.in_progress);
        self.next_env = usize::try_from(others.next_env).unwrap_or(usize::MAX);
        self.round_actions = others
            .round_actions
            .iter()
            .map(|&a| Action::from_index(a.into()))
            .collect();
        self.episodes_started = others.episodes_started;
        Ok(self)
    }
}

/// A training run in progress.
pub struct Trainer {
    /// The environments, one per episode in progress (`state.in_progress`).
    games: Games,
    pub learner: Box<dyn Learner>,
    pub state: TrainerState,
    /// Every environment's current observation, end to end (environment i's at `i * n..`), as
    /// [`Learner::act_envs`] reads them. With a batch, mid-round, the environments that have had
    /// their turn (before `state.next_env`) hold theirs in the batch's own buffer instead, which
    /// the round's last step swaps in whole: no row is copied per step.
    obs: Vec<f32>,
    next_obs: Vec<f32>,
}

impl Trainer {
    /// A fresh run of `learner` on `scenario` from `run_seed`, on as many environments as the
    /// learner collects from.
    pub fn new(scenario: &Scenario, learner: Box<dyn Learner>, run_seed: u64) -> Self {
        let k = learner.envs();
        let schedule = RewardSchedule::new(&scenario.reward.schedule);
        let in_progress = (0..k)
            .map(|i| {
                let episode_seed = train_episode_seed(run_seed, i as u64);
                // The world is the game's once `around` has started it.
                EnvEpisode::start(
                    World::new(Default::default(), &[Default::default()]),
                    episode_seed,
                )
            })
            .collect();
        let state = TrainerState {
            run_seed,
            env_steps: 0,
            episodes: 0,
            schedule,
            rng: ChaCha8Rng::seed_from_u64(agent_seed(run_seed)),
            in_progress,
            next_env: 0,
            round_actions: if k > 1 {
                vec![Action::Idle; k]
            } else {
                Vec::new()
            },
            episodes_started: k as u64,
        };
        Trainer::around(scenario, learner, state, false)
    }

    /// The trainer around `state`: every environment started from its episode's seed, and put
    /// back at its saved world if `resumed` (and past the first step).
    fn around(
        scenario: &Scenario,
        learner: Box<dyn Learner>,
        mut state: TrainerState,
        resumed: bool,
    ) -> Self {
        let k = state.envs();
        let mut games = Games::new(scenario, k, learner.threads());
        games.set_weights(state.schedule.weights());
        let n = scenario.observation_size();
        let mut obs = vec![0.0; n * k];
        for (i, (episode, row)) in state
            .in_progress
            .iter_mut()
            .zip(obs.chunks_exact_mut(n))
            .enumerate()
        {
            let world = (resumed && episode.world.step > 0).then_some(episode.world);
            games.start(i, episode.episode_seed, world, row);
            if !resumed {
                episode.world = games.world(i);
            }
        }
        Trainer {
            games,
            learner,
            state,
            obs,
            next_obs: vec![0.0; n],
        }
    }

    /// Whether a saved `state` (from a checkpoint) can resume on `scenario` with a learner that
    /// collects from `envs` environments: it holds that many episodes in progress, each world
    /// with the scenario's pursuers, finite positions and velocities, within the horizon.
    pub fn check_state(
        scenario: &Scenario,
        state: &TrainerState,
        envs: usize,
    ) -> Result<(), String> {
        if state.envs() != envs {
            return Err(format!(
                "the checkpoint holds the episodes of {} environments, the settings collect from {envs} (the learner's envs)",
                state.envs()
            ));
        }
        if state.next_env >= envs || (envs > 1 && state.round_actions.len() != envs) {
            return Err("the round of environments in progress does not fit the settings".into());
        }
        for episode in &state.in_progress {
            let w = &episode.world;
            if w.pursuer_count() != scenario.pursuers {
                return Err(format!(
                    "the episode in progress has {} pursuers, the scenario {}",
                    w.pursuer_count(),
                    scenario.pursuers
                ));
            }
            let finite = std::iter::once(&w.evader).chain(w.pursuers()).all(|a| {
                a.pos.x.is_finite()
                    && a.pos.y.is_finite()
                    && a.vel.x.is_finite()
                    && a.vel.y.is_finite()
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
        }
        Ok(())
    }

    /// Resumes from a saved state (checked with [`Trainer::check_state`]): each env is reset from
    /// its episode's seed, which restores the fast-regime start distances, and the saved
    /// mid-episode world is put back. An episode's closest approach restarts from that world;
    /// training never reads it. A state saved mid-round resumes with the round's batched step
    /// as it was played ([`Trainer::round_ahead`]); without it (a checkpoint of format 2, whose
    /// environments were stepped one at a time) the rest of the round is stepped now, with the
    /// weights of now, as it would have been then.
    pub fn resume(
        scenario: &Scenario,
        learner: Box<dyn Learner>,
        state: TrainerState,
        round: Option<RoundAhead>,
    ) -> Self {
        assert_eq!(
            state.envs(),
            learner.envs(),
            "a state of another number of environments (see Trainer::check_state)"
        );
        let mut trainer = Trainer::around(scenario, learner, state, true);
        trainer.resume_round(round);
        trainer
    }

    /// Environment `i`'s world as it is now.
    pub fn world(&self, i: usize) -> World {
        self.games.world(i)
    }

    /// Environments this trainer steps.
    pub fn env_count(&self) -> usize {
        self.state.envs()
    }

    pub fn scenario(&self) -> &Scenario {
        self.games.scenario()
    }

    /// One env step of the next environment in turn: act (exploring), step, learn, and on an
    /// episode end advance the schedule and start that environment's next episode.
    pub fn step(&mut self) -> StepEvent {
        let k = self.state.envs();
        let i = self.state.next_env;
        let n = self.next_obs.len();
        let (action, reward, outcome) = match &mut self.games {
            Games::One(env) => {
                let action = self.learner.act(
                    &Percept {
                        observation: &self.obs,
                        world: env.world(),
                    },
                    ActMode::Explore,
                    &mut self.state.rng,
                );
                let result = env.step(action);
                env.observe(&mut self.next_obs);
                (action, result.reward.total, result.outcome)
            }
            Games::Batch { .. } => {
                if i == 0 {
                    // The round's actions, all from the observations the environments have
                    // now, and the whole round stepped at once: each game only reads its own
                    // action, so stepping them together is stepping them in turn.
                    self.learner.act_envs(
                        &self.obs,
                        &mut self.state.round_actions,
                        &mut self.state.rng,
                    );
                    self.games.step_round(&self.state.round_actions);
                }
                let (reward, outcome) = self.games.round_result(i);
                (self.state.round_actions[i], reward, outcome)
            }
        };
        let obs = &mut self.obs[i * n..(i + 1) * n];
        // The batched step's row is the next observation itself.
        let next_obs = match &self.games {
            Games::One(_) => &self.next_obs[..],
            Games::Batch { observations, .. } => &observations[i * n..(i + 1) * n],
        };
        let report = self.learner.learn_env(
            i,
            &Transition {
                observation: obs,
                action,
                reward,
                next_observation: next_obs,
                terminated: outcome.is_some(),
                // The game never cuts an episode off; the budget's cut is `Trainer::truncate`.
                truncated: false,
            },
            &mut self.state.rng,
        );
        if let Games::One(_) = self.games {
            obs.copy_from_slice(next_obs); // obs = next_obs
        }
        let s = &mut self.state;
        s.env_steps += 1;
        let episode = &mut s.in_progress[i];
        episode.episode_steps += 1;
        episode.episode_return += reward;
        if let Some(loss) = report.td_loss {
            episode.loss_sum += loss;
            episode.q_sum += report.q_mean.unwrap_or(0.0);
            episode.updates_in_episode += 1;
        }
        let mut event = StepEvent {
            env: i,
            episode_end: None,
            phase_switch: None,
            final_world: None,
        };
        if let Some(outcome) = outcome {
            self.learner.end_episode();
            event.final_world = Some(self.games.world(i));
            let record = self.finish_episode(i, outcome.into());
            event.phase_switch = self
                .state
                .schedule
                .on_episode_end(outcome != Outcome::Captured);
            self.games.set_weights(self.state.schedule.weights());
            event.episode_end = Some(record);
            self.start_episode(i);
        }
        self.games
            .world_into(i, &mut self.state.in_progress[i].world);
        // (i + 1) % k without a division per step.
        self.state.next_env = if i + 1 == k {
            // Every row of the batch's buffer is now its env's observation: the next round's.
            self.games.swap_observations(&mut self.obs);
            0
        } else {
            i + 1
        };
        event
    }

    /// Closes the episodes in progress as cut off by the step budget (`truncated`), those with
    /// steps, in environment order; called once, at the budget.
    pub fn truncate(&mut self) -> Vec<EpisodeRecord> {
        let mut records = Vec::new();
        for i in 0..self.state.envs() {
            if self.state.in_progress[i].episode_steps > 0 {
                records.push(self.finish_episode(i, EpisodeEnd::Truncated));
            }
        }
        records
    }

    fn finish_episode(&mut self, env: usize, outcome: EpisodeEnd) -> EpisodeRecord {
        let s = &mut self.state;
        let e = &s.in_progress[env];
        let updates = e.updates_in_episode;
        let record = EpisodeRecord {
            episode: s.episodes,
            env_steps: s.env_steps,
            episode_return: e.episode_return,
            length: e.episode_steps,
            outcome,
            epsilon: self.learner.epsilon(),
            td_loss: (updates > 0).then(|| e.loss_sum / updates as f64),
            q_mean: (updates > 0).then(|| e.q_sum / updates as f64),
            phase: s.schedule.phase(),
            wall_s: 0.0,
        };
        s.episodes += 1;
        record
    }

    fn start_episode(&mut self, env: usize) {
        let s = &mut self.state;
        let episode_seed = train_episode_seed(s.run_seed, s.episodes_started);
        s.episodes_started += 1;
        let n = self.next_obs.len();
        match self.games {
            Games::One(_) => self
                .games
                .start(env, episode_seed, None, &mut self.obs[..n]),
            Games::Batch { .. } => self.games.restart_in_round(env, episode_seed),
        }
        s.in_progress[env] = EnvEpisode::start(self.games.world(env), episode_seed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::presets::{LearnerConfig, LearnerKind};
    use crate::learn::registry::build_learner;

    fn trained(envs: usize, steps: u64) -> Trainer {
        let scenario = Scenario::load("slow-3").unwrap();
        let mut config = LearnerConfig::default();
        config.dqn.learning_starts = 100;
        config.dqn.envs = envs;
        let learner = build_learner(LearnerKind::Dqn, &config, &scenario, 1).unwrap();
        let mut trainer = Trainer::new(&scenario, learner, 1);
        for _ in 0..steps {
            trainer.step();
        }
        trainer
    }

    /// The state of one environment serializes in checkpoint format v1's layout: the
    /// counters, schedule and RNG, then the episode in progress as flat fields.
    #[test]
    fn one_env_state_keeps_the_checkpoint_layout() {
        #[derive(Serialize)]
        struct Flat<'a> {
            run_seed: u64,
            env_steps: u64,
            episodes: u64,
            schedule: &'a RewardSchedule,
            rng: &'a ChaCha8Rng,
            episode_steps: u32,
            episode_return: f64,
            loss_sum: f64,
            q_sum: f64,
            updates_in_episode: u64,
            world: World,
            episode_seed: u64,
        }
        let trainer = trained(1, 1234);
        let s = &trainer.state;
        let e = &s.in_progress[0];
        assert!(s.episodes > 0 && e.episode_steps > 0 && e.updates_in_episode > 0);
        let flat = Flat {
            run_seed: s.run_seed,
            env_steps: s.env_steps,
            episodes: s.episodes,
            schedule: &s.schedule,
            rng: &s.rng,
            episode_steps: e.episode_steps,
            episode_return: e.episode_return,
            loss_sum: e.loss_sum,
            q_sum: e.q_sum,
            updates_in_episode: e.updates_in_episode,
            world: e.world,
            episode_seed: e.episode_seed,
        };
        let bytes = bincode::serialize(s).unwrap();
        assert_eq!(bytes, bincode::serialize(&flat).unwrap());
        let back: TrainerState = bincode::deserialize(&bytes).unwrap();
        assert_eq!(&back, s);
        assert!(s.other_envs().is_none());
    }

    /// Several environments: the serialized state holds environment 0, and the rest put back
    /// gives the whole state, mid-round; a bad action index is refused.
    #[test]
    fn other_envs_complete_the_serialized_state() {
        let trainer = trained(3, 1001);
        let s = &trainer.state;
        assert_eq!((s.envs(), s.next_env), (3, 2));
        let back: TrainerState = bincode::deserialize(&bincode::serialize(s).unwrap()).unwrap();
        assert_eq!(back.envs(), 1);
        let others = s.other_envs().unwrap();
        let mut broken = others.clone();
        broken.round_actions[1] = Action::COUNT as u8;
        assert!(back.clone().with_other_envs(broken).is_err());
        assert_eq!(&back.with_other_envs(others).unwrap(), s);
    }
}
