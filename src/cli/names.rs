//! The command line's spelling of the library's named enums: clap's `ValueEnum` over
//! [`Named`], so the domain types carry no CLI derive and the two spellings cannot drift. The
//! one-line help of each value is the CLI's own.

use crate::agents::policy::LearnerKind;
use crate::agents::BaselineKind;
use crate::learn::presets::{DiscretizerKind, Preset};
use crate::persist::names::Named;
use clap::builder::PossibleValue;
use clap::ValueEnum;

/// What `--help` says of each value.
trait Help: Named {
    fn help(self) -> &'static str;
}

impl Help for BaselineKind {
    fn help(self) -> &'static str {
        match self {
            BaselineKind::Random => "Uniformly random actions",
            BaselineKind::Straight => "Straight away from the nearest pursuer",
            BaselineKind::Flee => {
                "Repulsion from the pursuers, off the walls, through the widest gap"
            }
            BaselineKind::Planner => "Search with the game's own step: the ceiling",
        }
    }
}

impl Help for LearnerKind {
    fn help(self) -> &'static str {
        match self {
            LearnerKind::Qtable => "Tabular Q-learning on a discretized state (eq. 13)",
            LearnerKind::Dqn => "Deep Q-network with a target network (eq. 14)",
            LearnerKind::Pqn => {
                "PQN: Q(lambda) over many games at once, LayerNorm, no target network"
            }
        }
    }
}

impl Help for DiscretizerKind {
    fn help(self) -> &'static str {
        match self {
            DiscretizerKind::Grid => "The hand-made feature grid",
            DiscretizerKind::Kmeans => "The k-means codebook",
        }
    }
}

impl Help for Preset {
    fn help(self) -> &'static str {
        match self {
            Preset::Paper => "The paper's settings where it gives them",
            Preset::Tuned => "The defaults chosen by the sweep (docs/study.md)",
        }
    }
}

macro_rules! value_enum_by_name {
    ($($t:ty),* $(,)?) => {$(
        impl ValueEnum for $t {
            fn value_variants<'a>() -> &'a [Self] {
                <$t as Named>::ALL
            }
            fn to_possible_value(&self) -> Option<PossibleValue> {
                Some(PossibleValue::new(Named::as_str(*self)).help(Help::help(*self)))
            }
        }
    )*};
}

value_enum_by_name!(BaselineKind, LearnerKind, DiscretizerKind, Preset);
