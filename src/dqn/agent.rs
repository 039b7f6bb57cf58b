//! The DQN evader (paper eq. 14): an online and a target MLP, a replay buffer, epsilon-greedy
//! exploration from the paper's 0.5, Adam on the TD loss with gradient-norm clipping, hard or
//! Polyak target sync, and Double DQN as an option. Reads top to bottom: settings, construction,
//! acting, learning (the one update function), saving.

use super::adam::{Adam, AdamConfig};
use super::head::QHead;
use super::loss::{td_loss, td_targets, TdLoss};
use super::mlp::{Gradients, Mlp, MlpParams, SingleWorkspace, Workspace};
use super::prioritized::{Priorities, PrioritizedConfig};
use super::replay::{Batch, ReplayBuffer};
use crate::agent::{
    optional_section, ActMode, Agent, LearnReport, Learner, LearnerStats, Percept, RestoreError,
    Transition,
};
use crate::policy::{LearnerKind, PolicyError, PolicyFile, Provenance, ScenarioFacts};
use crate::scenario::Scenario;
use crate::sim::Action;
use faer::Mat;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Most hidden layers a DQN may have.
pub const MAX_HIDDEN_LAYERS: usize = 16;
/// Widest hidden layer a DQN may have (a 4096 x 4096 layer is 64 MB of weights).
pub const MAX_WIDTH: usize = 4096;
/// Most environments a DQN may collect from at once (`envs`).
pub const MAX_ENVS: usize = 256;
/// Longest a DQN decision may hold its action (`decision_interval`), in env steps.
pub const MAX_DECISION_INTERVAL: usize = 1000;

/// DQN settings. Every field has a default; unknown keys are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DqnConfig {
    /// Hidden layer widths (ReLU); input and output sizes come from the scenario.
    pub hidden: Vec<usize>,
    /// Adam step size.
    pub learning_rate: f32,
    /// omega, the discount of eq. 14 (paper: 0.9).
    pub discount: f32,
    /// Transitions per update.
    pub batch_size: usize,
    /// Replay ring capacity, transitions.
    pub buffer_capacity: usize,
    /// Env steps before the first update.
    pub learning_starts: u64,
    /// One update every this many env steps.
    pub train_every: u64,
    /// Hard target sync every this many updates (ignored when `polyak_tau` is set).
    pub target_update_every: u64,
    /// If set, Polyak-average the target after every update: target <- tau online + (1-tau) target.
    pub polyak_tau: Option<f32>,
    /// Double DQN targets (online network picks, target network evaluates).
    pub double_dqn: bool,
    /// `huber` or `mse` (eq. 14 as written).
    pub loss: TdLoss,
    /// Global gradient L2-norm clip.
    pub grad_clip_norm: f32,
    /// Exploration at the start (paper: 0.5).
    pub epsilon_start: f64,
    /// Exploration floor.
    pub epsilon_end: f64,
    /// Env steps over which epsilon falls linearly from start to end.
    pub epsilon_decay_steps: u64,
    /// n of n-step returns: each stored transition carries `sum_k omega^k r_(t+k)` over n steps
    /// and bootstraps with `omega^n` (1: eq. 14 as written). Longer returns carry a capture's
    /// penalty further back than a one-step target can in a 400-step episode.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub n_step: usize,
    /// If set, the Adam step size falls linearly from `learning_rate` to this over
    /// `learning_rate_decay_steps` env steps, so late updates stop undoing what was learned.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learning_rate_end: Option<f32>,
    /// Env steps of the learning-rate decay.
    #[serde(
        default = "default_lr_decay_steps",
        skip_serializing_if = "is_default_lr_decay_steps"
    )]
    pub learning_rate_decay_steps: u64,
    /// Rewards are multiplied by this before they are stored (1: as the game gives them).
    #[serde(default = "unit_scale", skip_serializing_if = "is_unit_scale")]
    pub reward_scale: f32,
    /// A dueling head (see [`QHead`]): the last layer outputs V(s) and one advantage per action.
    #[serde(default, skip_serializing_if = "is_false")]
    pub dueling: bool,
    /// If set, prioritized replay (see [`super::prioritized`]) instead of uniform.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prioritized: Option<PrioritizedConfig>,
    /// Environments the trainer steps together, round-robin (`crate::train::Trainer`): each
    /// round, every environment's epsilon-greedy action comes from one batched forward pass over
    /// their observations; each keeps its own episode and n-step window, and all feed the one
    /// replay buffer. Updates stay at one per `train_every` env steps, counted over all of them.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub envs: usize,
    /// Env steps each decision holds its action for (action repeat): the learner decides at
    /// steps 0, k, 2k, .. of an episode and stores one transition per decision, with the return
    /// `sum_j omega^j r_j` over its k steps and a bootstrap discounted by `omega^k` (per n-step
    /// entry). A drive changes the evader's course over seconds, not one step, so one step's
    /// choice barely moves Q; holding it widens the gap between actions and divides the
    /// decisions to credit by k. A greedy policy holds its choices the same way.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub decision_interval: usize,
    /// If set, the greedy policy (what selection validates, what a policy file holds) is an
    /// exponential moving average of the online network, `avg <- tau online + (1 - tau) avg`
    /// after every update, rather than the online network of the moment, whose greedy
    /// choices swing from one snapshot to the next. Exploration still follows the online network.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy_average: Option<f32>,
}

// Defaults of the settings added after the first policy files: what those files meant. At these
// values they are not written, so settings that do not use them read and write as before.
fn one() -> usize {
    1
}
fn is_one(n: &usize) -> bool {
    *n == 1
}
fn is_default_lr_decay_steps(n: &u64) -> bool {
    *n == default_lr_decay_steps()
}
fn is_unit_scale(x: &f32) -> bool {
    *x == 1.0
}
fn default_lr_decay_steps() -> u64 {
    1_000_000
}
fn unit_scale() -> f32 {
    1.0
}
fn is_false(b: &bool) -> bool {
    !*b
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            hidden: vec![64, 64],
            learning_rate: 5e-4,
            discount: 0.9,
            batch_size: 64,
            buffer_capacity: 100_000,
            learning_starts: 1_000,
            train_every: 4,
            target_update_every: 250,
            polyak_tau: None,
            double_dqn: false,
            loss: TdLoss::Huber,
            grad_clip_norm: 10.0,
            epsilon_start: 0.5,
            epsilon_end: 0.02,
            epsilon_decay_steps: 50_000,
            n_step: 1,
            learning_rate_end: None,
            learning_rate_decay_steps: default_lr_decay_steps(),
            reward_scale: 1.0,
            dueling: false,
            prioritized: None,
            envs: 1,
            decision_interval: 1,
            policy_average: None,
        }
    }
}

/// A DQN setting that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("dqn.{key} {message}")]
pub struct DqnConfigError {
    pub key: &'static str,
    pub message: String,
}

impl DqnConfig {
    /// Checks every value; the error names the key and the value.
    pub fn validate(&self) -> Result<(), DqnConfigError> {
        let bad = |key, message: String| Err(DqnConfigError { key, message });
        if self.hidden.contains(&0) {
            return bad(
                "hidden",
                format!("widths must be >= 1, got {:?}", self.hidden),
            );
        }
        if self.hidden.len() > MAX_HIDDEN_LAYERS || self.hidden.iter().any(|&w| w > MAX_WIDTH) {
            return bad(
                "hidden",
                format!(
                    "must have at most {MAX_HIDDEN_LAYERS} layers of at most {MAX_WIDTH} units, got {:?}",
                    self.hidden
                ),
            );
        }
        if self.buffer_capacity > super::replay::MAX_CAPACITY {
            return bad(
                "buffer_capacity",
                format!(
                    "must be <= {}, got {}",
                    super::replay::MAX_CAPACITY,
                    self.buffer_capacity
                ),
            );
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad(
                "learning_rate",
                format!("must be > 0, got {}", self.learning_rate),
            );
        }
        if !(0.0..=1.0).contains(&self.discount) {
            return bad(
                "discount",
                format!("must be in [0, 1], got {}", self.discount),
            );
        }
        if self.batch_size == 0 {
            return bad("batch_size", "must be >= 1, got 0".into());
        }
        if self.buffer_capacity < self.batch_size {
            return bad(
                "buffer_capacity",
                format!(
                    "must be >= batch_size ({}), got {}",
                    self.batch_size, self.buffer_capacity
                ),
            );
        }
        if self.train_every == 0 {
            return bad("train_every", "must be >= 1, got 0".into());
        }
        if self.target_update_every == 0 {
            return bad("target_update_every", "must be >= 1, got 0".into());
        }
        if let Some(tau) = self.polyak_tau {
            if !(tau > 0.0 && tau <= 1.0) {
                return bad("polyak_tau", format!("must be in (0, 1], got {tau}"));
            }
        }
        if self.grad_clip_norm.is_nan() || self.grad_clip_norm <= 0.0 {
            return bad(
                "grad_clip_norm",
                format!("must be > 0, got {}", self.grad_clip_norm),
            );
        }
        if self.n_step == 0 || self.n_step > 1000 {
            return bad(
                "n_step",
                format!("must be in 1..=1000, got {}", self.n_step),
            );
        }
        if let Some(end) = self.learning_rate_end {
            if !(end.is_finite() && end > 0.0) {
                return bad("learning_rate_end", format!("must be > 0, got {end}"));
            }
        }
        if self.learning_rate_decay_steps == 0 {
            return bad("learning_rate_decay_steps", "must be >= 1, got 0".into());
        }
        if !(self.reward_scale.is_finite() && self.reward_scale > 0.0) {
            return bad(
                "reward_scale",
                format!("must be > 0, got {}", self.reward_scale),
            );
        }
        if let Some((key, message)) = self.prioritized.as_ref().and_then(|p| p.problem()) {
            return bad(key, message);
        }
        if !(1..=MAX_ENVS).contains(&self.envs) {
            return bad(
                "envs",
                format!("must be in 1..={MAX_ENVS}, got {}", self.envs),
            );
        }
        if let Some(tau) = self.policy_average {
            if !(tau > 0.0 && tau <= 1.0) {
                return bad("policy_average", format!("must be in (0, 1], got {tau}"));
            }
        }
        if !(1..=MAX_DECISION_INTERVAL).contains(&self.decision_interval) {
            return bad(
                "decision_interval",
                format!(
                    "must be in 1..={MAX_DECISION_INTERVAL}, got {}",
                    self.decision_interval
                ),
            );
        }
        for (key, v) in [
            ("epsilon_start", self.epsilon_start),
            ("epsilon_end", self.epsilon_end),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(key, format!("must be in [0, 1], got {v}"));
            }
        }
        Ok(())
    }

    /// Layer sizes for an observation of `inputs` numbers.
    pub fn sizes(&self, inputs: usize) -> Vec<usize> {
        let mut sizes = vec![inputs];
        sizes.extend(&self.hidden);
        sizes.push(self.head().outputs(Action::COUNT));
        sizes
    }

    /// The Q-value head these settings ask for.
    pub fn head(&self) -> QHead {
        QHead::new(self.dueling)
    }
}

/// Everything a checkpoint holds.
#[derive(Serialize, Deserialize)]
struct DqnCheckpoint {
    online: MlpParams,
    target: MlpParams,
    adam: Adam,
    replay: ReplayBuffer,
    env_steps: u64,
    updates: u64,
    /// The n-step window in progress (absent from checkpoints of builds without n-step returns,
    /// which always had it empty).
    pending: NStepWindow,
}

/// A checkpoint of a build without n-step returns: [`DqnCheckpoint`] without its last field.
#[derive(Deserialize)]
struct DqnCheckpointV1 {
    online: MlpParams,
    target: MlpParams,
    adam: Adam,
    replay: ReplayBuffer,
    env_steps: u64,
    updates: u64,
}

/// The last up-to-n steps not yet stored: their observations, actions and rewards, oldest
/// first, in buffers sized once.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct NStepWindow {
    obs_dim: usize,
    capacity: usize,
    /// Ring storage: `capacity` observations, actions and rewards.
    obs: Vec<f32>,
    actions: Vec<u32>,
    rewards: Vec<f64>,
    /// Slot of the oldest pending step, and how many are pending.
    head: usize,
    len: usize,
}

impl NStepWindow {
    fn new(n: usize, obs_dim: usize) -> Self {
        NStepWindow {
            obs_dim,
            capacity: n,
            obs: vec![0.0; n * obs_dim],
            actions: vec![0; n],
            rewards: vec![0.0; n],
            head: 0,
            len: 0,
        }
    }

    fn push(&mut self, obs: &[f32], action: u32, reward: f64) {
        debug_assert!(self.len < self.capacity);
        let slot = (self.head + self.len) % self.capacity;
        self.obs[slot * self.obs_dim..(slot + 1) * self.obs_dim].copy_from_slice(obs);
        self.actions[slot] = action;
        self.rewards[slot] = reward;
        self.len += 1;
    }

    /// sum_k omega^k r_k over the pending steps, oldest first.
    fn discounted_return(&self, discount: f64) -> f64 {
        let mut total = 0.0;
        let mut weight = 1.0;
        for k in 0..self.len {
            total += weight * self.rewards[(self.head + k) % self.capacity];
            weight *= discount;
        }
        total
    }

    /// Stores the oldest pending step as `(s_t, a_t, R, s', terminated)` and drops it; returns
    /// the replay slot it went into.
    fn emit_oldest(
        &mut self,
        replay: &mut ReplayBuffer,
        discount: f64,
        next_obs: &[f32],
        terminated: bool,
    ) -> usize {
        let r = self.discounted_return(discount) as f32;
        let slot = self.head;
        let stored = replay.push(
            &self.obs[slot * self.obs_dim..(slot + 1) * self.obs_dim],
            self.actions[slot],
            r,
            next_obs,
            terminated,
        );
        self.head = (self.head + 1) % self.capacity;
        self.len -= 1;
        stored
    }
}

/// The decision an environment is holding (`decision_interval` > 1): the observation it was
/// taken on, its action, and the discounted return of the steps played so far.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct HeldDecision {
    obs: Vec<f32>,
    action: u32,
    /// sum_j omega^j r_j over the `len` steps played under this decision.
    reward: f64,
    len: usize,
}

impl HeldDecision {
    fn new(obs_dim: usize) -> Self {
        HeldDecision {
            obs: vec![0.0; obs_dim],
            ..HeldDecision::default()
        }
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
    config: DqnConfig,
    head: QHead,
    online: Mlp,
    target: Mlp,
    adam: Adam,
    replay: ReplayBuffer,
    // Buffers allocated once: the hot paths below allocate nothing.
    batch: Batch,
    online_ws: Workspace,
    target_ws: Workspace,
    online_next_ws: Workspace,
    single_ws: SingleWorkspace,
    grads: Gradients,
    targets: Vec<f32>,
    d_q: Mat<f32>,
    // The dueling head's Q-values and output gradient (unused by the plain head).
    q_online: Mat<f32>,
    q_target: Mat<f32>,
    q_online_next: Mat<f32>,
    d_output: Mat<f32>,
    output_single: Vec<f32>,
    /// The batched forward pass of [`Learner::act_envs`], one column per environment.
    envs_ws: Workspace,
    /// Each environment's n-step window, environment 0 first.
    pending: Vec<NStepWindow>,
    /// Each environment's decision in progress (used when `decision_interval` > 1).
    held: Vec<HeldDecision>,
    /// The greedy decision held between decision steps when playing (selection, replay).
    greedy_held: Option<Action>,
    /// The moving average of the online network that plays greedily (`policy_average`).
    averaged: Option<Mlp>,
    prioritized: Option<Prioritized>,
    env_steps: u64,
    updates: u64,
}

impl Dqn {
    /// A fresh learner for observations of `inputs` numbers; weights drawn from `seed`.
    pub fn new(config: DqnConfig, inputs: usize, seed: u64) -> Result<Dqn, DqnConfigError> {
        config.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let online = Mlp::new(&config.sizes(inputs), &mut rng).map_err(|e| DqnConfigError {
            key: "hidden",
            message: e.to_string(),
        })?;
        Ok(Dqn::from_network(config, online))
    }

    /// A learner around a given network (its target starts as a copy), for tests and tools.
    pub fn with_network(config: DqnConfig, online: Mlp) -> Result<Dqn, DqnConfigError> {
        config.validate()?;
        Ok(Dqn::from_network(config, online))
    }

    fn from_network(config: DqnConfig, online: Mlp) -> Dqn {
        let inputs = online.n_inputs();
        let b = config.batch_size;
        let mut target = online.clone();
        target.copy_from(&online);
        Dqn {
            adam: Adam::new(
                &online,
                AdamConfig {
                    learning_rate: config.learning_rate,
                    ..AdamConfig::default()
                },
            ),
            replay: ReplayBuffer::new(config.buffer_capacity, inputs),
            batch: Batch::new(inputs, b),
            online_ws: Workspace::new(&online, b),
            target_ws: Workspace::new(&online, b),
            online_next_ws: Workspace::new(&online, b),
            single_ws: SingleWorkspace::new(&online),
            grads: Gradients::new(&online),
            targets: vec![0.0; b],
            d_q: Mat::zeros(Action::COUNT, b),
            q_online: Mat::zeros(Action::COUNT, b),
            q_target: Mat::zeros(Action::COUNT, b),
            q_online_next: Mat::zeros(Action::COUNT, b),
            d_output: Mat::zeros(online.n_outputs(), b),
            output_single: vec![0.0; online.n_outputs()],
            envs_ws: Workspace::new(&online, config.envs),
            head: config.head(),
            pending: vec![NStepWindow::new(config.n_step, inputs); config.envs],
            held: vec![HeldDecision::new(inputs); config.envs],
            greedy_held: None,
            averaged: config.policy_average.map(|_| online.clone()),
            prioritized: config
                .prioritized
                .clone()
                .map(|p| Prioritized::new(p, config.buffer_capacity, b)),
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
        let (mut config, online) = decode_policy(file, scenario, origin)?;
        // Loading keeps the replay buffer small: it holds one batch until it is trained further.
        config.buffer_capacity = config.batch_size;
        Ok(Dqn::from_network(config, online))
    }

    pub fn config(&self) -> &DqnConfig {
        &self.config
    }

    /// The replay buffer (what has been stored, for inspection).
    pub fn replay(&self) -> &ReplayBuffer {
        &self.replay
    }

    /// The online network.
    pub fn network(&self) -> &Mlp {
        &self.online
    }

    /// Q-values of one observation, into `out` (length 5).
    pub fn q_values(&mut self, observation: &[f32], out: &mut [f32]) {
        self.online
            .q_values(observation, &mut self.single_ws, &mut self.output_single);
        self.head.q_single(&self.output_single, out);
    }

    /// Whether a checkpoint's n-step window fits these settings.
    fn check_window(&self, window: &NStepWindow) -> Result<(), RestoreError> {
        if window.capacity != self.config.n_step || window.obs_dim != self.replay.obs_dim() {
            return Err(RestoreError(
                "dqn checkpoint n-step window does not match the settings".into(),
            ));
        }
        // Between steps a window holds fewer than n steps (a full one is stored at once), its
        // ring buffers are sized once, and every action is one of the game's drives.
        let n = window.capacity;
        let sized = window.obs.len() == n * window.obs_dim
            && window.actions.len() == n
            && window.rewards.len() == n;
        if !sized || window.head >= n || window.len >= n {
            return Err(RestoreError(
                "dqn checkpoint n-step window is damaged (its sizes or position)".into(),
            ));
        }
        if window.actions.iter().any(|&a| a as usize >= Action::COUNT) {
            return Err(RestoreError(
                "dqn checkpoint n-step window holds an action outside the game's five".into(),
            ));
        }
        Ok(())
    }

    /// Takes a decoded checkpoint's state, with the n-step windows of environments 1.. and the
    /// priorities the settings call for, after checking that all of it fits these settings.
    fn install(
        &mut self,
        cp: DqnCheckpoint,
        others: Vec<NStepWindow>,
        priorities: Option<Priorities>,
    ) -> Result<(), RestoreError> {
        self.check_window(&cp.pending)?;
        if others.len() + 1 != self.config.envs {
            return Err(RestoreError(format!(
                "dqn checkpoint holds the n-step windows of {} environments, the settings collect from {} (dqn.envs)",
                others.len() + 1,
                self.config.envs
            )));
        }
        for window in &others {
            self.check_window(window)?;
        }
        if let Some(p) = &priorities {
            if p.capacity() != self.replay.capacity() {
                return Err(RestoreError(format!(
                    "dqn checkpoint priorities cover {} slots, the replay buffer has {}",
                    p.capacity(),
                    self.replay.capacity()
                )));
            }
        }
        let online = Mlp::from_params(&cp.online)
            .map_err(|e| RestoreError(format!("dqn checkpoint: {e}")))?;
        if online.sizes() != self.online.sizes() {
            return Err(RestoreError(format!(
                "dqn checkpoint network is {:?}, this run's is {:?}",
                online.sizes(),
                self.online.sizes()
            )));
        }
        let target = Mlp::from_params(&cp.target)
            .map_err(|e| RestoreError(format!("dqn checkpoint: {e}")))?;
        cp.adam
            .check_fits(&online)
            .map_err(|e| RestoreError(format!("dqn checkpoint: {e}")))?;
        if cp.replay.obs_dim() != self.replay.obs_dim()
            || cp.replay.capacity() != self.replay.capacity()
        {
            return Err(RestoreError(
                "dqn checkpoint replay buffer does not match the settings".into(),
            ));
        }
        self.online = online;
        self.target = target;
        self.adam = cp.adam;
        self.replay = cp.replay;
        self.env_steps = cp.env_steps;
        self.updates = cp.updates;
        self.pending.clear();
        self.pending.push(cp.pending);
        self.pending.extend(others);
        if let (Some(per), Some(p)) = (&mut self.prioritized, priorities) {
            per.priorities = p;
        }
        Ok(())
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
        if k == 1 {
            self.pending[env].push(t.observation, t.action.index() as u32, reward);
        } else {
            // A held decision becomes one entry of the window when its k steps are played (or
            // the episode ends first); the window then discounts per decision, by omega^k.
            let held = &mut self.held[env];
            if held.len == 0 {
                held.obs.copy_from_slice(t.observation);
                held.action = t.action.index() as u32;
                held.reward = 0.0;
            }
            held.reward += omega.powi(held.len as i32) * reward;
            held.len += 1;
            let decided = held.len == k || t.terminated;
            if decided {
                self.pending[env].push(&held.obs, held.action, held.reward);
                held.len = 0;
            }
            if t.truncated {
                held.len = 0;
            }
            omega = omega.powi(k as i32);
            if !decided {
                if t.truncated {
                    self.pending[env].len = 0;
                }
                return self.count_step_and_update(rng);
            }
        }
        if t.terminated {
            while self.pending[env].len > 0 {
                let slot = self.pending[env].emit_oldest(
                    &mut self.replay,
                    omega,
                    t.next_observation,
                    true,
                );
                self.on_stored(slot);
            }
        } else if self.pending[env].len == self.config.n_step {
            let slot =
                self.pending[env].emit_oldest(&mut self.replay, omega, t.next_observation, false);
            self.on_stored(slot);
        }
        if t.truncated {
            // Cut off from outside: the steps still pending have no n-step successor to
            // bootstrap from; they are dropped (with n = 1 nothing is pending).
            self.pending[env].len = 0;
        }
        self.count_step_and_update(rng)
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
        let frac = (self.env_steps as f64 / c.epsilon_decay_steps.max(1) as f64).min(1.0);
        c.epsilon_start + frac * (c.epsilon_end - c.epsilon_start)
    }

    /// The Adam step size now: constant, or falling linearly to `learning_rate_end`.
    fn current_learning_rate(&self) -> f32 {
        let c = &self.config;
        match c.learning_rate_end {
            None => c.learning_rate,
            Some(end) => {
                let frac =
                    (self.env_steps as f64 / c.learning_rate_decay_steps as f64).min(1.0) as f32;
                c.learning_rate + frac * (end - c.learning_rate)
            }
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

        // Q_target = r + omega * max_a' Q(s', a'; lambda^-), no bootstrap past `terminated`; with
        // n-step returns r is the n-step return and the bootstrap is discounted by omega^n.
        self.target
            .forward(self.batch.next_obs(), &mut self.target_ws);
        let next_q_target = self
            .head
            .q_batch(self.target_ws.output(), &mut self.q_target);
        let online_next = if self.config.double_dqn {
            self.online
                .forward(self.batch.next_obs(), &mut self.online_next_ws);
            Some(
                self.head
                    .q_batch(self.online_next_ws.output(), &mut self.q_online_next),
            )
        } else {
            None
        };
        td_targets(
            next_q_target,
            online_next,
            self.batch.rewards(),
            self.batch.terminated(),
            self.config.discount.powi(self.config.n_step as i32),
            &mut self.targets,
        );

        // L(theta) and dL/dQ on the taken actions, then backpropagate, clip, and step Adam.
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
        let d_output = match self.head {
            QHead::Plain => self.d_q.as_ref(),
            QHead::Dueling => {
                self.head
                    .backward(self.d_q.as_ref(), self.d_output.as_mut());
                self.d_output.as_ref()
            }
        };
        self.online
            .backward(&mut self.online_ws, d_output, &mut self.grads);
        self.grads.clip_global_norm(self.config.grad_clip_norm);
        self.adam.config.learning_rate = self.current_learning_rate();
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
}

/// The settings and network of a DQN policy file, checked against `scenario`.
fn decode_policy(
    file: &PolicyFile,
    scenario: &Scenario,
    origin: &str,
) -> Result<(DqnConfig, Mlp), PolicyError> {
    file.expect_learner(LearnerKind::Dqn, origin)?;
    file.facts.check(scenario, origin)?;
    let decode = |message: String| PolicyError::Decode {
        path: origin.to_string(),
        message,
    };
    let config: DqnConfig =
        toml::from_str(&file.settings).map_err(|e| decode(e.message().replace('\n', " ")))?;
    let params: MlpParams =
        bincode::deserialize(&file.payload).map_err(|e| decode(e.to_string()))?;
    let online = Mlp::from_params(&params).map_err(|e| decode(e.to_string()))?;
    let outputs = config.head().outputs(Action::COUNT);
    if online.n_inputs() != scenario.observation_size() || online.n_outputs() != outputs {
        return Err(decode(format!(
            "network is {:?}, the scenario and head need {} inputs and {} outputs",
            online.sizes(),
            scenario.observation_size(),
            outputs
        )));
    }
    Ok((config, online))
}

/// A saved DQN policy that only plays: the network and one observation's workspace, without the
/// target network, optimiser state or replay buffer a learner carries. It acts greedily in every
/// mode (a saved policy does not explore).
pub struct GreedyDqn {
    head: QHead,
    /// Env steps each decision holds (the settings' `decision_interval`).
    decision_interval: u64,
    held: Option<Action>,
    online: Mlp,
    single_ws: SingleWorkspace,
    output_single: Vec<f32>,
}

impl GreedyDqn {
    /// The policy in `file`, checked against `scenario`; `origin` names it in errors.
    pub fn from_policy(
        file: &PolicyFile,
        scenario: &Scenario,
        origin: &str,
    ) -> Result<GreedyDqn, PolicyError> {
        let (config, online) = decode_policy(file, scenario, origin)?;
        Ok(GreedyDqn {
            head: config.head(),
            decision_interval: config.decision_interval as u64,
            held: None,
            single_ws: SingleWorkspace::new(&online),
            output_single: vec![0.0; online.n_outputs()],
            online,
        })
    }

    /// Q-values of one observation, into `out` (length 5).
    pub fn q_values(&mut self, observation: &[f32], out: &mut [f32]) {
        self.online
            .q_values(observation, &mut self.single_ws, &mut self.output_single);
        self.head.q_single(&self.output_single, out);
    }
}

/// The greedy action's index: the plain head's argmax over the output as it always was, the
/// dueling head's over the advantages.
fn greedy_action(
    head: QHead,
    online: &Mlp,
    observation: &[f32],
    single_ws: &mut SingleWorkspace,
    output: &mut [f32],
) -> usize {
    match head {
        QHead::Plain => online.argmax(observation, single_ws),
        QHead::Dueling => {
            online.q_values(observation, single_ws, output);
            head.greedy(output)
        }
    }
}

impl Agent for GreedyDqn {
    fn name(&self) -> &str {
        "dqn"
    }

    fn act(&mut self, percept: &Percept<'_>, _mode: ActMode, _rng: &mut dyn RngCore) -> Action {
        // Decisions at steps 0, k, 2k, ..; the action is held in between.
        if let Some(a) = self
            .held
            .filter(|_| u64::from(percept.world.step) % self.decision_interval != 0)
        {
            return a;
        }
        let a = Action::from_index(greedy_action(
            self.head,
            &self.online,
            percept.observation,
            &mut self.single_ws,
            &mut self.output_single,
        ));
        self.held = Some(a);
        a
    }
}

impl Agent for Dqn {
    fn name(&self) -> &str {
        "dqn"
    }

    fn act(&mut self, percept: &Percept<'_>, mode: ActMode, rng: &mut dyn RngCore) -> Action {
        if self.config.decision_interval > 1 {
            match mode {
                // Training holds the decision its transitions are being gathered for.
                ActMode::Explore if self.held[0].len > 0 => {
                    return Action::from_index(self.held[0].action as usize)
                }
                ActMode::Explore => {}
                ActMode::Greedy => {
                    let k = self.config.decision_interval as u64;
                    if let Some(a) = self
                        .greedy_held
                        .filter(|_| u64::from(percept.world.step) % k != 0)
                    {
                        return a;
                    }
                    let a = Action::from_index(self.policy_greedy(percept.observation));
                    self.greedy_held = Some(a);
                    return a;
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

impl Learner for Dqn {
    fn policy(&self, facts: ScenarioFacts, provenance: Provenance) -> PolicyFile {
        PolicyFile {
            learner: LearnerKind::Dqn,
            settings: toml::to_string(&self.config).expect("settings serialize"),
            facts,
            provenance,
            payload: bincode::serialize(
                &self.averaged.as_ref().unwrap_or(&self.online).to_params(),
            )
            .expect("weights serialize"),
        }
    }

    fn checkpoint(&self) -> Vec<u8> {
        let cp = DqnCheckpoint {
            online: self.online.to_params(),
            target: self.target.to_params(),
            adam: self.adam.clone(),
            replay: self.replay.clone(),
            env_steps: self.env_steps,
            updates: self.updates,
            pending: self.pending[0].clone(),
        };
        let mut bytes = bincode::serialize(&cp).expect("checkpoint serializes");
        // Prioritized replay's tree, then the other environments' n-step windows, follow the
        // checkpoint, so uniform runs of one environment write what they did.
        if let Some(per) = &self.prioritized {
            bincode::serialize_into(&mut bytes, &per.priorities).expect("priorities serialize");
        }
        if self.pending.len() > 1 {
            bincode::serialize_into(&mut bytes, &self.pending[1..]).expect("windows serialize");
        }
        if self.config.decision_interval > 1 {
            bincode::serialize_into(&mut bytes, &self.held).expect("decisions serialize");
        }
        if let Some(avg) = &self.averaged {
            bincode::serialize_into(&mut bytes, &avg.to_params()).expect("average serializes");
        }
        bytes
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), RestoreError> {
        let mut rest = bytes;
        let cp: DqnCheckpoint = match bincode::deserialize_from(&mut rest) {
            Ok(cp) => cp,
            Err(e) => match bincode::deserialize::<DqnCheckpointV1>(bytes) {
                // Builds without n-step returns had neither prioritized replay nor several
                // environments.
                Ok(v1) if self.prioritized.is_none() && self.config.envs == 1 => {
                    rest = &[];
                    DqnCheckpoint {
                        online: v1.online,
                        target: v1.target,
                        adam: v1.adam,
                        replay: v1.replay,
                        env_steps: v1.env_steps,
                        updates: v1.updates,
                        pending: NStepWindow::new(self.config.n_step, self.replay.obs_dim()),
                    }
                }
                _ => return Err(RestoreError(format!("dqn checkpoint does not decode: {e}"))),
            },
        };
        let priorities = optional_section(
            &mut rest,
            self.prioritized.is_some(),
            "dqn",
            "prioritized-replay state that decodes",
        )?;
        let others: Vec<NStepWindow> = optional_section(
            &mut rest,
            self.config.envs > 1,
            "dqn",
            &format!(
                "n-step windows of other environments that decode (dqn.envs = {})",
                self.config.envs
            ),
        )?
        .unwrap_or_default();
        let held: Vec<HeldDecision> = optional_section(
            &mut rest,
            self.config.decision_interval > 1,
            "dqn",
            &format!(
                "held decisions that decode (dqn.decision_interval = {})",
                self.config.decision_interval
            ),
        )?
        .unwrap_or_default();
        let averaged: Option<MlpParams> = optional_section(
            &mut rest,
            self.averaged.is_some(),
            "dqn",
            "averaged policy network that decodes (dqn.policy_average)",
        )?;
        let averaged = match averaged {
            None => None,
            Some(params) => {
                let avg = Mlp::from_params(&params)
                    .map_err(|e| RestoreError(format!("dqn checkpoint: {e}")))?;
                if avg.sizes() != self.online.sizes() {
                    return Err(RestoreError(format!(
                        "dqn checkpoint averaged network is {:?}, this run's is {:?}",
                        avg.sizes(),
                        self.online.sizes()
                    )));
                }
                Some(avg)
            }
        };
        if !rest.is_empty() {
            // A prioritized run, one of several environments, of held decisions or of an
            // averaged policy, restored into settings without.
            return Err(RestoreError(
                "dqn checkpoint holds state these settings do not use (prioritized replay, dqn.envs > 1, dqn.decision_interval > 1 or dqn.policy_average)".into(),
            ));
        }
        if self.config.decision_interval > 1 {
            let obs_dim = self.replay.obs_dim();
            let fits = held.len() == self.config.envs
                && held.iter().all(|h| {
                    h.obs.len() == obs_dim
                        && h.len < self.config.decision_interval
                        && (h.action as usize) < Action::COUNT
                        && h.reward.is_finite()
                });
            if !fits {
                return Err(RestoreError(
                    "dqn checkpoint held decisions are damaged or do not match the settings".into(),
                ));
            }
        }
        self.install(cp, others, priorities)?;
        if self.config.decision_interval > 1 {
            self.held = held;
        }
        if averaged.is_some() {
            self.averaged = averaged;
        }
        Ok(())
    }

    fn stats(&self) -> LearnerStats {
        LearnerStats {
            epsilon: self.current_epsilon(),
            updates: self.updates,
            coverage: None,
        }
    }

    fn envs(&self) -> usize {
        self.config.envs
    }

    fn act_envs(&mut self, observations: &[f32], actions: &mut [Action], rng: &mut dyn RngCore) {
        // One forward pass over every environment's observation (one per column, as the
        // training batches are), then each environment's epsilon-greedy draw in turn, the same
        // draws `act` makes for one.
        let inputs = self.online.n_inputs();
        let envs = actions.len();
        let input = faer::MatRef::from_column_major_slice(observations, inputs, envs);
        self.online.forward(input, &mut self.envs_ws);
        let epsilon = self.current_epsilon();
        let raw = self.envs_ws.output();
        for (j, action) in actions.iter_mut().enumerate() {
            if self.held[j].len > 0 {
                *action = Action::from_index(self.held[j].action as usize);
                continue;
            }
            *action = if rng.random::<f64>() < epsilon {
                Action::from_index(rng.random_range(0..Action::COUNT))
            } else {
                let column = raw.col(j).try_as_col_major().expect("unit row stride");
                Action::from_index(self.head.greedy(column.as_slice()))
            };
        }
    }

    fn learn_env(
        &mut self,
        env: usize,
        transition: &Transition<'_>,
        rng: &mut dyn RngCore,
    ) -> LearnReport {
        self.learn_in(env, transition, rng)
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
    /// relative 1e-5 that `mlp.rs` states for the two paths, and the actions are compared
    /// wherever the two best Q-values are further apart than that (every row here).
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
