//! evasion

pub mod report;
pub mod stats;
