//! evasion

pub mod dqn;
