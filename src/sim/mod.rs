//! The game: a pure, seeded simulator of N pursuers against one evader (paper §II-IV).

pub mod batch;
mod block;
pub mod capture;
pub mod dynamics;
pub mod env;
mod game;
pub(crate) mod lanes;
pub(crate) mod num;
pub mod observation;
pub mod pursuit;
pub mod reward;
pub mod robot;
mod rules;
pub mod seeds;
mod transition;
pub mod vec2;
pub mod voronoi;
pub mod world;

pub use env::{Action, Env, StepResult};
pub use vec2::Vec2;
pub use world::{AgentState, Outcome, World};
