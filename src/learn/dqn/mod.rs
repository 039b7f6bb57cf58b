//! Numeric core of the DQN on the shared network ([`crate::learn::nn`]): the TD loss of the
//! paper's eq. 14 (and its Munchausen and quantile variants), the Q-value head (plain, dueling or
//! quantile), the margin loss towards a guide network and the replay buffer.
//!
//! Like the network's buffers, a [`replay::Batch`] is allocated once so that acting and learning
//! allocate nothing per step. Samples are laid out one per
//! *column* (activations are `width x batch`), which is the layout faer's kernels like.
//!
//! [`agent`] ties them together: the learner (epsilon schedule, target sync
//! cadence, Double-DQN switch) and the greedy player of a saved policy.

pub mod agent;
pub mod guide;
pub mod head;
pub mod loss;
pub mod munchausen;
pub mod net;
pub mod prioritized;
pub mod quantile;
pub mod replay;
