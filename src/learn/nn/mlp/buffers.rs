//! The buffers a network's passes write into, allocated once: a batched [`Workspace`], the
//! single-sample [`SingleWorkspace`] of the greedy action, and the [`Gradients`].

use super::*;

/// Buffers for batched forward and backward passes of one network shape, for
/// batches of up to `max_batch` samples. Allocated once, reused every step.
///
/// Pre-activations are not stored separately: the backward pass only needs
/// ReLU's derivative `[z > 0]`, which equals `[relu(z) > 0]`. All buffers
/// have zero column padding (see `padded_zeros`), so the type is not `Clone`;
/// build another with [`Workspace::new`].
#[derive(Debug)]
pub struct Workspace {
    pub(super) sizes: Vec<usize>,
    pub(super) max_batch: usize,
    pub(super) batch: usize,
    /// `acts[0]` is a copy of the input, `acts[l + 1]` the output of layer
    /// `l` (post-ReLU for hidden layers, the raw Q-values for the last).
    pub(super) acts: Vec<Mat<f32>>,
    /// `deltas[l]` is dL/dz_l for hidden layer `l` (`sizes[l + 1] x max_batch`).
    pub(super) deltas: Vec<Mat<f32>>,
    /// Copy of the caller's dL/d(output), the output layer's delta.
    pub(super) d_output: Mat<f32>,
}

impl Workspace {
    /// Buffers for `mlp`'s shape and batches of up to `max_batch` samples.
    pub fn new(mlp: &Mlp, max_batch: usize) -> Self {
        let sizes = mlp.sizes.clone();
        let acts = sizes.iter().map(|&n| padded_zeros(n, max_batch)).collect();
        let deltas = sizes[1..sizes.len() - 1]
            .iter()
            .map(|&n| padded_zeros(n, max_batch))
            .collect();
        let d_output = padded_zeros(mlp.n_outputs(), max_batch);
        Self {
            sizes,
            max_batch,
            batch: 0,
            acts,
            deltas,
            d_output,
        }
    }

    /// Largest batch this workspace holds.
    pub fn max_batch(&self) -> usize {
        self.max_batch
    }

    /// Batch size of the last forward pass (0 before any).
    pub fn batch(&self) -> usize {
        self.batch
    }

    /// Output of the last forward pass: `n_outputs x batch`, sample `j`'s
    /// Q-values in column `j`.
    pub fn output(&self) -> MatRef<'_, f32> {
        self.acts
            .last()
            .expect("at least input and output")
            .as_ref()
            .subcols(0, self.batch)
    }

    /// Activation `k` of the last forward pass (`0` = input copy, last =
    /// output), `sizes[k] x batch`.
    pub fn activation(&self, k: usize) -> MatRef<'_, f32> {
        self.acts[k].as_ref().subcols(0, self.batch)
    }
}

/// Two ping-pong buffers for the allocation-free single-observation path
/// ([`Mlp::q_values`], [`Mlp::argmax`]).
#[derive(Debug, Clone)]
pub struct SingleWorkspace {
    pub(super) width: usize,
    pub(super) ping: Vec<f32>,
    pub(super) pong: Vec<f32>,
}

impl SingleWorkspace {
    /// Buffers wide enough for every layer of `mlp`.
    pub fn new(mlp: &Mlp) -> Self {
        let width = mlp.max_width();
        Self {
            width,
            ping: vec![0.0; width],
            pong: vec![0.0; width],
        }
    }
}

/// Gradients of a loss with respect to every parameter of an [`Mlp`], in the
/// same shapes as the parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Gradients {
    pub(crate) sizes: Vec<usize>,
    pub(crate) weights: Vec<Mat<f32>>,
    pub(crate) biases: Vec<Vec<f32>>,
}

impl Gradients {
    /// Zero gradients shaped like `mlp`'s parameters.
    pub fn new(mlp: &Mlp) -> Self {
        let zeros = Mlp::zeros(&mlp.sizes).expect("sizes of an existing Mlp are valid");
        Self {
            sizes: zeros.sizes,
            weights: zeros.weights,
            biases: zeros.biases,
        }
    }

    /// dL/dW_l, same shape as [`Mlp::weight`].
    pub fn weight(&self, l: usize) -> MatRef<'_, f32> {
        self.weights[l].as_ref()
    }

    /// dL/db_l, same length as [`Mlp::bias`].
    pub fn bias(&self, l: usize) -> &[f32] {
        &self.biases[l]
    }

    /// Global L2 norm over all tensors, `sqrt(sum of every squared entry)`,
    /// accumulated in `f64` so large nets do not lose small entries.
    pub fn global_norm(&self) -> f32 {
        let mut sum = 0.0f64;
        for w in &self.weights {
            for j in 0..w.ncols() {
                sum += kernels::sum_squares(w.col_as_slice(j));
            }
        }
        for b in &self.biases {
            sum += kernels::sum_squares(b);
        }
        sum.sqrt() as f32
    }

    /// Multiplies every gradient by `factor`.
    pub fn scale(&mut self, factor: f32) {
        for w in &mut self.weights {
            for j in 0..w.ncols() {
                kernels::scale(w.col_as_slice_mut(j), factor);
            }
        }
        for b in &mut self.biases {
            kernels::scale(b, factor);
        }
    }

    /// Rescales all gradients together so that their global L2 norm is at
    /// most `max_norm`; returns the norm before clipping. Scaling the whole
    /// set (rather than each tensor) keeps the update's direction.
    pub fn clip_global_norm(&mut self, max_norm: f32) -> f32 {
        let norm = self.global_norm();
        // Same small guard as PyTorch's clip_grad_norm_, so a zero norm
        // never divides.
        let factor = max_norm / (norm + 1e-6);
        if factor < 1.0 {
            self.scale(factor);
        }
        norm
    }
}
