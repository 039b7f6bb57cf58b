//! Scenarios: every number that defines one game, read from TOML and validated once.
//!
//! This module sits below the game and depends on nothing else in the crate. A scenario file is
//! deserialized with `deny_unknown_fields` into a [`ScenarioSpec`] (the file form: every field
//! public, free to edit), and [`ScenarioSpec::check`] turns it into a [`Scenario`], the only type
//! the game accepts: every value has been checked once, so nothing invalid reaches the simulator.
//! The shipped scenarios under `data/scenarios/` are embedded in the binary, so they work from any
//! directory.

mod check;
mod schedule;
mod spec;

pub use schedule::*;
pub use spec::*;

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
        include_str!("../../data/scenarios/paper-slow.toml"),
    ),
    (
        "paper-fast",
        include_str!("../../data/scenarios/paper-fast.toml"),
    ),
    ("slow-3", include_str!("../../data/scenarios/slow-3.toml")),
    ("slow-4", include_str!("../../data/scenarios/slow-4.toml")),
    ("fast-3", include_str!("../../data/scenarios/fast-3.toml")),
    ("fast-4", include_str!("../../data/scenarios/fast-4.toml")),
    (
        "robot-slow-3",
        include_str!("../../data/scenarios/robot-slow-3.toml"),
    ),
    (
        "robot-slow-4",
        include_str!("../../data/scenarios/robot-slow-4.toml"),
    ),
    (
        "robot-fast-3",
        include_str!("../../data/scenarios/robot-fast-3.toml"),
    ),
    (
        "robot-fast-4",
        include_str!("../../data/scenarios/robot-fast-4.toml"),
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

    /// The scenario a policy or run recorded by its name: a built-in one, `NAME@nN` for one with
    /// N pursuers (as [`Scenario::with_pursuers`] names it), or a TOML file by path.
    pub fn load_named(name: &str) -> Result<Scenario, ScenarioError> {
        if let Some((base, n)) = name.rsplit_once("@n") {
            if let (true, Ok(n)) = (BUILTIN.iter().any(|(b, _)| *b == base), n.parse()) {
                return Scenario::load(base)?.with_pursuers(n);
            }
        }
        Scenario::load(name)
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
            message: crate::persist::toml_error::one_line(text, &e),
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

    /// The same game, under the same name, with the elapsed time and the pursuers' start margins
    /// observed or not: what the evader observes changes neither the dynamics nor the episodes,
    /// so a policy plays its game with the observation it learned on
    /// ([`crate::agents::policy::ScenarioFacts::observing`]).
    pub fn observed_with(
        &self,
        time_aware: bool,
        start_margin: bool,
    ) -> Result<Scenario, ScenarioError> {
        let mut s = self.to_spec();
        s.observation.time_aware = time_aware;
        s.observation.start_margin = start_margin;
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
        observation_length(
            self.observation.layout,
            self.observation.time_aware,
            self.observation.start_margin,
            self.pursuers,
        )
    }
}

/// slow-3 with `n` pursuers and the given observation options, for tests of what reads the
/// observation.
#[cfg(test)]
pub(crate) fn with_observation(
    layout: ObservationLayout,
    time_aware: bool,
    start_margin: bool,
    n: usize,
) -> Scenario {
    let mut s = Scenario::load("slow-3")
        .unwrap()
        .with_pursuers(n)
        .unwrap()
        .to_spec();
    s.observation.layout = layout;
    s.observation.time_aware = time_aware;
    s.observation.start_margin = start_margin;
    s.check("test").unwrap()
}
