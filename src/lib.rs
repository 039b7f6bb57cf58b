//! `evasion`: a pursuit-evasion reinforcement-learning engine.
//!
//! A seeded simulator of N cooperating pursuers against one evader (Zhu, Zhang, Sun, "MAPEDQN"),
//! the evader learners that run on it, and the tools to train, evaluate and compare them.
//!
//! Layers, each depending only on those above it: [`scenario`] (checked configuration) →
//! [`sim`] (the pure game) → [`agent`], [`evaders`], [`qtable`], [`dqn`] (evaders and learners)
//! → [`train`], [`episode`], [`policy`], [`learners`] → [`experiment`], [`calibrate`],
//! [`rollout`], [`dashboard`] → [`cli`], which only parses and prints.

#![deny(unsafe_op_in_unsafe_fn)]
#![warn(clippy::undocumented_unsafe_blocks)]

pub mod agent;
pub mod calibrate;
pub mod cli;
pub mod codec;
pub mod dashboard;
pub mod distill;
pub mod dqn;
pub mod episode;
pub mod evaders;
pub mod experiment;
pub mod fsutil;
pub mod learners;
pub mod planner;
pub mod policy;
pub mod qtable;
pub mod record;
pub mod report;
pub mod rollout;
pub mod scenario;
pub mod seeds;
pub mod sim;
pub mod stats;
pub mod toml_error;
pub mod train;
pub mod two_sided;
