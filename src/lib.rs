//! evasion

pub mod stats;
