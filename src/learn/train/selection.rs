//! The settings of snapshot selection (the run folder carries it out:
//! `crate::experiment::selection`).

use serde::{Deserialize, Serialize};

/// When and how much to validate: the `[selection]` table of a learner config.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SelectionConfig {
    /// Env steps between validation checks; 0 turns selection off (the last snapshot is the
    /// policy).
    pub every: u64,
    /// Validation episodes per check.
    pub episodes: u64,
}

impl SelectionConfig {
    /// No selection: what runs configured before selection existed did.
    pub fn off() -> Self {
        SelectionConfig {
            every: 0,
            episodes: 100,
        }
    }

    pub fn is_on(&self) -> bool {
        self.every > 0
    }

    /// Exactly [`SelectionConfig::off`] (not written to files, so a file without it reads as off).
    pub fn is_off(&self) -> bool {
        *self == SelectionConfig::off()
    }

    /// Whether these settings can select: validation episodes to play whenever it is on.
    pub fn check(&self) -> Result<(), SelectionError> {
        if self.is_on() && self.episodes == 0 {
            return Err(SelectionError::NoEpisodes);
        }
        Ok(())
    }
}

/// A `[selection]` setting that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SelectionError {
    #[error("selection.episodes must be >= 1 when selection.every > 0, got 0")]
    NoEpisodes,
}

impl Default for SelectionConfig {
    fn default() -> Self {
        SelectionConfig::off()
    }
}
