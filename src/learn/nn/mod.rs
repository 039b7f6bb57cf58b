//! The learners' network: a hand-written multilayer perceptron on `faer` ([`mlp`]), the same
//! network with a LayerNorm after every hidden layer ([`norm_mlp`]), their Adam optimiser
//! ([`adam`]) and the element-wise kernels both run on. The DQN (eq. 14), PQN, the distillation
//! of the planner and the warm start all build on it.
//!
//! Everything here is built around buffers that are allocated once (a [`mlp::Workspace`] per
//! network and batch size, a [`mlp::Gradients`], the [`adam::Adam`] moments) so that acting and
//! learning allocate nothing per step. Samples are laid out one per *column* (activations are
//! `width x batch`), which is the layout faer's kernels like.

pub mod adam;
pub(crate) mod kernels;
pub mod mlp;
pub mod norm_mlp;

/// Most hidden layers a learner's network may have.
pub const MAX_HIDDEN_LAYERS: usize = 16;
/// Widest hidden layer a learner's network may have (a 4096 x 4096 layer is 64 MB of weights).
pub const MAX_WIDTH: usize = 4096;
