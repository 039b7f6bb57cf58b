//! Scenarios: every number that defines one game, read from TOML and validated once.
//!
//! This module sits below the game and depends on nothing else in the crate. A scenario file is
//! deserialized with `deny_unknown_fields` into a [`ScenarioSpec`] (the file form: every field
//! public, free to edit), and [`ScenarioSpec::check`] turns it into a [`Scenario`], the only type
//! the game accepts: every value has been checked once, so nothing invalid reaches the simulator.
//! The shipped scenarios under `data/scenarios/` are embedded in the binary, so they work from any
//! directory.

use serde::{Deserialize, Serialize};
use std::ops::{Deref, RangeInclusive};
use std::path::Path;

/// Most pursuers a game can hold; fixed so the simulator's state lives in arrays, not on the heap.
pub const MAX_PURSUERS: usize = 8;

/// The pursuer counts a game accepts, from a scenario file or a `--pursuers` override alike.
pub const PURSUER_RANGE: RangeInclusive<usize> = 1..=MAX_PURSUERS;

/// The shipped scenarios, embedded at build time: (name, TOML text).
pub const BUILTIN: &[(&str, &str)] = &[
    (
        "paper-slow",
        include_str!("../data/scenarios/paper-slow.toml"),
    ),
    (
        "paper-fast",
        include_str!("../data/scenarios/paper-fast.toml"),
    ),
    ("slow-3", include_str!("../data/scenarios/slow-3.toml")),
    ("slow-4", include_str!("../data/scenarios/slow-4.toml")),
    ("fast-3", include_str!("../data/scenarios/fast-3.toml")),
    ("fast-4", include_str!("../data/scenarios/fast-4.toml")),
    (
        "robot-slow-3",
        include_str!("../data/scenarios/robot-slow-3.toml"),
    ),
    (
        "robot-slow-4",
        include_str!("../data/scenarios/robot-slow-4.toml"),
    ),
    (
        "robot-fast-3",
        include_str!("../data/scenarios/robot-fast-3.toml"),
    ),
    (
        "robot-fast-4",
        include_str!("../data/scenarios/robot-fast-4.toml"),
    ),
];

/// The scenario the dashboard and examples use when none is named.
pub const DEFAULT_SCENARIO: &str = "slow-3";

/// Why a scenario could not be loaded. Each message is one line naming the problem.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("unknown scenario `{0}` (built-in: {list}; or give a path to a .toml file)", list = builtin_names().join(", "))]
    Unknown(String),
    #[error("cannot read scenario file {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("scenario {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("scenario {origin}: {key} {message}")]
    Invalid {
        origin: String,
        key: &'static str,
        message: String,
    },
}

/// Names of the built-in scenarios, in shipping order.
pub fn builtin_names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _)| *n).collect()
}

/// Which success rule the game uses (paper §IV-A and §IV-B).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Regime {
    /// Slower evader: success is no capture until the horizon (Definition 1).
    Slow,
    /// Faster evader: success is, after a minimum play time, being farther from every pursuer than at
    /// the start; capture or reaching the horizon first is a failure.
    Fast,
}

impl Regime {
    pub fn as_str(self) -> &'static str {
        match self {
            Regime::Slow => "slow",
            Regime::Fast => "fast",
        }
    }
}

/// The pursuers' cooperative (or not) strategy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StrategyKind {
    /// Every pursuer heads straight for the evader.
    Pure,
    /// Every pursuer heads for the evader's predicted position.
    Intercept,
    /// Pursuers take evenly spread angular slots around the evader and close in.
    Encircle,
    /// Pursuers bordering the evader's Voronoi cell head for its centroid; the others head for the evader.
    Voronoi,
}

impl StrategyKind {
    pub fn as_str(self) -> &'static str {
        match self {
            StrategyKind::Pure => "pure",
            StrategyKind::Intercept => "intercept",
            StrategyKind::Encircle => "encircle",
            StrategyKind::Voronoi => "voronoi",
        }
    }
}

/// How the evader's five actions map to drive directions (eq. 20).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ActionFrame {
    /// E1 = +y, E2 = -y, E3 = -x, E4 = +x.
    #[default]
    World,
    /// E1 along the current velocity, E2 against it, E3 to its left, E4 to its right.
    Body,
}

/// How the agents move (README, "Robots").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DynamicsKind {
    /// The paper's point mass (eqs. 2, 15, 16).
    #[default]
    PointMass,
    /// Disc-shaped differential-drive robots on a rigid-body engine, set by the `[robot]` table.
    DiffDrive,
}

impl DynamicsKind {
    pub fn as_str(self) -> &'static str {
        match self {
            DynamicsKind::PointMass => "point-mass",
            DynamicsKind::DiffDrive => "diff-drive",
        }
    }

    /// Whether this is the point mass (the default, left out when a scenario is written).
    pub fn is_point_mass(&self) -> bool {
        *self == DynamicsKind::PointMass
    }
}

/// Which observation vector the learners see (eqs. 17-19 and our variant).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ObservationLayout {
    /// `[S_e, S_p^1 .. S_p^n]`: 4(n+1) numbers, positions / L, velocities / v_max (eq. 19).
    #[default]
    Paper,
    /// Evader-centred: evader velocity, four wall distances, then each pursuer's relative position and
    /// velocity, nearest first: 6 + 4n numbers.
    Relative,
}

impl ObservationLayout {
    pub fn as_str(self) -> &'static str {
        match self {
            ObservationLayout::Paper => "paper",
            ObservationLayout::Relative => "relative",
        }
    }
}

/// The arena `[-L, L]^2`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArenaConfig {
    /// L, metres: the arena is the square [-L, L]^2 (paper: 1500).
    pub half_width: f64,
}

/// Time step and horizon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeConfig {
    /// dt, seconds per step (not given by the paper).
    pub dt: f64,
    /// T, seconds: the finite evasion horizon (paper: 400).
    pub horizon: f64,
    /// t_min, seconds: fast regime only, play before the escape rule may fire.
    #[serde(default)]
    pub min_play: f64,
}

/// Point-mass dynamics (eqs. 2, 15, 16 with linear drag).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsConfig {
    /// m, kg (paper: 3.8).
    pub mass: f64,
    /// g, m/s^2 (paper: 9.8): drive accelerations are multiples of it.
    pub gravity: f64,
    /// k_d, kg/s: linear air-resistance coefficient (paper: 0.127).
    pub drag: f64,
    /// Evader drive acceleration as a multiple of g (not given by the paper).
    pub evader_thrust_ratio: f64,
    /// Pursuer drive acceleration as a multiple of g (not given by the paper).
    pub pursuer_thrust_ratio: f64,
    /// v_e,max, m/s (eq. 2; not given by the paper).
    pub evader_max_speed: f64,
    /// v_p,max, m/s (eq. 2; not given by the paper).
    pub pursuer_max_speed: f64,
    /// World-frame or body-frame evader actions.
    #[serde(default)]
    pub action_frame: ActionFrame,
    /// Point masses (default) or differential-drive robots (then `[robot]` is required). A robot's
    /// wheel-speed limit is its role's max speed, its wheel acceleration limit and its sideways
    /// grip its role's drive acceleration (thrust ratio x g).
    #[serde(default, skip_serializing_if = "DynamicsKind::is_point_mass")]
    pub dynamics: DynamicsKind,
}

/// The robots' bodies, for `physics.dynamics = "diff-drive"` (README, "Robots").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Radius of every robot's disc, metres.
    pub body_radius: f64,
    /// Distance between the two wheels, metres (at most the body's diameter).
    pub wheel_base: f64,
    /// Mass of every robot, kg; the disc's moment of inertia is m r^2 / 2.
    pub mass: f64,
    /// Largest turn rate, rad/s (at speed the sideways grip limits it further).
    pub max_turn_rate: f64,
    /// Physics substep, seconds; `time.dt` must be a whole number of substeps.
    pub substep: f64,
}

/// Capture and start placement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaptureConfig {
    /// c, metres: capture when any pursuer comes this close (eqs. 3-4; not given by the paper).
    pub radius: f64,
    /// Smallest evader-pursuer distance at the start, metres, so no episode begins captured.
    pub min_start_separation: f64,
}

/// The weights one reward phase uses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseWeights {
    /// theta_1..theta_5 of eq. 31, in its order: r_g (r_a), r_v, r_c, r_ce, r_su.
    pub theta: [f64; 5],
    /// Weight of the fast regime's dense mobility reward r_m (0 in the slow regime).
    #[serde(default)]
    pub mobility: f64,
}

/// The phase of the dense-to-sparse reward schedule (contribution iii).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    Dense,
    Sparse,
}

impl Phase {
    pub fn as_str(self) -> &'static str {
        match self {
            Phase::Dense => "dense",
            Phase::Sparse => "sparse",
        }
    }
}

/// When the reward schedule leaves the dense phase.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SwitchRule {
    /// Stay dense for the whole run.
    DenseOnly,
    /// Start, and stay, sparse.
    SparseOnly,
    /// Switch after a fixed number of episodes.
    AfterEpisodes { episodes: u32 },
    /// Switch once the rolling completion rate (episodes not captured) over `window` episodes
    /// reaches `threshold`, or after `max_dense_episodes` at the latest.
    Adaptive {
        window: u32,
        threshold: f64,
        max_dense_episodes: u32,
    },
}

impl SwitchRule {
    /// The phase a run starts in: sparse for `sparse-only`, dense otherwise.
    pub fn first_phase(self) -> Phase {
        match self {
            SwitchRule::SparseOnly => Phase::Sparse,
            _ => Phase::Dense,
        }
    }
}

/// The dense-to-sparse schedule's settings. In a file the rule is a name plus flat keys for its
/// parameters (`rule = "adaptive"`, `window = 50`, ...); in memory it is one [`SwitchRule`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "ScheduleFile", into = "ScheduleFile")]
pub struct ScheduleConfig {
    /// When the schedule leaves the dense phase.
    pub rule: SwitchRule,
    /// Weights (theta_1..theta_5 of eq. 31, and the mobility weight) in the dense phase.
    pub dense: PhaseWeights,
    /// Weights in the sparse phase.
    pub sparse: PhaseWeights,
}

impl ScheduleConfig {
    /// The weights of `phase`.
    pub fn weights(&self, phase: Phase) -> PhaseWeights {
        match phase {
            Phase::Dense => self.dense,
            Phase::Sparse => self.sparse,
        }
    }

    /// The weights a run starts with.
    pub fn first_weights(&self) -> PhaseWeights {
        self.weights(self.rule.first_phase())
    }
}

/// `[reward.schedule]` as written in a file: the rule's name and the parameters of every rule
/// (those of the other rules are ignored, and written back at their defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScheduleFile {
    /// `adaptive`, `after-episodes`, `dense-only` or `sparse-only`.
    rule: ScheduleRuleKind,
    /// after-episodes: switch after this many episodes.
    #[serde(default = "default_switch_episodes")]
    switch_episodes: u32,
    /// adaptive: switch once the rolling completion rate (episodes not captured) reaches this.
    #[serde(default = "default_completion_threshold")]
    completion_threshold: f64,
    /// adaptive: the rolling window, episodes.
    #[serde(default = "default_window")]
    window: u32,
    /// adaptive: switch anyway after this many dense episodes.
    #[serde(default = "default_max_dense_episodes")]
    max_dense_episodes: u32,
    dense: PhaseWeights,
    sparse: PhaseWeights,
}

fn default_switch_episodes() -> u32 {
    200
}
fn default_completion_threshold() -> f64 {
    0.5
}
fn default_window() -> u32 {
    50
}
fn default_max_dense_episodes() -> u32 {
    400
}

/// The schedule's switch rule by name, as written in a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum ScheduleRuleKind {
    Adaptive,
    AfterEpisodes,
    DenseOnly,
    SparseOnly,
}

impl From<ScheduleFile> for ScheduleConfig {
    fn from(f: ScheduleFile) -> Self {
        let rule = match f.rule {
            ScheduleRuleKind::DenseOnly => SwitchRule::DenseOnly,
            ScheduleRuleKind::SparseOnly => SwitchRule::SparseOnly,
            ScheduleRuleKind::AfterEpisodes => SwitchRule::AfterEpisodes {
                episodes: f.switch_episodes,
            },
            ScheduleRuleKind::Adaptive => SwitchRule::Adaptive {
                window: f.window,
                threshold: f.completion_threshold,
                max_dense_episodes: f.max_dense_episodes,
            },
        };
        ScheduleConfig {
            rule,
            dense: f.dense,
            sparse: f.sparse,
        }
    }
}

impl From<ScheduleConfig> for ScheduleFile {
    fn from(c: ScheduleConfig) -> Self {
        let mut f = ScheduleFile {
            rule: ScheduleRuleKind::DenseOnly,
            switch_episodes: default_switch_episodes(),
            completion_threshold: default_completion_threshold(),
            window: default_window(),
            max_dense_episodes: default_max_dense_episodes(),
            dense: c.dense,
            sparse: c.sparse,
        };
        match c.rule {
            SwitchRule::DenseOnly => {}
            SwitchRule::SparseOnly => f.rule = ScheduleRuleKind::SparseOnly,
            SwitchRule::AfterEpisodes { episodes } => {
                f.rule = ScheduleRuleKind::AfterEpisodes;
                f.switch_episodes = episodes;
            }
            SwitchRule::Adaptive {
                window,
                threshold,
                max_dense_episodes,
            } => {
                f.rule = ScheduleRuleKind::Adaptive;
                f.window = window;
                f.completion_threshold = threshold;
                f.max_dense_episodes = max_dense_episodes;
            }
        }
        f
    }
}

/// How the two potential terms turn potentials into rewards.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Shaping {
    /// The paper's difference `-(U(s') - U(s))` (eqs. 23, 26).
    #[default]
    Difference,
    /// Potential-based shaping `gamma*Phi(s') - Phi(s)` with `Phi = -U` and `Phi = 0` at episode end
    /// (Ng, Harada, Russell 1999), which leaves the optimal policy unchanged.
    PotentialBased,
}

/// Reward constants (eqs. 21-31).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardConfig {
    /// rho_0, metres: the pursuers' radius of influence (paper: 15).
    pub influence_radius: f64,
    /// delta: position-potential coefficient (eq. 22; not given).
    pub position_gain: f64,
    /// beta: velocity-potential coefficient (eq. 24; not given).
    pub velocity_gain: f64,
    /// w: surrounded reward magnitude (eq. 30; not given).
    pub surround_weight: f64,
    /// c_1: sparse penalty on failure (eq. 21; not given).
    pub fail_penalty: f64,
    /// c_2: sparse bonus on success (eq. 21; not given).
    pub success_bonus: f64,
    /// d: per-step bias (eq. 31); absent means the paper's 1.5/n.
    #[serde(default)]
    pub bias: Option<f64>,
    /// Difference (paper) or potential-based shaping of r_g and r_v.
    #[serde(default)]
    pub shaping: Shaping,
    /// gamma of the potential-based variant (paper discount 0.9).
    #[serde(default = "default_shaping_discount")]
    pub shaping_discount: f64,
    /// The dense-to-sparse schedule (contribution iii).
    pub schedule: ScheduleConfig,
}

fn default_shaping_discount() -> f64 {
    0.9
}

/// The observation the learners see.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ObservationConfig {
    /// `paper` (eq. 19) or `relative`.
    #[serde(default)]
    pub layout: ObservationLayout,
    /// Append the remaining fraction of the horizon, 1 - t/T (eq. 19 carries no time).
    #[serde(default)]
    pub time_aware: bool,
    /// Append, for each pursuer (in the layout's order), how much farther it is than at the
    /// start, (rho_i - rho_i(0)) / 2L: what the fast regime's success rule compares.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub start_margin: bool,
}

/// One game as written in a file: arena, agents, pursuers' strategy, success rule and reward.
/// Edit it freely, then [`ScenarioSpec::check`] it into the [`Scenario`] a game is built from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// Short name, used in run folders and reports.
    pub name: String,
    /// One sentence on what the scenario is for.
    #[serde(default)]
    pub description: String,
    /// Slow or fast evader, which fixes the success rule.
    pub regime: Regime,
    /// n: number of pursuers, in [`PURSUER_RANGE`].
    pub pursuers: usize,
    /// The pursuers' strategy.
    pub strategy: StrategyKind,
    pub arena: ArenaConfig,
    pub time: TimeConfig,
    pub physics: PhysicsConfig,
    pub capture: CaptureConfig,
    pub reward: RewardConfig,
    #[serde(default)]
    pub observation: ObservationConfig,
    /// The robots' bodies; required by, and only allowed with, `physics.dynamics = "diff-drive"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<RobotConfig>,
}

/// A checked scenario: the only form the game accepts. Read its fields through `Deref` to
/// [`ScenarioSpec`]; to change one, take [`Scenario::to_spec`], edit, and check again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ScenarioSpec", into = "ScenarioSpec")]
pub struct Scenario {
    spec: ScenarioSpec,
}

impl Deref for Scenario {
    type Target = ScenarioSpec;
    fn deref(&self) -> &ScenarioSpec {
        &self.spec
    }
}

impl From<Scenario> for ScenarioSpec {
    fn from(s: Scenario) -> Self {
        s.spec
    }
}

/// Deserializing a whole [`Scenario`] (inside a run's `config.toml`) checks it too.
impl TryFrom<ScenarioSpec> for Scenario {
    type Error = ScenarioError;
    fn try_from(spec: ScenarioSpec) -> Result<Self, ScenarioError> {
        let origin = spec.name.clone();
        spec.check(&origin)
    }
}

impl ScenarioSpec {
    /// Checks every value once and yields the game's [`Scenario`]; the error names the key and
    /// the bad value, and `origin` the source.
    pub fn check(self, origin: &str) -> Result<Scenario, ScenarioError> {
        self.validate(origin)?;
        Ok(Scenario { spec: self })
    }

    /// Checks every value; the error names the key and the bad value.
    fn validate(&self, origin: &str) -> Result<(), ScenarioError> {
        let bad = |key: &'static str, message: String| ScenarioError::Invalid {
            origin: origin.to_string(),
            key,
            message,
        };
        let positive = |key: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(key, format!("must be > 0, got {v}")))
            }
        };
        let non_negative = |key: &'static str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(bad(key, format!("must be >= 0, got {v}")))
            }
        };
        if self.name.trim().is_empty() {
            return Err(bad("name", "must not be empty".into()));
        }
        if !PURSUER_RANGE.contains(&self.pursuers) {
            return Err(bad(
                "pursuers",
                format!(
                    "must be in {}..={}, got {}",
                    PURSUER_RANGE.start(),
                    PURSUER_RANGE.end(),
                    self.pursuers
                ),
            ));
        }
        positive("arena.half_width", self.arena.half_width)?;
        positive("time.dt", self.time.dt)?;
        positive("time.horizon", self.time.horizon)?;
        non_negative("time.min_play", self.time.min_play)?;
        if self.time.dt > self.time.horizon {
            return Err(bad(
                "time.dt",
                format!(
                    "must not exceed time.horizon ({}), got {}",
                    self.time.horizon, self.time.dt
                ),
            ));
        }
        if self.time.min_play >= self.time.horizon {
            return Err(bad(
                "time.min_play",
                format!(
                    "must be < time.horizon ({}), got {}",
                    self.time.horizon, self.time.min_play
                ),
            ));
        }
        let p = &self.physics;
        positive("physics.mass", p.mass)?;
        positive("physics.gravity", p.gravity)?;
        non_negative("physics.drag", p.drag)?;
        positive("physics.evader_thrust_ratio", p.evader_thrust_ratio)?;
        positive("physics.pursuer_thrust_ratio", p.pursuer_thrust_ratio)?;
        positive("physics.evader_max_speed", p.evader_max_speed)?;
        positive("physics.pursuer_max_speed", p.pursuer_max_speed)?;
        positive("capture.radius", self.capture.radius)?;
        self.validate_robot(origin)?;
        non_negative(
            "capture.min_start_separation",
            self.capture.min_start_separation,
        )?;
        if self.capture.min_start_separation <= self.capture.radius {
            return Err(bad(
                "capture.min_start_separation",
                format!(
                    "must exceed capture.radius ({}) so no episode starts captured, got {}",
                    self.capture.radius, self.capture.min_start_separation
                ),
            ));
        }
        if self.capture.min_start_separation >= self.arena.half_width {
            return Err(bad(
                "capture.min_start_separation",
                format!(
                    "must be < arena.half_width ({}), got {}",
                    self.arena.half_width, self.capture.min_start_separation
                ),
            ));
        }
        let r = &self.reward;
        positive("reward.influence_radius", r.influence_radius)?;
        non_negative("reward.position_gain", r.position_gain)?;
        non_negative("reward.velocity_gain", r.velocity_gain)?;
        non_negative("reward.surround_weight", r.surround_weight)?;
        non_negative("reward.fail_penalty", r.fail_penalty)?;
        non_negative("reward.success_bonus", r.success_bonus)?;
        if let Some(d) = r.bias {
            if !d.is_finite() {
                return Err(bad("reward.bias", format!("must be finite, got {d}")));
            }
        }
        if !(0.0..=1.0).contains(&r.shaping_discount) {
            return Err(bad(
                "reward.shaping_discount",
                format!("must be in [0, 1], got {}", r.shaping_discount),
            ));
        }
        let s = &r.schedule;
        if let SwitchRule::Adaptive {
            window, threshold, ..
        } = s.rule
        {
            if !(0.0..=1.0).contains(&threshold) {
                return Err(bad(
                    "reward.schedule.completion_threshold",
                    format!("must be in [0, 1], got {threshold}"),
                ));
            }
            if window == 0 {
                return Err(bad("reward.schedule.window", "must be >= 1, got 0".into()));
            }
        }
        for (key, w) in [
            ("reward.schedule.dense", &s.dense),
            ("reward.schedule.sparse", &s.sparse),
        ] {
            if let Some(v) = w.theta.iter().chain([&w.mobility]).find(|v| !v.is_finite()) {
                return Err(bad(key, format!("weights must be finite, got {v}")));
            }
        }
        Ok(())
    }

    /// Checks the `[robot]` table against `physics.dynamics`, the clock and the capture radius.
    fn validate_robot(&self, origin: &str) -> Result<(), ScenarioError> {
        let bad = |key: &'static str, message: String| ScenarioError::Invalid {
            origin: origin.to_string(),
            key,
            message,
        };
        let robot =
            match (self.physics.dynamics, &self.robot) {
                (DynamicsKind::PointMass, None) => return Ok(()),
                (DynamicsKind::PointMass, Some(_)) => return Err(bad(
                    "robot",
                    "is only allowed with physics.dynamics = \"diff-drive\", got \"point-mass\""
                        .into(),
                )),
                (DynamicsKind::DiffDrive, None) => {
                    return Err(bad(
                        "robot",
                        "table is required by physics.dynamics = \"diff-drive\"".into(),
                    ))
                }
                (DynamicsKind::DiffDrive, Some(r)) => r,
            };
        for (key, v) in [
            ("robot.body_radius", robot.body_radius),
            ("robot.wheel_base", robot.wheel_base),
            ("robot.mass", robot.mass),
            ("robot.max_turn_rate", robot.max_turn_rate),
            ("robot.substep", robot.substep),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(key, format!("must be > 0, got {v}")));
            }
        }
        if robot.wheel_base > 2.0 * robot.body_radius {
            return Err(bad(
                "robot.wheel_base",
                format!(
                    "must not exceed the body's diameter ({}), got {}",
                    2.0 * robot.body_radius,
                    robot.wheel_base
                ),
            ));
        }
        if robot.body_radius >= 0.5 * self.arena.half_width {
            return Err(bad(
                "robot.body_radius",
                format!(
                    "must be < arena.half_width / 2 ({}), got {}",
                    0.5 * self.arena.half_width,
                    robot.body_radius
                ),
            ));
        }
        let substeps = self.time.dt / robot.substep;
        if robot.substep > self.time.dt || (substeps - substeps.round()).abs() > 1e-9 {
            return Err(bad(
                "robot.substep",
                format!(
                    "must divide time.dt ({}) into a whole number of substeps, got {}",
                    self.time.dt, robot.substep
                ),
            ));
        }
        // Bodies never overlap, so centres never come closer than two radii.
        if self.capture.radius <= 2.0 * robot.body_radius {
            return Err(bad(
                "capture.radius",
                format!(
                    "must exceed two robot radii ({}) since bodies never overlap, got {}",
                    2.0 * robot.body_radius,
                    self.capture.radius
                ),
            ));
        }
        Ok(())
    }
}

impl Scenario {
    /// A built-in scenario by name, or a TOML file by path.
    pub fn load(name_or_path: &str) -> Result<Scenario, ScenarioError> {
        if let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            return Scenario::from_toml(text, name_or_path);
        }
        let path = Path::new(name_or_path);
        if path.extension().is_some_and(|e| e == "toml") || path.exists() {
            let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
                path: name_or_path.to_string(),
                source,
            })?;
            return Scenario::from_toml(&text, name_or_path);
        }
        Err(ScenarioError::Unknown(name_or_path.to_string()))
    }

    /// A built-in scenario by name or a TOML file by path, with an optional pursuer count.
    pub fn load_with_pursuers(
        name_or_path: &str,
        pursuers: Option<usize>,
    ) -> Result<Scenario, ScenarioError> {
        let s = Scenario::load(name_or_path)?;
        match pursuers {
            Some(n) => s.with_pursuers(n),
            None => Ok(s),
        }
    }

    /// Parses and checks TOML text; `origin` names the source in error messages.
    pub fn from_toml(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        let spec: ScenarioSpec = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            origin: origin.to_string(),
            message: crate::toml_error::one_line(text, &e),
        })?;
        spec.check(origin)
    }

    /// This scenario's TOML text (what a run folder stores as its resolved config).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(&self.spec).expect("a scenario always serializes")
    }

    /// The file form, to edit and [`ScenarioSpec::check`] again.
    pub fn to_spec(&self) -> ScenarioSpec {
        self.spec.clone()
    }

    /// The same scenario with `n` pursuers (the bias d follows 1.5/n unless set explicitly); `n`
    /// must be in [`PURSUER_RANGE`].
    pub fn with_pursuers(&self, n: usize) -> Result<Scenario, ScenarioError> {
        let mut s = self.to_spec();
        s.pursuers = n;
        if n != self.pursuers && !s.name.ends_with(&format!("@n{n}")) {
            s.name = format!("{}@n{n}", self.name);
        }
        s.check(&self.name)
    }

    /// The same game with point-mass agents: a robot scenario's counterpart, or itself.
    pub fn point_mass(&self) -> Scenario {
        let mut s = self.to_spec();
        s.physics.dynamics = DynamicsKind::PointMass;
        s.robot = None;
        s.check(&self.name)
            .expect("dropping the robots keeps a checked scenario valid")
    }

    /// Physics substeps per decision step, `dt / substep` (robot scenarios; 1 for point masses).
    pub fn substeps(&self) -> u32 {
        match &self.robot {
            Some(r) => (self.time.dt / r.substep).round() as u32,
            None => 1,
        }
    }

    /// d: the per-step bias, 1.5/n unless set (eq. 31, paper §IV).
    pub fn bias(&self) -> f64 {
        self.reward.bias.unwrap_or(1.5 / self.pursuers as f64)
    }

    /// Steps in a full episode: round(T / dt).
    pub fn horizon_steps(&self) -> u32 {
        (self.time.horizon / self.time.dt).round() as u32
    }

    /// Length of the observation vector for this scenario's layout and pursuer count.
    pub fn observation_size(&self) -> usize {
        let base = match self.observation.layout {
            ObservationLayout::Paper => 4 * (self.pursuers + 1),
            ObservationLayout::Relative => 6 + 4 * self.pursuers,
        };
        base + usize::from(self.observation.time_aware)
            + if self.observation.start_margin {
                self.pursuers
            } else {
                0
            }
    }
}
