//! `evasion`: a pursuit-evasion reinforcement-learning engine.
//!
//! A seeded simulator of N cooperating pursuers against one evader (Zhu, Zhang, Sun, "MAPEDQN"),
//! the evader learners that run on it, and the tools to train, evaluate and compare them.

pub mod agent;
pub mod calibrate;
pub mod cli;
pub mod dashboard;
pub mod dqn;
pub mod episode;
pub mod evaders;
pub mod experiment;
pub mod fsutil;
pub mod learners;
pub mod planner;
pub mod policy;
pub mod qtable;
pub mod report;
pub mod rollout;
pub mod scenario;
pub mod seeds;
pub mod sim;
pub mod stats;
pub mod train;
