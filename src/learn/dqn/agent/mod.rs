//! The DQN evader (paper eq. 14): an online and a target MLP, a replay buffer, epsilon-greedy
//! exploration from the paper's 0.5, Adam on the TD loss with gradient-norm clipping, hard or
//! Polyak target sync, and Double DQN, Munchausen and quantile targets and a guide's margin loss as options. Reads top to bottom: construction, acting,
//! learning (the one update function). Its settings are `config`, each environment's n-step
//! window `window`, its policy file and checkpoint `learner` (what a checkpoint must satisfy,
//! `restore`), and the player of a saved policy `greedy`.

use super::guide::Guide;
use super::head::QHead;
use super::loss::{td_loss, td_targets};
use super::munchausen::munchausen_targets;
use super::net::{QAdam, QGradients, QNet, QSingle, QWorkspace};
use super::prioritized::{Priorities, PrioritizedConfig};
use super::quantile::{quantile_loss, quantile_targets};
use super::replay::{Batch, ReplayBuffer};
use crate::agents::policy::{LearnerKind, PolicyError, PolicyFile, Provenance, ScenarioFacts};
use crate::agents::{
    optional_section, ActMode, Agent, LearnReport, Learner, LearnerStats, Percept, RestoreError,
    Transition,
};
use crate::learn::held::{discount_after, GreedyHold, HeldStep};
use crate::learn::linear::LinearSchedule;
use crate::learn::nn::adam::{Adam, AdamConfig};
use crate::learn::nn::mlp::{Mlp, MlpParams};
use crate::scenario::Scenario;
use crate::sim::Action;
use faer::Mat;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

mod config;
mod greedy;
mod guided;
mod learner;
mod restore;
mod window;

pub use config::*;
use greedy::greedy_action;
pub use greedy::GreedyDqn;
pub(crate) use greedy::{decode_guide, decode_policy};
use window::NStepWindow;

/// The decision an environment is holding (`decision_interval` > 1): the observation it was
/// taken on and its action.
type HeldDecision = crate::learn::held::HeldDecision<Vec<f32>, u32>;

/// omega^(n k): see [`Dqn::bootstrap_discount`].
fn bootstrap_discount(config: &DqnConfig) -> f32 {
    config
        .discount
        .powi((config.n_step * config.decision_interval) as i32)
}

fn open_decision(obs_dim: usize) -> HeldDecision {
    HeldDecision {
        state: vec![0.0; obs_dim],
        ..HeldDecision::default()
    }
}

/// Prioritized replay's state in a learner: its settings, the priorities over the replay ring,
/// and the slots and importance weights of the last batch, sized once.
struct Prioritized {
    config: PrioritizedConfig,
    priorities: Priorities,
    slots: Vec<usize>,
    weights: Vec<f32>,
}

impl Prioritized {
    fn new(config: PrioritizedConfig, capacity: usize, batch: usize) -> Prioritized {
        Prioritized {
            config,
            priorities: Priorities::new(capacity),
            slots: vec![0; batch],
            weights: vec![0.0; batch],
        }
    }
}

/// The DQN learner.
pub struct Dqn {
    config: DqnSettings,
    head: QHead,
    /// The plain MLP, or the LayerNorm one with `layer_norm` ([`super::net`]).
    online: QNet,
    target: QNet,
    adam: QAdam,
    replay: ReplayBuffer,
    // Buffers allocated once: the hot paths below allocate nothing.
    batch: Batch,
    online_ws: QWorkspace,
    target_ws: QWorkspace,
    online_next_ws: QWorkspace,
    /// The target network on the batch's observations (`munchausen`: its log-policy there).
    target_now_ws: Option<QWorkspace>,
    single_ws: QSingle,
    grads: QGradients,
    targets: Vec<f32>,
    d_q: Mat<f32>,
    // The dueling head's Q-values and output gradient (unused by the plain head).
    q_online: Mat<f32>,
    q_target: Mat<f32>,
    q_online_next: Mat<f32>,
    q_target_now: Mat<f32>,
    d_output: Mat<f32>,
    /// The quantile head's target samples, `count x B` (empty for the other heads).
    quantile_targets: Mat<f32>,
    output_single: Vec<f32>,
    /// The batched forward pass of [`Learner::act_envs`], one column per environment that
    /// plays greedily this round: their observations gathered in `envs_obs`, their indices in
    /// `deciding`.
    envs_ws: QWorkspace,
    envs_obs: Mat<f32>,
    deciding: Vec<usize>,
    /// Each environment's n-step window, environment 0 first.
    pending: Vec<NStepWindow>,
    /// Each environment's decision in progress (used when `decision_interval` > 1).
    held: Vec<HeldDecision>,
    /// The greedy decision held between decision steps when playing (selection, replay).
    greedy_held: GreedyHold,
    /// The moving average of the online network that plays greedily (`policy_average`).
    averaged: Option<QNet>,
    prioritized: Option<Prioritized>,
    /// The network whose choices the margin loss holds the learner towards (`guide`).
    guide: Option<Guide>,
    /// The margin loss's gradient on Q before it goes to the quantiles (the quantile head).
    d_guide: Mat<f32>,
    env_steps: u64,
    updates: u64,
}

impl Dqn {
    /// A fresh learner for observations of `inputs` numbers; weights drawn from `seed`.
    pub fn new(config: DqnConfig, inputs: usize, seed: u64) -> Result<Dqn, DqnConfigError> {
        let config = config.check()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let online =
            QNet::new(&config.sizes(inputs), config.layer_norm, &mut rng).map_err(|e| {
                DqnConfigError {
                    key: "hidden",
                    message: e.to_string(),
                }
            })?;
        Ok(Dqn::from_network(config, online))
    }

    /// A learner around a given plain network (its target starts as a copy), for tests and
    /// tools; settings with `layer_norm` need [`Dqn::with_q_network`].
    pub fn with_network(config: DqnConfig, online: Mlp) -> Result<Dqn, DqnConfigError> {
        Dqn::with_q_network(config, QNet::Plain(online))
    }

    /// A learner around a given network of the kind the settings name (a warm start's).
    pub fn with_q_network(config: DqnConfig, online: QNet) -> Result<Dqn, DqnConfigError> {
        let config = config.check()?;
        if online.is_layer_norm() != config.layer_norm {
            return Err(DqnConfigError {
                key: "layer_norm",
                message: format!(
                    "is {} but the network given {} a LayerNorm",
                    config.layer_norm,
                    if online.is_layer_norm() {
                        "has"
                    } else {
                        "has no"
                    }
                ),
            });
        }
        let outputs = config.head().outputs(Action::COUNT);
        if online.n_outputs() != outputs {
            let (key, per_action) = match config.head() {
                QHead::Quantile(n) => ("quantile", format!(" ({} actions of {n})", Action::COUNT)),
                QHead::Dueling => (
                    "dueling",
                    format!(" ({} actions and a value)", Action::COUNT),
                ),
                QHead::Plain => ("hidden", String::new()),
            };
            return Err(DqnConfigError {
                key,
                message: format!(
                    "needs a network of {outputs} outputs{per_action}, got {}",
                    online.n_outputs()
                ),
            });
        }
        Ok(Dqn::from_network(config, online))
    }

    fn from_network(config: DqnSettings, online: QNet) -> Dqn {
        let inputs = online.n_inputs();
        let b = config.batch_size;
        let mut target = online.clone();
        target.copy_from(&online);
        Dqn {
            adam: QAdam::new(
                &online,
                AdamConfig {
                    learning_rate: config.learning_rate,
                    ..AdamConfig::default()
                },
            ),
            replay: ReplayBuffer::new(config.buffer_capacity, inputs),
            batch: Batch::new(inputs, b),
            online_ws: QWorkspace::new(&online, b),
            target_ws: QWorkspace::new(&online, b),
            online_next_ws: QWorkspace::new(&online, b),
            target_now_ws: config
                .munchausen
                .as_ref()
                .map(|_| QWorkspace::new(&online, b)),
            single_ws: QSingle::new(&online),
            grads: QGradients::new(&online),
            targets: vec![0.0; b],
            d_q: Mat::zeros(Action::COUNT, b),
            q_online: Mat::zeros(Action::COUNT, b),
            q_target: Mat::zeros(Action::COUNT, b),
            q_online_next: Mat::zeros(Action::COUNT, b),
            q_target_now: Mat::zeros(Action::COUNT, b),
            d_output: Mat::zeros(online.n_outputs(), b),
            quantile_targets: match config.head() {
                QHead::Quantile(n) => Mat::zeros(n, b),
                QHead::Plain | QHead::Dueling => Mat::zeros(0, 0),
            },
            output_single: vec![0.0; online.n_outputs()],
            envs_ws: QWorkspace::new(&online, config.envs),
            envs_obs: Mat::zeros(inputs, config.envs),
            deciding: Vec::with_capacity(config.envs),
            head: config.head(),
            pending: vec![NStepWindow::new(config.n_step, inputs); config.envs],
            held: vec![open_decision(inputs); config.envs],
            greedy_held: GreedyHold::new(config.decision_interval),
            averaged: config.policy_average.map(|_| online.clone()),
            prioritized: config
                .prioritized
                .clone()
                .map(|p| Prioritized::new(p, config.buffer_capacity, b)),
            guide: None,
            d_guide: Mat::zeros(Action::COUNT, b),
            env_steps: 0,
            updates: 0,
            target,
            online,
            config,
        }
    }

    /// A learner from a policy file, checked against `scenario`, that could train on (with a
    /// replay buffer of one batch). To only play a policy, [`GreedyDqn::from_policy`] is lighter.
    pub fn from_policy(
        file: &PolicyFile,
        scenario: &Scenario,
        origin: &str,
    ) -> Result<Dqn, PolicyError> {
        let (settings, online) = decode_policy(file, scenario, origin)?;
        // Loading keeps the replay buffer small: it holds one batch until it is trained further.
        let config = DqnConfig {
            buffer_capacity: settings.batch_size,
            ..settings.config().clone()
        };
        let settings = config.check().map_err(|e| PolicyError::Decode {
            path: origin.to_string(),
            message: e.to_string(),
        })?;
        Ok(Dqn::from_network(settings, online))
    }

    pub fn config(&self) -> &DqnConfig {
        self.config.config()
    }

    /// The replay buffer (what has been stored, for inspection).
    pub fn replay(&self) -> &ReplayBuffer {
        &self.replay
    }

    /// The online network.
    pub fn network(&self) -> &QNet {
        &self.online
    }

    /// Q-values of one observation, into `out` (length 5).
    pub fn q_values(&mut self, observation: &[f32], out: &mut [f32]) {
        self.online
            .q_values(observation, &mut self.single_ws, &mut self.output_single);
        self.head.q_single(&self.output_single, out);
    }

    /// A transition was just written into replay `slot`.
    fn on_stored(&mut self, slot: usize) {
        if let Some(per) = &mut self.prioritized {
            per.priorities.on_push(slot);
        }
    }

    /// Learns from a transition of environment `env`, which joins that environment's n-step
    /// window.
    fn learn_in(&mut self, env: usize, t: &Transition<'_>, rng: &mut dyn RngCore) -> LearnReport {
        // The step joins the n-step window; once it holds n steps the oldest is stored with the
        // return over them and s' = this step's next observation. At the task's end every pending
        // step is stored as terminal (no bootstrap past it). Only `terminated` is stored: a
        // truncated transition still bootstraps.
        let mut omega = f64::from(self.config.discount);
        let reward = t.reward * f64::from(self.config.reward_scale);
        let k = self.config.decision_interval;
        // A held decision becomes one entry of the window when its k steps are played (or the
        // episode ends first; with k = 1 every step is one); the window then discounts per
        // decision, by omega^k.
        let held = &mut self.held[env];
        if !held.is_open() {
            held.state.copy_from_slice(t.observation);
            held.action = t.action.index() as u32;
        }
        let finished = held.play(HeldStep {
            interval: k,
            discount: omega,
            reward,
            terminated: t.terminated,
            truncated: t.truncated,
        });
        if let Some(done) = finished {
            self.pending[env].push(&held.state, held.action, done.reward);
        }
        omega = discount_after(omega, k);
        if finished.is_none() {
            if t.truncated {
                self.pending[env].clear();
            }
            return self.count_step_and_update(rng);
        }
        if t.terminated {
            while self.pending[env].len() > 0 {
                let slot = self.pending[env].emit_oldest(
                    &mut self.replay,
                    omega,
                    t.next_observation,
                    true,
                );
                self.on_stored(slot);
            }
        } else if self.pending[env].len() == self.config.n_step {
            let slot =
                self.pending[env].emit_oldest(&mut self.replay, omega, t.next_observation, false);
            self.on_stored(slot);
        }
        if t.truncated {
            // Cut off from outside: the steps still pending have no n-step successor to
            // bootstrap from; they are dropped (with n = 1 nothing is pending).
            self.pending[env].clear();
        }
        self.count_step_and_update(rng)
    }

    /// The discount of a stored transition's bootstrap: every bootstrapping transition spans n
    /// decisions of k env steps each (a decision cut short ends the task and does not
    /// bootstrap), so its successor lies omega^(n k) ahead (eq. 14 over n-step returns of held
    /// decisions).
    pub fn bootstrap_discount(&self) -> f32 {
        bootstrap_discount(&self.config)
    }

    /// Counts one env step and makes the update due at it, if any.
    fn count_step_and_update(&mut self, rng: &mut dyn RngCore) -> LearnReport {
        self.env_steps += 1;
        let c = &self.config;
        if self.env_steps < c.learning_starts
            || !self.env_steps.is_multiple_of(c.train_every)
            || self.replay.len() < c.batch_size
        {
            return LearnReport::default();
        }
        let (loss, q_mean) = self.update(rng);
        LearnReport {
            td_loss: Some(loss),
            q_mean: Some(q_mean),
        }
    }

    /// The greedy action's index for one observation.
    fn greedy(&mut self, observation: &[f32]) -> usize {
        greedy_action(
            self.head,
            &self.online,
            observation,
            &mut self.single_ws,
            &mut self.output_single,
        )
    }

    /// The greedy action's index of the policy a file would hold: the averaged network's with
    /// `policy_average`, else the online one's.
    fn policy_greedy(&mut self, observation: &[f32]) -> usize {
        greedy_action(
            self.head,
            self.averaged.as_ref().unwrap_or(&self.online),
            observation,
            &mut self.single_ws,
            &mut self.output_single,
        )
    }

    /// Linear decay over env steps, from the paper's 0.5 to the floor.
    fn current_epsilon(&self) -> f64 {
        let c = &self.config;
        LinearSchedule::new(c.epsilon_start, c.epsilon_end, c.epsilon_decay_steps)
            .interpolated(self.env_steps)
    }

    /// The Adam step size now: constant, or falling linearly to `learning_rate_end`.
    fn current_learning_rate(&self) -> f32 {
        let c = &self.config;
        match c.learning_rate_end {
            None => c.learning_rate,
            Some(end) => LinearSchedule::new(c.learning_rate, end, c.learning_rate_decay_steps)
                .interpolated(self.env_steps),
        }
    }

    /// One gradient step on a replayed minibatch (eq. 14); returns (TD loss, mean Q of the taken actions).
    fn update(&mut self, mut rng: &mut dyn RngCore) -> (f64, f64) {
        let b = self.config.batch_size;
        match &mut self.prioritized {
            None => self.replay.sample_into(&mut rng, b, &mut self.batch),
            Some(per) => {
                let beta = per.config.beta(self.env_steps);
                per.priorities.sample(
                    &mut rng,
                    self.replay.len(),
                    beta,
                    &mut per.slots,
                    &mut per.weights,
                );
                self.replay.gather_into(&per.slots, &mut self.batch);
            }
        }
        self.target
            .forward(self.batch.next_obs(), &mut self.target_ws);
        if self.config.double_dqn {
            self.online
                .forward(self.batch.next_obs(), &mut self.online_next_ws);
        }
        let (loss, q_mean) = match self.head {
            QHead::Quantile(_) => self.quantile_loss_and_gradient(),
            QHead::Plain | QHead::Dueling => self.td_loss_and_gradient(),
        };
        if self.guide.is_some() {
            self.add_guide_margin();
        }
        let d_output = match self.head {
            QHead::Plain => self.d_q.as_ref(),
            QHead::Dueling | QHead::Quantile(_) => self.d_output.as_ref(),
        };
        self.online
            .backward(&mut self.online_ws, d_output, &mut self.grads);
        self.grads.clip_global_norm(self.config.grad_clip_norm);
        self.adam.set_learning_rate(self.current_learning_rate());
        self.adam.step(&mut self.online, &self.grads);
        self.updates += 1;
        if let (Some(tau), Some(avg)) = (self.config.policy_average, &mut self.averaged) {
            avg.polyak_from(&self.online, tau);
        }

        // lambda^- follows theta: Polyak every update, or a hard copy every C updates.
        match self.config.polyak_tau {
            Some(tau) => self.target.polyak_from(&self.online, tau),
            None if self.updates.is_multiple_of(self.config.target_update_every) => {
                self.target.copy_from(&self.online)
            }
            None => {}
        }
        (loss as f64, q_mean)
    }

    /// Eq. 14 on the sampled batch, whose next observations the target network (and with Double
    /// DQN the online one) has just run on: the loss, the mean Q of the taken actions, and
    /// dL/d(output) in `d_q` (the plain head) or `d_output` (the dueling one).
    fn td_loss_and_gradient(&mut self) -> (f32, f64) {
        let b = self.config.batch_size;
        // Q_target = r + omega * max_a' Q(s', a'; lambda^-), no bootstrap past `terminated`; with
        // n-step returns of held decisions r is the n-step return and the bootstrap is discounted
        // by omega^(n k) (`Dqn::bootstrap_discount`).
        let next_q_target = self
            .head
            .q_batch(self.target_ws.output(), &mut self.q_target);
        let online_next = self.config.double_dqn.then(|| {
            self.head
                .q_batch(self.online_next_ws.output(), &mut self.q_online_next)
        });
        match (&self.config.munchausen, &mut self.target_now_ws) {
            (Some(m), Some(now_ws)) => {
                self.target.forward(self.batch.obs(), now_ws);
                let q_now = self.head.q_batch(now_ws.output(), &mut self.q_target_now);
                munchausen_targets(
                    m,
                    q_now,
                    next_q_target,
                    self.batch.actions(),
                    self.batch.rewards(),
                    self.batch.terminated(),
                    bootstrap_discount(&self.config),
                    &mut self.targets,
                );
            }
            _ => td_targets(
                next_q_target,
                online_next,
                self.batch.rewards(),
                self.batch.terminated(),
                bootstrap_discount(&self.config),
                &mut self.targets,
            ),
        }

        // L(theta) and dL/dQ on the taken actions.
        self.online.forward(self.batch.obs(), &mut self.online_ws);
        let q = self
            .head
            .q_batch(self.online_ws.output(), &mut self.q_online);
        let loss = td_loss(
            self.config.loss,
            q,
            self.batch.actions(),
            &self.targets,
            self.d_q.as_mut(),
        );
        let q_mean = (0..b)
            .map(|j| q[(self.batch.actions()[j] as usize, j)] as f64)
            .sum::<f64>()
            / b as f64;
        if let Some(per) = &mut self.prioritized {
            // The importance weight scales each sample's gradient; its new priority comes from
            // its TD error.
            for j in 0..b {
                let a = self.batch.actions()[j] as usize;
                let delta = q[(a, j)] - self.targets[j];
                self.d_q[(a, j)] *= per.weights[j];
                per.priorities
                    .update(per.slots[j], per.config.priority(delta));
            }
        }
        if self.head == QHead::Dueling {
            self.head
                .backward(self.d_q.as_ref(), self.d_output.as_mut());
        }
        (loss, q_mean)
    }

    /// The quantile form of eq. 14 ([`super::quantile`]) on the sampled batch, as
    /// [`Dqn::td_loss_and_gradient`]: `a*` is the best mean of the target network's quantiles
    /// (of the online network's with Double DQN), and dL/d(output) goes to `d_output`.
    fn quantile_loss_and_gradient(&mut self) -> (f32, f64) {
        let b = self.config.batch_size;
        let kappa = self
            .config
            .quantile
            .as_ref()
            .expect("a quantile head has quantile settings")
            .kappa;
        let choice = if self.config.double_dqn {
            self.head
                .q_batch(self.online_next_ws.output(), &mut self.q_online_next)
        } else {
            self.head
                .q_batch(self.target_ws.output(), &mut self.q_target)
        };
        quantile_targets(
            self.target_ws.output(),
            choice,
            self.batch.rewards(),
            self.batch.terminated(),
            bootstrap_discount(&self.config),
            self.quantile_targets.as_mut(),
        );
        self.online.forward(self.batch.obs(), &mut self.online_ws);
        let loss = quantile_loss(
            kappa,
            self.online_ws.output(),
            self.batch.actions(),
            self.quantile_targets.as_ref(),
            self.d_output.as_mut(),
        );
        let q = self
            .head
            .q_batch(self.online_ws.output(), &mut self.q_online);
        let q_mean = (0..b)
            .map(|j| q[(self.batch.actions()[j] as usize, j)] as f64)
            .sum::<f64>()
            / b as f64;
        (loss, q_mean)
    }
}

impl Agent for Dqn {
    fn name(&self) -> &str {
        "dqn"
    }

    fn decision_interval(&self) -> usize {
        self.config.decision_interval
    }

    fn act(&mut self, percept: &Percept<'_>, mode: ActMode, rng: &mut dyn RngCore) -> Action {
        if self.config.decision_interval > 1 {
            match mode {
                // Training holds the decision its transitions are being gathered for.
                ActMode::Explore => {
                    if let Some(a) = self.held[0].replay() {
                        return Action::from_index(a as usize);
                    }
                }
                ActMode::Greedy => {
                    if let Some(a) = self.greedy_held.at(percept.world.step) {
                        return a;
                    }
                    let a = Action::from_index(self.policy_greedy(percept.observation));
                    return self.greedy_held.hold(a);
                }
            }
        }
        match mode {
            ActMode::Explore if rng.random::<f64>() < self.current_epsilon() => {
                Action::from_index(rng.random_range(0..Action::COUNT))
            }
            ActMode::Explore => Action::from_index(self.greedy(percept.observation)),
            ActMode::Greedy => Action::from_index(self.policy_greedy(percept.observation)),
        }
    }

    fn learn(&mut self, t: &Transition<'_>, rng: &mut dyn RngCore) -> LearnReport {
        self.learn_in(0, t, rng)
    }

    fn epsilon(&self) -> f64 {
        self.current_epsilon()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Env;

    /// Every environment's observation of a few steps into slow-3 episodes, end to end.
    fn observations(scenario: &Scenario, envs: usize, seed: u64) -> Vec<f32> {
        let n = scenario.observation_size();
        let mut obs = vec![0.0; n * envs];
        for (i, row) in obs.chunks_exact_mut(n).enumerate() {
            let mut env = Env::new(scenario);
            env.reset(seed + i as u64);
            for t in 0..(3 * i + 1) {
                if env.step(Action::from_index(t % Action::COUNT)).terminated {
                    break;
                }
            }
            env.observe(row);
        }
        obs
    }

    /// The batched forward pass of `act_envs` gives each environment the greedy action of its
    /// own single-observation forward pass. The two sum in different orders (faer's product
    /// against the hand loop of `Mlp::q_values`), so their Q-values are not bit-equal (none of
    /// these rows is; they differ by at most 2.2e-7 relative, a few ulps): they are held to the
    /// relative 1e-5 that `learn/nn/mlp/tests.rs` states for the two paths, and the actions are
    /// compared wherever the two best Q-values are further apart than that (every row here).
    #[test]
    fn batched_greedy_actions_equal_single_forwards() {
        let scenario = Scenario::load("slow-3").unwrap();
        let envs = 16;
        for dueling in [false, true] {
            let config = DqnConfig {
                epsilon_start: 0.0,
                epsilon_end: 0.0,
                dueling,
                envs,
                ..DqnConfig::default()
            };
            let mut dqn = Dqn::new(config, scenario.observation_size(), 7).unwrap();
            let n = scenario.observation_size();
            let (mut compared, mut distinct) = (0, [false; Action::COUNT]);
            for seed in [0, 100, 200] {
                let obs = observations(&scenario, envs, seed);
                let mut actions = vec![Action::Idle; envs];
                let mut rng = ChaCha8Rng::seed_from_u64(1);
                dqn.act_envs(&obs, &mut actions, &mut rng);
                let mut batched = Mat::<f32>::zeros(Action::COUNT, envs);
                let q = dqn.head.q_batch(dqn.envs_ws.output(), &mut batched);
                let q: Vec<[f32; Action::COUNT]> = (0..envs)
                    .map(|j| std::array::from_fn(|a| q[(a, j)]))
                    .collect();
                for (j, row) in obs.chunks_exact(n).enumerate() {
                    let mut single = [0.0f32; Action::COUNT];
                    dqn.q_values(row, &mut single);
                    for (s, b) in single.iter().zip(&q[j]) {
                        assert!((s - b).abs() <= 1e-5 * (1.0 + b.abs()), "{s} vs {b}");
                    }
                    let mut sorted = single;
                    sorted.sort_by(|a, b| b.total_cmp(a));
                    if sorted[0] - sorted[1] > 1e-5 * (1.0 + sorted[0].abs()) {
                        let greedy = dqn.greedy(row);
                        assert_eq!(actions[j].index(), greedy, "env {j} dueling={dueling}");
                        compared += 1;
                    }
                    distinct[actions[j].index()] = true;
                }
            }
            assert!(compared >= 40, "only {compared} clear-cut comparisons");
            assert!(
                distinct.iter().filter(|&&d| d).count() >= 2,
                "one action only"
            );
        }
    }

    /// The guide's margin loss holds the learner's greedy choices to the guide's: trained on the
    /// same random transitions, a learner guided by a random network (plain and quantile heads)
    /// agrees with it on most fresh states, one without the guide on few.
    #[test]
    fn a_guided_learner_chooses_as_its_guide() {
        use crate::learn::dqn::guide::GuideConfig;
        use crate::learn::dqn::quantile::QuantileConfig;
        let inputs = 6;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let guide_net = QNet::new(&[inputs, 8, Action::COUNT], false, &mut rng).unwrap();
        let states: Vec<Vec<f32>> = (0..400)
            .map(|_| (0..inputs).map(|_| rng.random_range(-1.0..1.0)).collect())
            .collect();
        let mut ws = QSingle::new(&guide_net);
        let choice = |obs: &[f32], ws: &mut QSingle| guide_net.argmax(obs, ws);
        let mut agreement = |quantiles: Option<usize>, guided: bool| {
            let config = DqnConfig {
                hidden: vec![32, 32],
                batch_size: 32,
                learning_starts: 64,
                train_every: 1,
                quantile: quantiles.map(|count| QuantileConfig { count, kappa: 1.0 }),
                guide: guided.then_some(GuideConfig {
                    weight: 5.0,
                    margin: 0.5,
                    steps: 1_000_000,
                    weight_end: 0.0,
                }),
                ..DqnConfig::default()
            };
            let mut dqn = Dqn::new(config, inputs, 3).unwrap();
            if guided {
                dqn.set_guide(guide_net.clone(), QHead::Plain).unwrap();
            }
            let mut draw = ChaCha8Rng::seed_from_u64(5);
            for i in 0..3_000 {
                let (s, next) = (&states[i % 300], &states[(i + 1) % 300]);
                dqn.learn(
                    &Transition {
                        observation: s,
                        action: Action::from_index(draw.random_range(0..Action::COUNT)),
                        reward: draw.random_range(-1.0..1.0),
                        next_observation: next,
                        terminated: false,
                        truncated: false,
                    },
                    &mut draw,
                );
            }
            let mut q = [0.0f32; Action::COUNT];
            let agree = states[..300]
                .iter()
                .filter(|obs| {
                    dqn.q_values(obs, &mut q);
                    crate::learn::nn::mlp::argmax(&q) == choice(obs, &mut ws)
                })
                .count();
            agree as f64 / 300.0
        };
        for quantiles in [None, Some(8)] {
            let (with, without) = (agreement(quantiles, true), agreement(quantiles, false));
            assert!(with >= 0.85, "guided {with} ({quantiles:?})");
            assert!(without <= 0.5, "unguided {without} ({quantiles:?})");
        }
    }

    /// A guide is refused unless the settings ask for one and its network fits the learner.
    #[test]
    fn a_guide_must_fit_the_learner() {
        use crate::learn::dqn::guide::GuideConfig;
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let net = |sizes: &[usize], rng: &mut ChaCha8Rng| QNet::new(sizes, false, rng).unwrap();
        let mut plain = Dqn::new(DqnConfig::default(), 6, 0).unwrap();
        let e = plain.set_guide(net(&[6, 4, 5], &mut rng), QHead::Plain);
        assert!(e.unwrap_err().contains("[dqn.guide]"));
        let guided = DqnConfig {
            guide: Some(GuideConfig::default()),
            ..DqnConfig::default()
        };
        let mut dqn = Dqn::new(guided.clone(), 6, 0).unwrap();
        let e = dqn.set_guide(net(&[7, 4, 5], &mut rng), QHead::Plain);
        assert!(e.unwrap_err().contains("observes 6 numbers"));
        assert!(dqn
            .set_guide(net(&[6, 4, 5], &mut rng), QHead::Plain)
            .is_ok());
        let dueling = DqnConfig {
            dueling: true,
            ..guided
        };
        assert_eq!(dueling.check().unwrap_err().key, "dueling");
    }

    /// Exploration draws per environment what `act` draws for one: the same actions from the
    /// same RNG, when every environment's Q-values are the same.
    #[test]
    fn batched_exploration_draws_as_act_does() {
        let scenario = Scenario::load("slow-3").unwrap();
        let envs = 8;
        let config = DqnConfig {
            envs,
            epsilon_start: 0.6,
            epsilon_end: 0.6,
            ..DqnConfig::default()
        };
        let mut dqn = Dqn::new(config, scenario.observation_size(), 3).unwrap();
        let one = observations(&scenario, 1, 5);
        let obs = one.repeat(envs);
        let world = *Env::new(&scenario).world();
        let mut batched_rng = ChaCha8Rng::seed_from_u64(9);
        let mut single_rng = batched_rng.clone();
        let mut actions = vec![Action::Idle; envs];
        let mut seen = [false; Action::COUNT];
        for _ in 0..20 {
            dqn.act_envs(&obs, &mut actions, &mut batched_rng);
            for &a in &actions {
                let percept = Percept {
                    observation: &one,
                    world: &world,
                };
                assert_eq!(a, dqn.act(&percept, ActMode::Explore, &mut single_rng));
                seen[a.index()] = true;
            }
        }
        assert!(seen.iter().all(|&s| s), "every action drawn: {seen:?}");
        assert_eq!(batched_rng, single_rng);
    }
}
