//! What several test modules share.

pub mod cli;
pub mod counting_alloc;
pub mod greedy_alike;
pub mod held_play;
pub mod stop_at;
