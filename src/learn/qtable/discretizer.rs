//! The discretizer as the learner holds it: [`FittedDiscretizer`], the grid or codebook fitted
//! for one scenario, which a policy stores to reproduce the table's states.

use super::grid::GridDiscretizer;
use super::kmeans::KMeansCodebook;
use super::Discretizer;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};

/// A discretizer as fitted for one scenario: what a policy stores to reproduce the table's states.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum FittedDiscretizer {
    /// The feature grid, with the scales it reads the scenario's observation with.
    Grid(GridDiscretizer),
    /// The fitted centroids.
    KMeans(KMeansCodebook),
}

impl FittedDiscretizer {
    /// Length of the observation vectors it reads.
    pub fn observation_size(&self) -> usize {
        match self {
            FittedDiscretizer::Grid(g) => g.observation_size(),
            FittedDiscretizer::KMeans(k) => k.dim(),
        }
    }

    /// Whether it reads `scenario`'s observation vector; the error says what differs.
    pub fn check(&self, scenario: &Scenario) -> Result<(), String> {
        let size = scenario.observation_size();
        if self.observation_size() != size {
            return Err(format!(
                "discretizer reads observations of length {}, scenario `{}` has {size}",
                self.observation_size(),
                scenario.name
            ));
        }
        if let FittedDiscretizer::Grid(g) = self {
            let o = &scenario.observation;
            if g.layout() != o.layout
                || g.pursuers() != scenario.pursuers
                || g.time_aware() != o.time_aware
            {
                return Err(format!(
                    "grid was built for layout {} with {} pursuers (time-aware {}), scenario `{}` has {} with {} (time-aware {})",
                    g.layout().as_str(),
                    g.pursuers(),
                    g.time_aware(),
                    scenario.name,
                    o.layout.as_str(),
                    scenario.pursuers,
                    o.time_aware
                ));
            }
        }
        Ok(())
    }
}

impl Discretizer for FittedDiscretizer {
    fn state_count(&self) -> usize {
        match self {
            FittedDiscretizer::Grid(g) => g.state_count(),
            FittedDiscretizer::KMeans(k) => k.state_count(),
        }
    }

    #[inline]
    fn state(&self, obs: &[f32]) -> usize {
        match self {
            FittedDiscretizer::Grid(g) => g.state(obs),
            FittedDiscretizer::KMeans(k) => k.state(obs),
        }
    }
}
