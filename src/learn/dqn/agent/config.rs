//! The DQN's settings (the `[dqn]` table of a config file, a policy file's settings), their
//! defaults, and their checked form: a learner is only ever built from [`DqnSettings`], which
//! [`DqnConfig::check`] alone makes.

use super::super::guide::GuideConfig;
use super::super::head::QHead;
use super::super::loss::TdLoss;
use super::super::munchausen::MunchausenConfig;
use super::super::prioritized::PrioritizedConfig;
use super::super::quantile::QuantileConfig;
use crate::learn::held::MAX_DECISION_INTERVAL;
use crate::learn::nn::{MAX_HIDDEN_LAYERS, MAX_WIDTH};
use crate::sim::Action;
use serde::{Deserialize, Serialize};

/// Most environments a DQN may collect from at once (`envs`).
pub const MAX_ENVS: usize = 256;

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
    /// (n held decisions, discounted per decision by `omega^k`, with `decision_interval` k > 1)
    /// and bootstraps with `omega^(n k)` (1: eq. 14 as written). Longer returns carry a capture's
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
    /// Environments the trainer steps together, round-robin (`crate::learn::train::Trainer`): each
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
    /// The online, target and averaged networks are the LayerNorm network PQN trains
    /// ([`crate::learn::nn::norm_mlp`]: a per-sample normalisation with a gain and a shift per
    /// unit after every hidden layer, then ReLU), the gains and shifts stepped by an Adam of their
    /// own. The normalisation bounds each layer's activations whatever the observation's scale
    /// or the bootstrapped targets' drift, which is what lets PQN train without a target network;
    /// here it is measured on top of one (`docs/study.md`, "LayerNorm in the DQN").
    #[serde(default, skip_serializing_if = "is_false")]
    pub layer_norm: bool,
    /// If set, Munchausen targets ([`super::super::munchausen`]): the target network's soft
    /// value in place of eq. 14's max, and a bonus for the action taken by its log-policy.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub munchausen: Option<MunchausenConfig>,
    /// If set, quantile targets ([`super::super::quantile`], QR-DQN): the network outputs
    /// `count` quantiles of the return per action, Q is their mean, and eq. 14's squared error
    /// becomes the quantile Huber loss against the target network's quantiles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quantile: Option<QuantileConfig>,
    /// If set, the margin loss towards a guide network's choices ([`super::super::guide`]),
    /// beside eq. 14's; the guide is the policy file `evasion train --guide` names.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guide: Option<GuideConfig>,
}

// Defaults of the optional settings: a policy file that does not name one means this value, and
// at this value it is not written, so the settings of format v1 files read and write unchanged.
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
            layer_norm: false,
            munchausen: None,
            quantile: None,
            guide: None,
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

/// [`DqnConfig`] checked: every value in range. Read through `Deref`.
#[derive(Debug, Clone, PartialEq)]
pub struct DqnSettings(DqnConfig);

impl std::ops::Deref for DqnSettings {
    type Target = DqnConfig;
    fn deref(&self) -> &DqnConfig {
        &self.0
    }
}

impl DqnSettings {
    /// Parses and checks a policy file's settings text. A distilled network's file
    /// (`learn::distill`) records how it was trained under `[distill]`: not a DQN setting, so
    /// not read here.
    pub fn from_toml(text: &str) -> Result<DqnSettings, String> {
        let message = |e: toml::de::Error| e.message().replace('\n', " ");
        let mut table: toml::Table = toml::from_str(text).map_err(message)?;
        table.remove("distill");
        let config: DqnConfig = table.try_into().map_err(message)?;
        config.check().map_err(|e| e.to_string())
    }

    /// The settings as given.
    pub fn config(&self) -> &DqnConfig {
        &self.0
    }
}

impl DqnConfig {
    /// Checks every value and yields the settings a learner is built from; the error names the
    /// key and the value.
    pub fn check(&self) -> Result<DqnSettings, DqnConfigError> {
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
        if self.layer_norm && (self.hidden.is_empty() || self.hidden.contains(&1)) {
            // A LayerNorm over one unit outputs its shift whatever the input (x = 0), and with no
            // hidden layer there is nothing to normalise: the option would be silently inert.
            return bad(
                "hidden",
                format!(
                    "with layer_norm = true must have at least one layer, each of >= 2 units, got {:?}",
                    self.hidden
                ),
            );
        }
        if self.buffer_capacity > super::super::replay::MAX_CAPACITY {
            return bad(
                "buffer_capacity",
                format!(
                    "must be <= {}, got {}",
                    super::super::replay::MAX_CAPACITY,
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
        if let Some((key, message)) = self.munchausen.as_ref().and_then(|m| m.problem()) {
            return bad(key, message);
        }
        if self.munchausen.is_some() && self.double_dqn {
            // Munchausen's bootstrap is the target policy's soft value: no action is picked, so
            // there is nothing for Double DQN's online network to pick.
            return bad(
                "double_dqn",
                "cannot be combined with dqn.munchausen (its bootstrap picks no action)".into(),
            );
        }
        if let Some(quantile) = &self.quantile {
            if let Some((key, message)) = quantile.problem() {
                return bad(key, message);
            }
            // The quantile loss is written on the quantiles of the taken action: a dueling split,
            // Munchausen's soft bootstrap and a priority from one TD error have no meaning there.
            for (key, on) in [
                ("dueling", self.dueling),
                ("munchausen", self.munchausen.is_some()),
                ("prioritized", self.prioritized.is_some()),
            ] {
                if on {
                    return bad(key, "cannot be combined with dqn.quantile".into());
                }
            }
        }
        if let Some(guide) = &self.guide {
            if let Some((key, message)) = guide.problem() {
                return bad(key, message);
            }
            // The margin is written on Q; a dueling head's Q is a combination the margin's
            // gradient would have to be mapped through, which nothing here needs.
            if self.dueling {
                return bad("dueling", "cannot be combined with dqn.guide".into());
            }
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
        Ok(DqnSettings(self.clone()))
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
        QHead::new(self.dueling, self.quantile.as_ref().map(|q| q.count))
    }
}
