//! Numeric core of the DQN: a hand-written multilayer perceptron on `faer`, its
//! Adam optimiser, the TD loss of the paper's eq. 14, the Q-value head (plain or dueling) and
//! the replay buffer.
//!
//! Everything here is built around buffers that are allocated once (a
//! [`mlp::Workspace`] per network and batch size, a [`mlp::Gradients`], the
//! [`adam::Adam`] moments, a [`replay::Batch`]) so that acting and learning
//! allocate nothing per step. Samples are laid out one per *column*
//! (activations are `width x batch`), which is the layout faer's kernels like.
//!
//! [`agent`] ties them together: the learner (epsilon schedule, target sync
//! cadence, Double-DQN switch) and the greedy player of a saved policy.

pub mod adam;
pub mod agent;
pub mod head;
pub(crate) mod kernels;
pub mod loss;
pub mod mlp;
pub mod prioritized;
pub mod replay;
