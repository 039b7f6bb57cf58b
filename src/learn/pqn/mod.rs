//! PQN (Gallici et al., "Simplifying Deep Temporal Difference Learning", 2025): Q-learning on N
//! games stepped together, without a target network or a replay buffer.
//!
//! Read top to bottom, one rollout is (each step is a method of [`Pqn`], in this order):
//! 1. **Act** (`act_round`, through [`Learner::act_envs`]): every game that takes a decision now
//!    is one column of a single batched forward pass of the LayerNorm network ([`crate::learn::nn::norm_mlp`]); its
//!    epsilon-greedy action is held `decision_interval` steps (`learn::held`). The same pass gives
//!    max_a Q of the state each of those games is in, the bootstrap of its previous decision.
//! 2. **Collect** (`collect`, through [`Learner::learn_env`]): each game's steps go into its held
//!    decision; a finished decision joins the game's segment of the [`rollout::Rollout`].
//! 3. **Targets** (`end_rollout`), after T env steps of every game: a last forward pass seeds the
//!    games whose last decision waits for its bootstrap, and the Q(lambda) returns ([`returns`])
//!    are computed backwards with the network as it played the rollout.
//! 4. **Update** (`update`): E epochs of M shuffled minibatches over the rollout's decisions,
//!    loss `0.5 (Q(s, a) - G)^2` averaged over the minibatch, global-norm clip, Adam with a
//!    linearly decaying step size.
//!
//! Steps 3 and 4 run at the start of the act after the rollout's last collect, where every
//! game's state is seen; the traps of the order are flagged where they happen (`TRAP:`). The
//! checkpoint and its restore are in `checkpoint`.
//!
//! The trainer steps the N games as one [`crate::sim::batch::BatchEnv`] (`learn::train`), so the
//! simulator's batched core is what a rollout costs besides the network.

pub mod config;
pub mod greedy;
pub mod returns;
pub mod rollout;

mod checkpoint;
#[cfg(test)]
mod tests;

pub use config::{PqnConfig, PqnConfigError, PqnSettings};
pub use greedy::GreedyPqn;

use crate::agents::policy::{LearnerKind, PolicyFile, Provenance, ScenarioFacts};
use crate::agents::{
    ActMode, Agent, LearnReport, Learner, LearnerStats, Percept, RestoreError, Transition,
};
use crate::learn::held::{discount_after, GreedyHold, HeldDecision, HeldStep};
use crate::learn::nn::adam::{Adam, AdamConfig};
use crate::learn::nn::norm_mlp::{NormGradients, NormMlp, NormMlpParams, NormWorkspace};
use crate::sim::Action;
use faer::Mat;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use returns::End;
use rollout::Rollout;

/// The learner's name in reports and policy files.
pub const LEARNER_NAME: &str = "pqn";

/// A game's decision in progress: only its return and length (what it was taken on is in the
/// rollout's slot) and its action.
type Held = HeldDecision<(), u8>;

/// PQN: the network, its optimiser, the rollout in progress and the counters.
pub struct Pqn {
    settings: PqnSettings,
    net: NormMlp,
    /// Adam over the linear layers, and over the normalisation's gains and shifts.
    adam: Adam,
    adam_norm: Adam,
    rollout: Rollout,
    held: Vec<Held>,
    /// Env steps so far, over all games.
    env_steps: u64,
    /// Minibatch updates so far.
    updates: u64,
    /// Env steps of every game in the rollout in progress.
    rollout_steps: usize,
    /// The last update's report, given with the next transition learned.
    report: Option<LearnReport>,
    /// The greedy choice's held decision (validation episodes).
    greedy_held: GreedyHold,
    buffers: Buffers,
}

/// What the passes write into, allocated once.
struct Buffers {
    /// The deciding games' observations, one per column, and which games they are.
    act_input: Mat<f32>,
    deciders: Vec<usize>,
    act_ws: NormWorkspace,
    greedy_ws: NormWorkspace,
    /// A minibatch's observations and dL/dQ.
    batch_input: Mat<f32>,
    d_output: Mat<f32>,
    train_ws: NormWorkspace,
    grads: NormGradients,
    /// Targets by rollout slot, and the finished decisions' slots in minibatch order.
    targets: Vec<f32>,
    order: Vec<usize>,
}

impl Buffers {
    fn new(settings: &PqnSettings, net: &NormMlp, rollout: &Rollout) -> Buffers {
        let n = net.n_inputs();
        let max_minibatch = (settings.envs * settings.rollout_steps).div_ceil(settings.minibatches);
        Buffers {
            act_input: crate::learn::nn::mlp::padded_zeros(n, settings.envs),
            deciders: Vec::with_capacity(settings.envs),
            act_ws: NormWorkspace::new(net, settings.envs),
            greedy_ws: NormWorkspace::new(net, 1),
            batch_input: crate::learn::nn::mlp::padded_zeros(n, max_minibatch),
            d_output: Mat::zeros(Action::COUNT, max_minibatch),
            train_ws: NormWorkspace::new(net, max_minibatch),
            grads: NormGradients::new(net),
            targets: vec![0.0; rollout.capacity()],
            order: Vec::with_capacity(rollout.capacity()),
        }
    }
}

impl Pqn {
    /// A fresh learner for observations of `obs_dim` numbers, its weights drawn from `seed`.
    pub fn new(config: &PqnConfig, obs_dim: usize, seed: u64) -> Result<Pqn, PqnConfigError> {
        let settings = config.check()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let net = NormMlp::new(&settings.sizes(obs_dim), &mut rng).map_err(|e| PqnConfigError {
            key: "hidden",
            message: e.to_string(),
        })?;
        let adam_config = AdamConfig {
            learning_rate: settings.learning_rate,
            ..AdamConfig::default()
        };
        let rollout = Rollout::new(settings.envs, settings.rollout_steps, obs_dim);
        let interval = settings.decision_interval;
        Ok(Pqn {
            adam: Adam::new(&net.mlp, adam_config),
            adam_norm: Adam::for_tensors(&net.norm_lengths(), adam_config),
            buffers: Buffers::new(&settings, &net, &rollout),
            held: vec![Held::default(); settings.envs],
            rollout,
            net,
            settings,
            env_steps: 0,
            updates: 0,
            rollout_steps: 0,
            report: None,
            greedy_held: GreedyHold::new(interval),
        })
    }

    /// Starts from `net` instead of the seed's random weights (a warm start, `learn::warm_start`);
    /// only before the first step, and only with the network's sizes.
    pub fn start_from(&mut self, net: NormMlp) -> Result<(), String> {
        if self.env_steps > 0 {
            return Err("a learner that has trained cannot start again".into());
        }
        if net.sizes() != self.net.sizes() {
            return Err(format!(
                "network is {:?}, the settings and scenario need {:?}",
                net.sizes(),
                self.net.sizes()
            ));
        }
        self.net = net;
        Ok(())
    }

    pub fn settings(&self) -> &PqnSettings {
        &self.settings
    }

    pub fn network(&self) -> &NormMlp {
        &self.net
    }

    fn epsilon_now(&self) -> f64 {
        self.settings.epsilon(self.env_steps)
    }

    /// Step 1 for the games of a round: every game that decides now is a column of one forward
    /// pass, the others replay their held action.
    fn act_round(&mut self, observations: &[f32], actions: &mut [Action], rng: &mut dyn RngCore) {
        // TRAP: a full rollout's targets and update (steps 3 and 4) run here, at the act after
        // its last collect: each game's last decision bootstraps from the state the game is in
        // now, which only this call sees for every game. So a run whose budget ends on a
        // rollout's boundary never updates on that rollout, and a checkpoint taken there holds
        // it full.
        if self.rollout_steps == self.settings.rollout_steps {
            self.end_rollout(observations, rng);
        }
        let held = &self.held;
        self.buffers.deciders.clear();
        self.buffers
            .deciders
            .extend((0..self.settings.envs).filter(|&i| !held[i].is_open()));
        for (held, action) in self.held.iter().zip(actions.iter_mut()) {
            if let Some(a) = held.replay() {
                *action = Action::from_index(usize::from(a));
            }
        }
        if self.buffers.deciders.is_empty() {
            return;
        }
        self.forward_deciders(observations);
        let epsilon = self.epsilon_now();
        let n = self.net.n_inputs();
        for col in 0..self.buffers.deciders.len() {
            let i = self.buffers.deciders[col];
            let q = self.buffers.act_ws.output();
            let q = q.col(col).try_as_col_major().expect("unit stride");
            // TRAP: the pass that decides also bootstraps the game's previous decision, whose
            // next state is the one decided on now (a terminal one waits for nothing, and one
            // ended by a truncation took its own next observation's value in `collect`).
            self.rollout.bootstrap(i, max(q.as_slice()));
            let a = if rng.random::<f64>() < epsilon {
                rng.random_range(0..Action::COUNT)
            } else {
                crate::learn::nn::mlp::argmax(q.as_slice())
            };
            self.held[i].action = a as u8;
            self.rollout.open(i, &observations[i * n..(i + 1) * n], a);
            actions[i] = Action::from_index(a);
        }
    }

    /// Step 2 for game `env`: the step joins its held decision; a finished one joins the rollout.
    fn collect(&mut self, env: usize, t: &Transition<'_>) -> LearnReport {
        let s = &self.settings;
        let finished = self.held[env].play(HeldStep {
            interval: s.decision_interval,
            discount: f64::from(s.discount),
            reward: t.reward * f64::from(s.reward_scale),
            terminated: t.terminated,
            truncated: t.truncated,
        });
        match finished {
            Some(done) => {
                let discount = discount_after(f64::from(s.discount), done.len) as f32;
                let end = if done.terminal {
                    End::Terminal
                } else if t.truncated {
                    End::Truncated
                } else {
                    End::Continues
                };
                self.rollout.finish(env, done.reward as f32, discount, end);
                // TRAP: a decision whose k-th step is a truncation bootstraps from that step's
                // own next observation: the state the game decides on next is the next
                // episode's first after the auto-reset.
                if end == End::Truncated {
                    let value = self.value_of(t.next_observation);
                    self.rollout.bootstrap(env, value);
                }
            }
            // TRAP: a truncation dropped the decision in progress, so the game's last finished
            // one ended the episode, and the next in its segment is another episode's.
            None if t.truncated => self.rollout.cut_episode(env),
            None => {}
        }
        self.env_steps += 1;
        // TRAP: a round gives every game one step, so a round is over when the env steps are a
        // whole number of rounds (`env_steps` counts from 0, a round at a time).
        if self.env_steps.is_multiple_of(self.settings.envs as u64) {
            self.rollout_steps += 1;
        }
        self.report.take().unwrap_or_default()
    }

    /// Step 3, after T env steps of every game: the seed of every game whose last decision
    /// waits for the state after it (a fresh pass over their observations now), then the
    /// rollout's targets with the network as it played the rollout, the update, and the next
    /// rollout begun.
    fn end_rollout(&mut self, observations: &[f32], rng: &mut dyn RngCore) {
        self.buffers.deciders.clear();
        self.buffers
            .deciders
            .extend((0..self.settings.envs).filter(|&i| self.rollout.is_awaiting(i)));
        if !self.buffers.deciders.is_empty() {
            self.forward_deciders(observations);
            let b = &self.buffers;
            for (col, &i) in b.deciders.iter().enumerate() {
                let q = b
                    .act_ws
                    .output()
                    .col(col)
                    .try_as_col_major()
                    .expect("unit stride");
                self.rollout.bootstrap(i, max(q.as_slice()));
            }
        }
        self.rollout
            .targets(self.settings.lambda, &mut self.buffers.targets);
        self.report = self.update(rng);
        let held = &self.held;
        // A decision still held moves to the next rollout, where it finishes.
        self.rollout.clear(|i| held[i].is_open());
        self.rollout_steps = 0;
    }

    /// Step 4: E epochs of M minibatches over the rollout's finished decisions; the mean loss
    /// and Q of the update, or `None` without decisions.
    fn update(&mut self, rng: &mut dyn RngCore) -> Option<LearnReport> {
        let b = &mut self.buffers;
        b.order.clear();
        b.order.extend(self.rollout.slots());
        let total = b.order.len();
        if total == 0 {
            return None;
        }
        let learning_rate = self.settings.learning_rate(self.env_steps);
        self.adam.config.learning_rate = learning_rate;
        self.adam_norm.config.learning_rate = learning_rate;
        let m = self.settings.minibatches.min(total);
        let (mut loss_sum, mut q_sum, mut samples) = (0.0f64, 0.0f64, 0usize);
        for _ in 0..self.settings.epochs {
            // Fisher-Yates, from the trainer's generator.
            for i in (1..total).rev() {
                b.order.swap(i, rng.random_range(0..=i));
            }
            for k in 0..m {
                let chunk = &b.order[k * total / m..(k + 1) * total / m];
                let size = chunk.len();
                for (col, &slot) in chunk.iter().enumerate() {
                    b.batch_input
                        .col_as_slice_mut(col)
                        .copy_from_slice(self.rollout.observation(slot));
                }
                self.net
                    .forward(b.batch_input.as_ref().subcols(0, size), &mut b.train_ws);
                let q = b.train_ws.output();
                let scale = 1.0 / size as f32;
                for (col, &slot) in chunk.iter().enumerate() {
                    let a = self.rollout.action(slot);
                    let error = q[(a, col)] - b.targets[slot];
                    for r in 0..Action::COUNT {
                        b.d_output[(r, col)] = if r == a { error * scale } else { 0.0 };
                    }
                    loss_sum += 0.5 * f64::from(error) * f64::from(error);
                    q_sum += f64::from(q[(a, col)]);
                }
                samples += size;
                let d = b.d_output.as_ref().subcols(0, size);
                self.net.backward(&mut b.train_ws, d, &mut b.grads);
                b.grads.clip_global_norm(self.settings.grad_clip_norm);
                self.net.step(&mut self.adam, &mut self.adam_norm, &b.grads);
                self.updates += 1;
            }
        }
        Some(LearnReport {
            td_loss: Some(loss_sum / samples as f64),
            q_mean: Some(q_sum / samples as f64),
        })
    }

    /// Forward pass over the games in `buffers.deciders` (their observations gathered from
    /// `observations`); the Q-values are `buffers.act_ws.output()`, one column per decider.
    fn forward_deciders(&mut self, observations: &[f32]) {
        let n = self.net.n_inputs();
        let b = &mut self.buffers;
        for (col, &i) in b.deciders.iter().enumerate() {
            b.act_input
                .col_as_slice_mut(col)
                .copy_from_slice(&observations[i * n..(i + 1) * n]);
        }
        let input = b.act_input.as_ref().subcols(0, b.deciders.len());
        self.net.forward(input, &mut b.act_ws);
    }

    /// max_a Q of one observation, by the batched pass's arithmetic (one column of it).
    fn value_of(&mut self, observation: &[f32]) -> f32 {
        let b = &mut self.buffers;
        b.act_input.col_as_slice_mut(0).copy_from_slice(observation);
        self.net
            .forward(b.act_input.as_ref().subcols(0, 1), &mut b.act_ws);
        let q = b.act_ws.output();
        let q = q.col(0).try_as_col_major().expect("unit stride");
        max(q.as_slice())
    }
}

/// The largest value (Q-values are finite for a finite network).
fn max(values: &[f32]) -> f32 {
    values.iter().copied().fold(f32::NEG_INFINITY, f32::max)
}

impl Agent for Pqn {
    fn name(&self) -> &str {
        LEARNER_NAME
    }

    fn act(&mut self, percept: &Percept<'_>, mode: ActMode, rng: &mut dyn RngCore) -> Action {
        match mode {
            ActMode::Explore => {
                assert_eq!(
                    self.settings.envs, 1,
                    "a PQN of several games explores through act_envs"
                );
                let mut action = [Action::Idle];
                self.act_envs(percept.observation, &mut action, rng);
                action[0]
            }
            // The greedy choice (a validation episode) touches no decision of the rollout; it is
            // held as a saved policy holds it.
            ActMode::Greedy => {
                if let Some(a) = self.greedy_held.at(percept.world.step) {
                    return a;
                }
                let a = self
                    .net
                    .greedy(percept.observation, &mut self.buffers.greedy_ws);
                self.greedy_held.hold(Action::from_index(a))
            }
        }
    }

    fn learn(&mut self, transition: &Transition<'_>, _rng: &mut dyn RngCore) -> LearnReport {
        self.collect(0, transition)
    }

    fn epsilon(&self) -> f64 {
        self.epsilon_now()
    }

    fn decision_interval(&self) -> usize {
        self.settings.decision_interval
    }
}

impl Learner for Pqn {
    fn policy(&self, facts: ScenarioFacts, provenance: Provenance) -> PolicyFile {
        PolicyFile {
            learner: LearnerKind::Pqn,
            settings: toml::to_string(self.settings.config()).expect("settings serialize"),
            facts,
            provenance,
            payload: bincode::serialize(&self.net.to_params()).expect("weights serialize"),
        }
    }

    fn checkpoint(&self) -> Vec<u8> {
        self.checkpoint_section()
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), RestoreError> {
        self.restore_section(bytes)
    }

    fn stats(&self) -> LearnerStats {
        LearnerStats {
            epsilon: self.epsilon_now(),
            updates: self.updates,
            coverage: None,
        }
    }

    fn envs(&self) -> usize {
        self.settings.envs
    }

    fn threads(&self) -> usize {
        self.settings.threads
    }

    fn act_envs(&mut self, observations: &[f32], actions: &mut [Action], rng: &mut dyn RngCore) {
        self.act_round(observations, actions, rng)
    }

    fn learn_env(
        &mut self,
        env: usize,
        transition: &Transition<'_>,
        _rng: &mut dyn RngCore,
    ) -> LearnReport {
        self.collect(env, transition)
    }
}

/// Reads a policy's settings and network, checked against the scenario's observation size.
pub(crate) fn decode_policy(
    file: &PolicyFile,
    scenario: &crate::scenario::Scenario,
    origin: &str,
) -> Result<(PqnSettings, NormMlp), crate::agents::policy::PolicyError> {
    use crate::agents::policy::PolicyError;
    file.expect_learner(LearnerKind::Pqn, origin)?;
    file.facts.check(scenario, origin)?;
    let decode = |message: String| PolicyError::Decode {
        path: origin.to_string(),
        message,
    };
    let config: PqnConfig =
        toml::from_str(&file.settings).map_err(|e| decode(e.message().replace('\n', " ")))?;
    let settings = config.check().map_err(|e| decode(e.to_string()))?;
    let params: NormMlpParams =
        bincode::deserialize(&file.payload).map_err(|e| decode(e.to_string()))?;
    let net = NormMlp::from_params(&params).map_err(decode)?;
    if net.sizes() != settings.sizes(scenario.observation_size()).as_slice() {
        return Err(decode(format!(
            "network is {:?}, the settings and scenario need {:?}",
            net.sizes(),
            settings.sizes(scenario.observation_size())
        )));
    }
    Ok((settings, net))
}
