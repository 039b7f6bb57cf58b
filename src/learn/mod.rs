//! Learners: the Q-table (eq. 13) and its discretizers, the network the DQN and PQN share, the
//! DQN (eq. 14), PQN, the step-wise trainer with the reward schedule, the presets, distillation of
//! the planner, the registry that turns a name or a policy file into a player, and the warm start
//! of a learner from a policy.

pub mod demonstrations;
pub mod distill;
pub mod dqn;
pub(crate) mod held;
pub mod linear;
pub mod nn;
pub mod pqn;
pub mod presets;
pub mod qtable;
pub mod registry;
pub mod train;
pub mod warm_start;
