//! Evaders: the `Agent`/`Learner` traits, playing one episode, the hand-written baselines, the
//! planner that gives the ceiling, the policy file every trained evader is saved as, and the
//! shipped policies by name.

pub mod baselines;
pub mod episode;
pub mod planner;
pub mod policy;
pub mod shipped;
mod traits;

pub use baselines::BaselineKind;
pub use traits::*;

use crate::scenario::Scenario;

impl BaselineKind {
    /// This evader for `scenario`.
    pub fn build(self, scenario: &Scenario) -> Box<dyn Agent> {
        match self {
            BaselineKind::Random => Box::new(baselines::RandomEvader),
            BaselineKind::Straight => Box::new(baselines::StraightEvader::new(scenario)),
            BaselineKind::Flee => Box::new(baselines::FleeEvader::new(scenario)),
            BaselineKind::Planner => Box::new(planner::Planner::with_defaults(scenario)),
        }
    }
}

/// A baseline evader by name, or `None` if the name is not one.
pub fn baseline(name: &str, scenario: &Scenario) -> Option<Box<dyn Agent>> {
    BaselineKind::from_name(name).map(|k| k.build(scenario))
}
