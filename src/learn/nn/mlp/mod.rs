//! A fully connected ReLU network (`f32`) with a hand-written backward pass.
//!
//! Layer `l` maps width `sizes[l]` to width `sizes[l + 1]`:
//! `z_l = W_l a_l + b_l`, `a_{l+1} = relu(z_l)` for hidden layers, and the last
//! layer is linear (its `z` is the Q-value output). `W_l` is a faer
//! `Mat<f32>` of shape `sizes[l + 1] x sizes[l]` (out x in).
//!
//! Batches are stored one sample per column, so a batch of `B` inputs is a
//! `sizes[0] x B` matrix and every activation is `width x B`.
//!
//! # Allocation
//!
//! [`Mlp::forward`], [`Mlp::backward`], [`Mlp::q_values`], [`Mlp::argmax`],
//! [`Gradients::clip_global_norm`], [`Mlp::copy_from`] and [`Mlp::polyak_from`]
//! never allocate. One caveat comes from faer itself: on x86-64 with AVX2 or
//! AVX-512, products larger than 16x16x16 go to `private-gemm-x86`, which keeps
//! a per-thread packing buffer in a `thread_local!` that it allocates the first
//! time a thread runs such a product (and reuses afterwards). So the first
//! large product on a thread allocates once inside faer, and nothing after
//! it does. `tests/it/alloc_free.rs` primes that buffer with one bare faer
//! product and then checks that 200 updates, from the very first, plus
//! greedy actions and replay sampling, allocate nothing.
//!
//! # Storage padding
//!
//! Every matrix faer multiplies from the left here (weights, workspace
//! buffers) is allocated with zeroed column padding; see `padded_zeros` for
//! why that matters for speed.
//!
//! # Parameter order
//!
//! Whenever parameters are flattened (save files, [`Mlp::to_flat`], the Adam
//! moments) the order is fixed: `W_0, b_0, W_1, b_1, ...`, each weight matrix
//! in column-major order (element `(i, j)` of an `out x in` matrix at
//! `j * out + i`). The flat vector and the snapshot ([`MlpParams`]) are written and checked
//! in `params`.

mod buffers;
mod params;

pub use buffers::{Gradients, SingleWorkspace, Workspace};
pub use params::{MlpError, MlpParams};

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use rand::Rng;

use super::kernels;

fn check_sizes(sizes: &[usize]) -> Result<(), MlpError> {
    if sizes.len() < 2 {
        return Err(MlpError::TooFewLayers { got: sizes.len() });
    }
    if let Some(index) = sizes.iter().position(|&s| s == 0) {
        return Err(MlpError::ZeroWidth { index });
    }
    Ok(())
}

/// Number of parameters (all weights and biases) of a network with these layer sizes.
pub fn param_count(sizes: &[usize]) -> usize {
    sizes.windows(2).map(|w| w[1] * w[0] + w[1]).sum()
}

/// A zero `rows x cols` matrix whose column padding is zero as well.
///
/// faer pads every column to a multiple of 16 `f32` (64 bytes) and leaves the
/// padding uninitialised (`Mat::zeros` and `Clone` write only the visible
/// rows). Its AVX-512 GEMM kernels load whole 16-lane columns of the left
/// operand and drop the extra lanes at the store, so whatever bytes sit in
/// the padding still go through the FMAs; when they happen to be subnormal
/// floats every FMA takes a microcode assist and a [20, 64, 64, 5] update
/// ran 4x slower, depending on heap history. Allocating the padded height
/// as zeros and truncating keeps the padding zero, and nothing in this
/// module ever writes past the visible rows.
pub(crate) fn padded_zeros(rows: usize, cols: usize) -> Mat<f32> {
    let mut mat = Mat::zeros(rows.next_multiple_of(16), cols);
    mat.truncate(rows, cols);
    mat
}

/// A multilayer perceptron: ReLU hidden layers, linear output, `f32` parameters.
///
/// Every weight matrix is used as the left operand of a faer product, so
/// its storage padding is kept zero (see `padded_zeros`); `Clone` is
/// implemented by hand for that reason.
#[derive(Debug, PartialEq)]
pub struct Mlp {
    pub(crate) sizes: Vec<usize>,
    /// `weights[l]` is `sizes[l + 1] x sizes[l]`.
    pub(crate) weights: Vec<Mat<f32>>,
    /// `biases[l]` has `sizes[l + 1]` entries.
    pub(crate) biases: Vec<Vec<f32>>,
}

impl Mlp {
    /// A network with layer widths `sizes` (e.g. `[20, 64, 64, 5]`), randomly
    /// initialised from `rng`.
    ///
    /// Layers that feed a ReLU get He/Kaiming-uniform weights,
    /// `U(-sqrt(6 / fan_in), sqrt(6 / fan_in))`, which keeps the activation
    /// variance roughly constant through ReLUs (He et al. 2015); the linear
    /// output layer uses the gain-1 version `sqrt(3 / fan_in)` so initial
    /// Q-values stay of the order of the inputs. Biases start at zero.
    pub fn new(sizes: &[usize], rng: &mut impl Rng) -> Result<Self, MlpError> {
        let mut mlp = Self::zeros(sizes)?;
        let n_layers = mlp.n_layers();
        for (l, w) in mlp.weights.iter_mut().enumerate() {
            let fan_in = w.ncols() as f32;
            let gain = if l + 1 < n_layers { 6.0 } else { 3.0 };
            let bound = (gain / fan_in).sqrt();
            for j in 0..w.ncols() {
                for x in w.col_as_slice_mut(j) {
                    *x = rng.random_range(-bound..bound);
                }
            }
        }
        Ok(mlp)
    }

    /// A network with layer widths `sizes` and every parameter zero (useful
    /// for setting weights by hand).
    pub fn zeros(sizes: &[usize]) -> Result<Self, MlpError> {
        check_sizes(sizes)?;
        let weights = sizes.windows(2).map(|w| padded_zeros(w[1], w[0])).collect();
        let biases = sizes[1..].iter().map(|&n| vec![0.0; n]).collect();
        Ok(Self {
            sizes: sizes.to_vec(),
            weights,
            biases,
        })
    }

    /// Layer widths, input first, output last.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Number of weight layers (`sizes().len() - 1`).
    pub fn n_layers(&self) -> usize {
        self.weights.len()
    }

    /// Input width (observation size).
    pub fn n_inputs(&self) -> usize {
        self.sizes[0]
    }

    /// Output width (number of actions).
    pub fn n_outputs(&self) -> usize {
        *self.sizes.last().expect("sizes has at least two entries")
    }

    /// Width of the widest layer, input and output included.
    pub fn max_width(&self) -> usize {
        *self.sizes.iter().max().expect("sizes is non-empty")
    }

    /// Total number of parameters.
    pub fn n_params(&self) -> usize {
        param_count(&self.sizes)
    }

    /// Weight matrix of layer `l` (`sizes[l + 1] x sizes[l]`).
    pub fn weight(&self, l: usize) -> MatRef<'_, f32> {
        self.weights[l].as_ref()
    }

    /// Mutable weight matrix of layer `l`.
    pub fn weight_mut(&mut self, l: usize) -> MatMut<'_, f32> {
        self.weights[l].as_mut()
    }

    /// Bias vector of layer `l` (`sizes[l + 1]` entries).
    pub fn bias(&self, l: usize) -> &[f32] {
        &self.biases[l]
    }

    /// Mutable bias vector of layer `l`.
    pub fn bias_mut(&mut self, l: usize) -> &mut [f32] {
        &mut self.biases[l]
    }

    /// Batched forward pass: `input` is `n_inputs x B` (one sample per
    /// column, any strides) with `B <= ws.max_batch()`. The result is left in
    /// `ws` ([`Workspace::output`], `n_outputs x B`) together with everything
    /// [`Mlp::backward`] needs.
    ///
    /// # Panics
    /// If `ws` was built for other sizes, or the input has the wrong number of
    /// rows or too many columns.
    pub fn forward(&self, input: MatRef<'_, f32>, ws: &mut Workspace) {
        assert_eq!(
            ws.sizes, self.sizes,
            "workspace built for another network shape"
        );
        assert_eq!(
            input.nrows(),
            self.n_inputs(),
            "input rows must equal the input width"
        );
        let batch = input.ncols();
        assert!(
            batch <= ws.max_batch,
            "batch {batch} exceeds workspace capacity {}",
            ws.max_batch
        );
        ws.batch = batch;
        // The input is copied so that `backward` can form dW_0 = delta_0 x^T
        // without the caller having to hand the same input back.
        ws.acts[0].as_mut().subcols_mut(0, batch).copy_from(input);

        let n_layers = self.n_layers();
        for l in 0..n_layers {
            let (done, todo) = ws.acts.split_at_mut(l + 1);
            let src = done[l].as_ref().subcols(0, batch);
            let dst = &mut todo[0];
            matmul(
                dst.as_mut().subcols_mut(0, batch),
                Accum::Replace,
                self.weights[l].as_ref(),
                src,
                1.0,
                Par::Seq,
            );
            // Bias add and ReLU fused in one pass over the product.
            kernels::bias_act(dst, &self.biases[l], batch, l + 1 < n_layers);
        }
    }

    /// Backward pass for the batch of the last [`Mlp::forward`] on `ws`.
    ///
    /// `d_output` is dL/d(output), `n_outputs x B` (any strides); any batch
    /// averaging must already be in it. Writes dL/dW_l and dL/db_l for every
    /// layer into `grads`, overwriting what was there.
    ///
    /// # Panics
    /// On shape mismatches.
    pub fn backward(&self, ws: &mut Workspace, d_output: MatRef<'_, f32>, grads: &mut Gradients) {
        assert_eq!(
            ws.sizes, self.sizes,
            "workspace built for another network shape"
        );
        assert_eq!(
            grads.sizes, self.sizes,
            "gradients built for another network shape"
        );
        let batch = ws.batch;
        assert_eq!(
            (d_output.nrows(), d_output.ncols()),
            (self.n_outputs(), batch),
            "d_output must be n_outputs x batch of the last forward"
        );
        // Copied into the workspace's own buffer, whose zero column padding
        // keeps faer's kernels fast (see `padded_zeros`); it is 5 x 64
        // floats for the usual net, far cheaper than the products.
        ws.d_output
            .as_mut()
            .subcols_mut(0, batch)
            .copy_from(d_output);

        let n_layers = self.n_layers();
        for l in (0..n_layers).rev() {
            // deltas[k] holds dL/dz_k for hidden layer k; the output layer's
            // delta is the caller's d_output.
            let (lower, upper) = ws.deltas.split_at_mut(l);
            let delta = if l + 1 == n_layers {
                ws.d_output.as_ref().subcols(0, batch)
            } else {
                upper[0].as_ref().subcols(0, batch)
            };
            let a_in = ws.acts[l].as_ref().subcols(0, batch);
            let prev = lower.last_mut();
            let d_input = prev.map(|p| p.as_mut().subcols_mut(0, batch));
            self.layer_backward(l, delta, a_in, grads, d_input);
            if l > 0 {
                // Through the ReLU that made a_l: relu'(z) = [z > 0] = [relu(z) > 0], so the
                // stored activation doubles as the mask and pre-activations need not be kept.
                kernels::relu_mask(&mut lower[l - 1], &ws.acts[l], batch);
            }
        }
    }

    /// Layer `l`'s part of a backward pass, given `delta` = dL/dz_l and the layer's input `a_in`
    /// (one sample per column): dL/dW_l = delta a_in^T and dL/db_l (both summed over the batch)
    /// into `grads`, and dL/da_l = W_l^T delta into `d_input` if given (the layers below).
    pub(crate) fn layer_backward(
        &self,
        l: usize,
        delta: MatRef<'_, f32>,
        a_in: MatRef<'_, f32>,
        grads: &mut Gradients,
        d_input: Option<MatMut<'_, f32>>,
    ) {
        matmul(
            grads.weights[l].as_mut(),
            Accum::Replace,
            delta,
            a_in.transpose(),
            1.0,
            Par::Seq,
        );
        let db = &mut grads.biases[l];
        db.fill(0.0);
        for j in 0..delta.ncols() {
            let col = delta
                .col(j)
                .try_as_col_major()
                .expect("unit row stride")
                .as_slice();
            for (g, &d) in db.iter_mut().zip(col) {
                *g += d;
            }
        }
        if let Some(d_input) = d_input {
            matmul(
                d_input,
                Accum::Replace,
                self.weights[l].as_ref().transpose(),
                delta,
                1.0,
                Par::Seq,
            );
        }
    }

    /// Q-values for one observation, written into `out` (`n_outputs` long).
    ///
    /// A hand loop rather than faer's matvec: at batch 1 the per-call
    /// dispatch of a general product costs about as much as the arithmetic,
    /// and zero ReLU outputs (typically half of them) can skip their weight
    /// column. The loops are AVX2-compiled when the CPU has it.
    ///
    /// # Panics
    /// If `obs` or `out` has the wrong length or `ws` is too small.
    pub fn q_values(&self, obs: &[f32], ws: &mut SingleWorkspace, out: &mut [f32]) {
        assert_eq!(
            obs.len(),
            self.n_inputs(),
            "observation length must equal the input width"
        );
        assert_eq!(
            out.len(),
            self.n_outputs(),
            "output length must equal the action count"
        );
        let last = self.run_single(obs, ws);
        out.copy_from_slice(&last[..self.n_outputs()]);
    }

    /// Greedy action for one observation: the index of the largest Q-value
    /// (the lowest index among ties; NaNs never win).
    ///
    /// # Panics
    /// If `obs` has the wrong length or `ws` is too small.
    pub fn argmax(&self, obs: &[f32], ws: &mut SingleWorkspace) -> usize {
        assert_eq!(
            obs.len(),
            self.n_inputs(),
            "observation length must equal the input width"
        );
        let n_out = self.n_outputs();
        argmax(&self.run_single(obs, ws)[..n_out])
    }

    /// Runs one observation through the network using the two ping-pong
    /// buffers of `ws`; returns the buffer holding the output (first
    /// `n_outputs` entries).
    fn run_single<'w>(&self, obs: &[f32], ws: &'w mut SingleWorkspace) -> &'w [f32] {
        assert!(
            ws.width >= self.max_width(),
            "single workspace too small for this network"
        );
        let n_layers = self.n_layers();
        let SingleWorkspace { ping, pong, .. } = ws;
        let (mut src, mut dst): (&mut Vec<f32>, &mut Vec<f32>) = (ping, pong);
        src[..obs.len()].copy_from_slice(obs);
        for l in 0..n_layers {
            kernels::dense_single(
                &self.weights[l],
                &self.biases[l],
                src,
                dst,
                l + 1 < n_layers,
            );
            std::mem::swap(&mut src, &mut dst);
        }
        src
    }

    /// Hard target-network sync: copies every parameter of `other`.
    ///
    /// # Panics
    /// If the two networks have different sizes.
    pub fn copy_from(&mut self, other: &Mlp) {
        assert_eq!(
            self.sizes, other.sizes,
            "copy_from between different network shapes"
        );
        for (w, ow) in self.weights.iter_mut().zip(&other.weights) {
            w.as_mut().copy_from(ow.as_ref());
        }
        for (b, ob) in self.biases.iter_mut().zip(&other.biases) {
            b.copy_from_slice(ob);
        }
    }

    /// Soft (Polyak) target sync: `self <- tau * other + (1 - tau) * self`
    /// for every parameter. `tau = 1` is a hard copy, `tau = 0` leaves `self`.
    ///
    /// # Panics
    /// If the two networks have different sizes.
    pub fn polyak_from(&mut self, other: &Mlp, tau: f32) {
        assert_eq!(
            self.sizes, other.sizes,
            "polyak_from between different network shapes"
        );
        let keep = 1.0 - tau;
        let mix = |dst: &mut [f32], src: &[f32]| {
            for (d, &s) in dst.iter_mut().zip(src) {
                *d = tau * s + keep * *d;
            }
        };
        for (w, ow) in self.weights.iter_mut().zip(&other.weights) {
            for j in 0..w.ncols() {
                mix(w.col_as_slice_mut(j), ow.col_as_slice(j));
            }
        }
        for (b, ob) in self.biases.iter_mut().zip(&other.biases) {
            mix(b, ob);
        }
    }
}

impl Clone for Mlp {
    fn clone(&self) -> Self {
        // Not derived: faer's `Mat::clone` leaves the column padding
        // uninitialised (see `padded_zeros`).
        let mut copy = Mlp::zeros(&self.sizes).expect("sizes of an existing Mlp are valid");
        copy.copy_from(self);
        copy
    }
}

/// Index of the largest value (lowest index among ties; NaNs never win
/// unless every value is NaN, in which case 0).
pub fn argmax(values: &[f32]) -> usize {
    let mut best = 0;
    let mut best_value = f32::NEG_INFINITY;
    for (i, &v) in values.iter().enumerate() {
        if v > best_value {
            best = i;
            best_value = v;
        }
    }
    best
}

#[cfg(test)]
mod tests;
