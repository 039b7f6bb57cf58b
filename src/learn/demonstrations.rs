//! Demonstrations: the first training episodes played by the planner's teacher
//! ([`crate::agents::planner::Teacher`], the per-drive values of the distillation study) instead
//! of the learner, which learns from their transitions as from its own. For the DQN this seeds
//! the replay with a survivor's play, as DQfD (Hester et al. 2018) does, before its own
//! exploration fills it: the evader's early episodes otherwise end in captures almost all, and
//! the few escapes the value must learn from come late.
//!
//! The teacher decides on the learner's decision steps (0, k, 2k, .. with the learner's
//! `decision_interval` k) and holds its drive between them, so that each stored transition is
//! one held decision of the action it names. It decides from the state alone, with a fixed
//! budget per drive, each drive's plans holding it for the k steps it will be played
//! ([`TeacherConfig::hold`]).

use crate::agents::planner::{ActionSet, PlannerConfig, Teacher, TeacherConfig};
use crate::agents::{ActMode, Agent, Percept};
use crate::learn::held::GreedyHold;
use crate::scenario::Scenario;
use crate::sim::Action;
use rand::RngCore;
use serde::{Deserialize, Serialize};

/// Most demonstration episodes a run may ask for.
pub const MAX_EPISODES: u64 = 100_000;

/// The `[demonstrations]` table of a config file: off (0 episodes) unless set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DemonstrationConfig {
    /// Training episodes, from the first, that the teacher plays.
    pub episodes: u64,
    /// Simulated steps the teacher spends on each drive's value per decision.
    pub budget: u32,
}

impl Default for DemonstrationConfig {
    fn default() -> Self {
        // The budget of the distillation study's teacher (docs/study.md, "Students shown the
        // teacher"), which survives every slow training episode it was measured on.
        DemonstrationConfig {
            episodes: 0,
            budget: 2_000,
        }
    }
}

impl DemonstrationConfig {
    pub fn is_off(&self) -> bool {
        *self == DemonstrationConfig::default()
    }

    /// The first setting that cannot work, as `(key, message)`; the key is under
    /// `demonstrations`.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        if self.episodes > MAX_EPISODES {
            return Some((
                "demonstrations.episodes",
                format!("must be <= {MAX_EPISODES}, got {}", self.episodes),
            ));
        }
        if self.budget == 0 {
            return Some(("demonstrations.budget", "must be >= 1, got 0".into()));
        }
        None
    }
}

/// The teacher playing a run's first episodes, holding its decisions as the learner holds its.
pub struct Demonstrator {
    teacher: Teacher,
    episodes: u64,
    hold: GreedyHold,
}

impl Demonstrator {
    /// The demonstrator `config` asks for on `scenario`, for a learner deciding every
    /// `decision_interval` env steps; `None` when it asks for no episodes.
    pub fn new(
        scenario: &Scenario,
        config: &DemonstrationConfig,
        decision_interval: usize,
    ) -> Option<Demonstrator> {
        if config.episodes == 0 {
            return None;
        }
        // The teacher values each drive held as the learner holds it: valued for one step and
        // then held 4, its drives survived 9 of 20 slow-3 training episodes, valued held all 20
        // (`docs/learners.md`, "Demonstrations").
        let search = TeacherConfig {
            budget: config.budget,
            hold: decision_interval as u32,
            ..TeacherConfig::default()
        };
        let teacher = Teacher::new(
            scenario,
            PlannerConfig::default(),
            search,
            ActionSet::Drives,
        )
        .expect("a checked budget and the default planner are valid");
        Some(Demonstrator {
            teacher,
            episodes: config.episodes,
            hold: GreedyHold::new(decision_interval),
        })
    }

    /// Whether the teacher plays the episode that follows `finished` finished ones.
    pub fn plays(&self, finished: u64) -> bool {
        finished < self.episodes
    }

    /// Episodes it plays.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// The teacher's drive in `percept`: decided afresh on a decision step, held in between.
    pub fn act(&mut self, percept: &Percept<'_>, rng: &mut dyn RngCore) -> Action {
        if let Some(a) = self.hold.at(percept.world.step) {
            return a;
        }
        let a = self.teacher.act(percept, ActMode::Greedy, rng);
        self.hold.hold(a)
    }
}
