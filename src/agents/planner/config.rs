//! The planner's settings: what is searched, how far ahead, and how many simulated steps a
//! decision may spend. Every field has a default; unknown keys are refused.

use serde::{Deserialize, Serialize};

/// Which search picks the plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SearchFamily {
    /// A fixed, coarse-to-fine list of held headings and heading pairs ([`CandidateConfig`]).
    Candidates,
    /// The cross-entropy method over sequences of held headings to the horizon
    /// ([`ShootingConfig`]).
    Shooting,
}

/// Planner settings.
///
/// The defaults were chosen on training-stream episodes only (`data/study/planner-budget.sh`,
/// [study](../../docs/study.md#the-planners-budget-curves)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerConfig {
    /// The search that chooses the plan.
    pub family: SearchFamily,
    /// Decisions each rollout looks ahead, cut short by the episode's end; the default reaches
    /// the end of the task (T / dt = 400) from any step.
    pub horizon: u32,
    /// A full search every this many decisions; in between the committed plan is played (a plan
    /// whose rollout ends in a capture is searched again at every decision).
    pub replan_interval: u32,
    /// Simulated steps a search may spend (the committed plan and the pure `flee` plan are
    /// always rolled out; the candidate that crosses the budget finishes its rollout).
    pub budget: u32,
    /// The budget of a search made before `heavy_until`: the fast regime's escape is won or lost
    /// in the first minute (t_min = 30 s), so that is where a wider search pays.
    pub heavy_budget: u32,
    /// Decisions (from the episode's start) during which searches get `heavy_budget`.
    pub heavy_until: u32,
    /// Fast regime: distances beyond this (m) add nothing to a plan's safety margin, so the escape
    /// progress decides between safe plans. Slow regime: a surviving plan whose closest approach
    /// is at least this ends the search early.
    pub safe_distance: f64,
    /// Fast regime: weight of the (capped) safety margin against the escape progress (m per m).
    pub safety_weight: f64,
    /// Settings of the candidate search.
    pub candidates: CandidateConfig,
    /// Settings of the cross-entropy search.
    pub shooting: ShootingConfig,
}

/// The receding-horizon candidate list: every plan holds one heading (or the idle action) for a
/// while, optionally a second one, and then lets `flee` finish the horizon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CandidateConfig {
    /// Number of evenly spread world headings (a power of two, the first along +x). They are
    /// tried coarse to fine (4, then the 4 between, ...), so a budget that cuts the list short
    /// still covers every direction.
    pub headings: u32,
    /// How many decisions a single-segment plan holds its heading; values >= `horizon` hold it
    /// for the whole rollout.
    pub hold_steps: Vec<u32>,
    /// Lengths of the first segment of the two-segment plans (empty: no two-segment plans).
    pub second_after: Vec<u32>,
    /// Holds of the second heading after the first segment.
    pub second_hold_steps: Vec<u32>,
    /// Also try holding the idle action (coasting) as a first segment.
    pub idle: bool,
}

/// The cross-entropy method (Rubinstein 1999) over open-loop plans: a plan holds one heading per
/// block of `segment_steps` decisions up to the horizon; each round samples `population` plans
/// from a Gaussian per block around the current mean heading, and refits mean and spread to the
/// `elites` best. The game is deterministic and the planner clones it, so an open-loop plan's
/// rollout is its exact future.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShootingConfig {
    /// Decisions each heading of a plan is held (the blocks are aligned to the episode's steps,
    /// so a plan keeps its meaning from one decision to the next).
    pub segment_steps: u32,
    /// Plans sampled per round.
    pub population: u32,
    /// Plans of a round the distribution is refitted to.
    pub elites: u32,
    /// Spread (rad) of the first round's headings around the mean.
    pub initial_spread: f64,
    /// Smallest spread (rad) a refit may reach, so later rounds keep exploring.
    pub min_spread: f64,
    /// Seed of the sampling; each search draws from `seed` and the decision's step alone.
    pub seed: u64,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            family: SearchFamily::Candidates,
            horizon: 400,
            replan_interval: 4,
            budget: 20_000,
            heavy_budget: 200_000,
            heavy_until: 40,
            safe_distance: 150.0,
            safety_weight: 1.0,
            candidates: CandidateConfig::default(),
            shooting: ShootingConfig::default(),
        }
    }
}

impl Default for CandidateConfig {
    fn default() -> Self {
        CandidateConfig {
            headings: 32,
            hold_steps: vec![1, 3, 8, 20, 60, 400],
            second_after: vec![4, 12, 30],
            second_hold_steps: vec![10, 30, 400],
            idle: false,
        }
    }
}

impl Default for ShootingConfig {
    fn default() -> Self {
        ShootingConfig {
            segment_steps: 16,
            population: 32,
            elites: 6,
            initial_spread: 1.0,
            min_spread: 0.1,
            seed: 0,
        }
    }
}

/// A search's budget `elapsed` steps into the episode: `heavy` (if larger) while the episode is
/// younger than `until` steps, `budget` after; the planner's and the teacher's rule.
pub(crate) fn opening_budget(elapsed: u32, budget: u32, heavy: u32, until: u32) -> u32 {
    if elapsed < until {
        heavy.max(budget)
    } else {
        budget
    }
}

/// A planner setting that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("planner.{key} {message}")]
pub struct PlannerConfigError {
    pub key: &'static str,
    pub message: String,
}

/// Most held segments a plan can have (a shooting plan covers `MAX_SEGMENTS * segment_steps`
/// decisions, then `flee` takes over).
pub const MAX_SEGMENTS: usize = 32;

/// Planner settings that passed [`PlannerConfig::check`]: the only way to build one, so a planner
/// holding it never meets an invalid value. Read-only (it derefs to the checked config).
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerSettings {
    config: PlannerConfig,
}

impl std::ops::Deref for PlannerSettings {
    type Target = PlannerConfig;

    fn deref(&self) -> &PlannerConfig {
        &self.config
    }
}

impl PlannerSettings {
    /// The checked config, to save beside a run or to edit and check again.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// The search budget of a decision `elapsed` steps into the episode.
    pub fn budget_at(&self, elapsed: u32) -> u32 {
        let c = &self.config;
        opening_budget(elapsed, c.budget, c.heavy_budget, c.heavy_until)
    }
}

impl PlannerConfig {
    /// Checks every value once and returns settings a planner can hold; the error names the key
    /// and the value.
    pub fn check(&self) -> Result<PlannerSettings, PlannerConfigError> {
        self.check_values()?;
        Ok(PlannerSettings {
            config: self.clone(),
        })
    }

    fn check_values(&self) -> Result<(), PlannerConfigError> {
        let bad = |key, message: String| Err(PlannerConfigError { key, message });
        let positive = [
            ("horizon", self.horizon),
            ("replan_interval", self.replan_interval),
            ("budget", self.budget),
            ("heavy_budget", self.heavy_budget),
            ("shooting.segment_steps", self.shooting.segment_steps),
            ("shooting.population", self.shooting.population),
            ("shooting.elites", self.shooting.elites),
        ];
        for (key, v) in positive {
            if v == 0 {
                return bad(key, "must be >= 1, got 0".into());
            }
        }
        let c = &self.candidates;
        if !(1..=64).contains(&c.headings) || !c.headings.is_power_of_two() {
            return bad(
                "candidates.headings",
                format!("must be a power of two in 1..=64, got {}", c.headings),
            );
        }
        let lists = [
            ("candidates.hold_steps", &c.hold_steps, false),
            ("candidates.second_after", &c.second_after, true),
            ("candidates.second_hold_steps", &c.second_hold_steps, true),
        ];
        for (key, list, may_be_empty) in lists {
            if list.contains(&0) || (list.is_empty() && !may_be_empty) {
                let what = if may_be_empty {
                    "values"
                } else {
                    "a non-empty list of values"
                };
                return bad(key, format!("must be {what} >= 1, got {list:?}"));
            }
        }
        if self.shooting.elites > self.shooting.population {
            return bad(
                "shooting.elites",
                format!(
                    "must be <= shooting.population ({}), got {}",
                    self.shooting.population, self.shooting.elites
                ),
            );
        }
        let finite = [
            ("safe_distance", self.safe_distance),
            ("safety_weight", self.safety_weight),
            ("shooting.initial_spread", self.shooting.initial_spread),
            ("shooting.min_spread", self.shooting.min_spread),
        ];
        for (key, v) in finite {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, format!("must be finite and >= 0, got {v}"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Checked settings read as the config they came from; the heavy budget applies before
    /// `heavy_until` only, and never lowers the budget.
    #[test]
    fn checked_settings_keep_the_config_and_its_budgets() {
        let config = PlannerConfig {
            budget: 300,
            heavy_budget: 5000,
            heavy_until: 10,
            ..PlannerConfig::default()
        };
        let settings = config.check().unwrap();
        assert_eq!(settings.config(), &config);
        assert_eq!(settings.horizon, config.horizon);
        assert_eq!((settings.budget_at(9), settings.budget_at(10)), (5000, 300));
        let low = PlannerConfig {
            heavy_budget: 100,
            ..config
        };
        assert_eq!(low.check().unwrap().budget_at(0), 300);
        let bad = PlannerConfig {
            horizon: 0,
            ..PlannerConfig::default()
        };
        assert_eq!(bad.check().unwrap_err().key, "horizon");
    }
}
