//! What a student of the planner chooses among: eq. 20's five drives, or `flee` and a set of
//! world headings that the planner's tracker holds (`docs/study.md`, "Students shown the
//! teacher").
//!
//! Why headings: the planner's plans hold a heading, and the tracker holds one between two axis
//! drives by alternating them as the cross-track velocity changes sign
//! (`Motion::best_action_holding`), so "the first drive of the best plan" flips between
//! near-identical states. A student that chooses the heading and leaves the alternation to the
//! tracker has a target that changes only where the best plan's heading does.

use super::config::{PlannerConfig, PlannerConfigError};
use crate::agents::baselines::{FleeEvader, Motion};
use crate::agents::{ActMode, Agent, Percept};
use crate::scenario::Scenario;
use crate::sim::{Action, Vec2, World};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The choices a student's outputs stand for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionSet {
    /// The five drives of eq. 20, played as they are.
    #[default]
    Drives,
    /// Choice 0 plays `flee`; choice `k` in `1..=n` holds the world heading at angle
    /// `2 pi (k - 1) / n` with the tracker.
    Headings(u32),
}

impl ActionSet {
    /// How many choices there are (the student's outputs).
    pub fn len(self) -> usize {
        match self {
            ActionSet::Drives => Action::COUNT,
            ActionSet::Headings(n) => 1 + n as usize,
        }
    }

    /// Whether this is eq. 20's own set.
    pub fn is_drives(&self) -> bool {
        *self == ActionSet::Drives
    }

    /// Always false: every set has at least one choice.
    pub fn is_empty(self) -> bool {
        false
    }

    /// A heading set is a subset of the planner's candidate headings, so that the teacher's value
    /// of a heading is a search over plans the planner itself would try; a choice is stored in a
    /// byte.
    pub fn check(self, planner: &PlannerConfig) -> Result<(), PlannerConfigError> {
        let ActionSet::Headings(n) = self else {
            return Ok(());
        };
        let all = planner.candidates.headings;
        if n == 0 || n > 254 || !all.is_multiple_of(n) {
            return Err(PlannerConfigError {
                key: "candidates.headings",
                message: format!(
                    "is {all}; a student's {n} headings must be a divisor of it (1 to 254)"
                ),
            });
        }
        Ok(())
    }
}

impl std::fmt::Display for ActionSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ActionSet::Drives => write!(f, "the five drives"),
            ActionSet::Headings(n) => write!(f, "flee and {n} tracked headings"),
        }
    }
}

/// Turns a student's choice into the drive it plays now.
pub struct Tracker {
    set: ActionSet,
    motion: Motion,
    flee: FleeEvader,
    headings: Vec<Vec2>,
    /// Flee's act wants an RNG; it never draws from it.
    rng: ChaCha8Rng,
}

impl Tracker {
    pub fn new(scenario: &Scenario, set: ActionSet) -> Tracker {
        let n = match set {
            ActionSet::Drives => 0,
            ActionSet::Headings(n) => n,
        };
        Tracker {
            set,
            motion: Motion::of(scenario),
            flee: FleeEvader::new(scenario),
            headings: unit_headings(n),
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }

    /// The drive choice `choice` plays in `world`.
    ///
    /// # Panics
    /// If `choice` is not one of the set's.
    pub fn drive(&mut self, choice: usize, world: &World) -> Action {
        match self.set {
            ActionSet::Drives => Action::from_index(choice),
            ActionSet::Headings(_) if choice == 0 => {
                let percept = Percept {
                    observation: &[],
                    world,
                };
                self.flee.act(&percept, ActMode::Greedy, &mut self.rng)
            }
            ActionSet::Headings(_) => self
                .motion
                .best_action_holding(&world.evader, self.headings[choice - 1]),
        }
    }
}

/// The index of the largest of `values`, the lower among equals: the teacher's choice and label.
pub fn best_choice(values: &[f64]) -> usize {
    let mut best = 0;
    for (i, &v) in values.iter().enumerate() {
        if v > values[best] {
            best = i;
        }
    }
    best
}

/// `n` unit vectors at angles `2 pi i / n`, the planner's own convention.
pub(super) fn unit_headings(n: u32) -> Vec<Vec2> {
    (0..n)
        .map(|i| Vec2::from_angle(std::f64::consts::TAU * f64::from(i) / f64::from(n)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Env;

    #[test]
    fn a_heading_set_divides_the_planners_headings() {
        let planner = PlannerConfig::default(); // 32 headings
        assert!(ActionSet::Headings(8).check(&planner).is_ok());
        assert!(ActionSet::Drives.check(&planner).is_ok());
        for bad in [0, 3, 64] {
            let err = ActionSet::Headings(bad).check(&planner).unwrap_err();
            assert_eq!(
                err.to_string(),
                format!(
                    "planner.candidates.headings is 32; a student's {bad} headings must be a divisor of it (1 to 254)"
                )
            );
        }
        assert_eq!(ActionSet::Headings(8).len(), 9);
        assert_eq!(ActionSet::Drives.len(), Action::COUNT);
    }

    /// Choice 0 is `flee`'s own action, a heading is the tracker's, and the drives are played as
    /// they are.
    #[test]
    fn choices_play_flee_the_tracker_or_the_drive() {
        let s = Scenario::load("slow-3").unwrap();
        let mut env = Env::new(&s);
        env.reset(7);
        let world = *env.world();
        let mut tracker = Tracker::new(&s, ActionSet::Headings(4));
        let mut flee = FleeEvader::new(&s);
        let percept = Percept {
            observation: &[],
            world: &world,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert_eq!(
            tracker.drive(0, &world),
            flee.act(&percept, ActMode::Greedy, &mut rng)
        );
        let motion = Motion::of(&s);
        for k in 1..=4 {
            let heading = Vec2::from_angle(std::f64::consts::TAU * (k - 1) as f64 / 4.0);
            assert_eq!(
                tracker.drive(k, &world),
                motion.best_action_holding(&world.evader, heading)
            );
        }
        let mut drives = Tracker::new(&s, ActionSet::Drives);
        for a in 0..Action::COUNT {
            assert_eq!(drives.drive(a, &world), Action::from_index(a));
        }
    }
}
