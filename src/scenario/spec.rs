//! The scenario file's form ([`ScenarioSpec`] and its tables): every field public, free to edit,
//! read with `deny_unknown_fields`; [`ScenarioSpec::check`] makes it a [`super::Scenario`].

use super::*;
use serde::{Deserialize, Serialize};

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

/// How the agents move (`docs/robots.md`).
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

/// The robots' bodies, for `physics.dynamics = "diff-drive"` (`docs/robots.md`).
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
    /// An escape also pays d for every step it leaves before T, so no policy earns more bias by
    /// lingering than by escaping (the fast regime's early escapes; in the slow one success comes
    /// at T and nothing is left). Off: the paper's reward.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub escape_keeps_bias: bool,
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

/// Length of the evader's observation vector (eqs. 17-19): the layout's entries for `pursuers`
/// pursuers, one more when time-aware, one per pursuer with start margins. The one formula every
/// consumer (the scenario, the encoder, the policy-file check) uses.
pub fn observation_length(
    layout: ObservationLayout,
    time_aware: bool,
    start_margin: bool,
    pursuers: usize,
) -> usize {
    let base = match layout {
        ObservationLayout::Paper => 4 * (pursuers + 1),
        ObservationLayout::Relative => 6 + 4 * pursuers,
    };
    base + usize::from(time_aware) + if start_margin { pursuers } else { 0 }
}

/// Where each entry of the observation for `to` pursuers sits in the one for `from <= to`
/// pursuers of the same layout: `Some(index)` for the evader's entries, the first `from`
/// pursuers' (nearest first in the relative layout, by index in eq. 19's), their start margins
/// and the time; `None` for the added pursuers' entries. A network whose first layer reads
/// these columns, and zero for the added ones, plays in the larger game as the smaller game's
/// network plays against its `from` nearest pursuers (the warm start of `docs/learners.md`).
pub fn observation_columns(
    layout: ObservationLayout,
    time_aware: bool,
    start_margin: bool,
    from: usize,
    to: usize,
) -> Vec<Option<usize>> {
    assert!(
        from <= to,
        "an observation grows from {from} to {to} pursuers"
    );
    // The encoder's sections, in order (`sim::observation`): the evader, 4 entries per pursuer,
    // a margin per pursuer, the time.
    let head = observation_length(layout, false, false, 0);
    let mut columns: Vec<Option<usize>> = (0..head).map(Some).collect();
    columns.extend((0..4 * to).map(|i| (i < 4 * from).then_some(head + i)));
    let mut next = head + 4 * from;
    if start_margin {
        columns.extend((0..to).map(|i| (i < from).then_some(next + i)));
        next += from;
    }
    if time_aware {
        columns.push(Some(next));
    }
    debug_assert_eq!(
        columns.len(),
        observation_length(layout, time_aware, start_margin, to)
    );
    columns
}
