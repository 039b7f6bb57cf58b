//! `evasion`: a pursuit-evasion reinforcement-learning engine.
//!
//! A seeded simulator of N cooperating pursuers against one evader (Zhu, Zhang, Sun, "MAPEDQN"),
//! the evader learners that run on it, and the tools to train, evaluate and compare them.
//!
//! Layers, each depending only on those above it: [`persist`] (files) → [`scenario`] (checked
//! configuration) → [`sim`] (the pure game) → [`agents`] (traits, baselines, planner, policy
//! files) → [`analysis`] (statistics) → [`learn`] (the learners and the trainer) → [`record`]
//! (recordings) → [`experiment`] (runs, evaluation, comparison) → the apps [`dashboard`] and
//! [`cli`], which only wire and print.

#![deny(unsafe_op_in_unsafe_fn)]
#![warn(clippy::undocumented_unsafe_blocks)]

pub mod agents;
pub mod analysis;
#[cfg(feature = "cli")]
pub mod cli;
#[cfg(feature = "dashboard")]
pub mod dashboard;
pub mod experiment;
pub mod learn;
pub mod persist;
#[cfg(feature = "record")]
pub mod record;
pub mod scenario;
pub mod sim;

// The surface a Rust user needs, at the root; the modules hold the rest.
pub use agents::policy::{LearnerKind, PolicyError, PolicyFile, Provenance, ScenarioFacts};
pub use agents::{ActMode, Agent, BaselineKind, Learner, Percept, Transition};
pub use experiment::eval::{evaluate, evaluate_policy, EvalAgent, EvalSettings, EvalSummary};
pub use experiment::run::train;
pub use experiment::{compare, CompareSpec, ExperimentError, RunRequest};
pub use learn::dqn::agent::{Dqn, DqnConfig};
pub use learn::presets::{LearnerConfig, Preset};
pub use learn::qtable::{QTable, QTableConfig};
pub use learn::registry::{build_learner, PlayerName};
pub use learn::train::Trainer;
#[cfg(feature = "record")]
pub use record::McapRecorder;
pub use scenario::{Scenario, ScenarioError};
pub use sim::batch::{BatchEnv, BatchOutput};
pub use sim::{Action, Env, Outcome, StepResult, World};
