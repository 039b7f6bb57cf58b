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

mod compat;
mod games;
mod records;
mod round;
pub mod schedule;
pub mod selection;

use compat::OneEnvState;
pub use compat::OtherEnvs;
use games::Games;
pub use records::{EnvEpisode, EpisodeEnd, EpisodeRecord};
pub use round::RoundAhead;

use crate::agents::{ActMode, Learner, Percept, Transition};
use crate::learn::demonstrations::Demonstrator;
use crate::scenario::Scenario;
use crate::sim::seeds::{agent_seed, train_episode_seed};
use crate::sim::{Action, Outcome, World};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use schedule::{PhaseSwitch, RewardSchedule};
use serde::{Deserialize, Serialize};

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

impl TrainerState {
    /// Environments this state trains on.
    pub fn envs(&self) -> usize {
        self.in_progress.len()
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
    /// The teacher playing the run's first episodes (`[demonstrations]`), if any.
    demonstrator: Option<Demonstrator>,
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
            demonstrator: None,
        }
    }

    /// Has `demonstrator` play the run's first episodes (those before its count of finished
    /// ones) in the learner's place; the learner learns from them as from its own. It needs one
    /// environment: the batched games' actions come from one call of the learner.
    pub fn demonstrated_by(&mut self, demonstrator: Demonstrator) -> Result<(), String> {
        if self.state.envs() > 1 {
            return Err(format!(
                "demonstrations need a learner of one environment, this one collects from {}",
                self.state.envs()
            ));
        }
        self.demonstrator = Some(demonstrator);
        Ok(())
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
                let percept = Percept {
                    observation: &self.obs,
                    world: env.world(),
                };
                let action = match &mut self.demonstrator {
                    Some(d) if d.plays(self.state.episodes) => d.act(&percept, &mut self.state.rng),
                    _ => self
                        .learner
                        .act(&percept, ActMode::Explore, &mut self.state.rng),
                };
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
            // The reward schedule judges the learner's own play: a demonstrated episode neither
            // counts towards the dense phase nor moves its completion rate.
            let demonstrated = self
                .demonstrator
                .as_ref()
                .is_some_and(|d| d.plays(self.state.episodes));
            let record = self.finish_episode(i, outcome.into());
            if !demonstrated {
                event.phase_switch = self
                    .state
                    .schedule
                    .on_episode_end(outcome != Outcome::Captured);
            }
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
