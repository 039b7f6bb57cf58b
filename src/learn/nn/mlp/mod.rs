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
//! `j * out + i`).

mod buffers;

pub use buffers::{Gradients, SingleWorkspace, Workspace};

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use rand::Rng;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::kernels;

/// Ways an MLP can be built or loaded wrongly.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum MlpError {
    /// Fewer than two layer sizes (an input and an output) were given.
    #[error("an MLP needs at least an input and an output size, got {got} sizes")]
    TooFewLayers {
        /// Number of sizes given.
        got: usize,
    },
    /// A layer of width zero.
    #[error("layer size {index} is zero")]
    ZeroWidth {
        /// Position in `sizes` of the zero.
        index: usize,
    },
    /// A flat parameter vector of the wrong length.
    #[error("flat parameter vector has {got} values, the sizes need {expected}")]
    FlatLength {
        /// Length implied by the sizes.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A snapshot whose number of weight or bias tensors does not match its sizes.
    #[error("snapshot has {got} {what} tensors, its sizes need {expected}")]
    TensorCount {
        /// `"weight"` or `"bias"`.
        what: &'static str,
        /// Tensor count implied by the sizes.
        expected: usize,
        /// Tensor count given.
        got: usize,
    },
    /// A snapshot tensor of the wrong length.
    #[error("{what} tensor of layer {layer} has {got} values, expected {expected}")]
    TensorLength {
        /// `"weight"` or `"bias"`.
        what: &'static str,
        /// Layer index.
        layer: usize,
        /// Length implied by the sizes.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A snapshot parameter that is NaN or infinite.
    #[error("{what} tensor of layer {layer} holds {value}, parameters must be finite")]
    NonFinite {
        /// `"weight"` or `"bias"`.
        what: &'static str,
        /// Layer index.
        layer: usize,
        /// The first such value, as written.
        value: String,
    },
}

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

    /// Appends every parameter to `out` (after clearing it) in the fixed
    /// order of the module docs. Allocates only if `out` lacks capacity.
    pub fn to_flat(&self, out: &mut Vec<f32>) {
        out.clear();
        out.reserve(self.n_params());
        for (w, b) in self.weights.iter().zip(&self.biases) {
            for j in 0..w.ncols() {
                out.extend_from_slice(w.col_as_slice(j));
            }
            out.extend_from_slice(b);
        }
    }

    /// Overwrites every parameter from a flat vector in the order of
    /// [`Mlp::to_flat`].
    pub fn load_flat(&mut self, flat: &[f32]) -> Result<(), MlpError> {
        let expected = self.n_params();
        if flat.len() != expected {
            return Err(MlpError::FlatLength {
                expected,
                got: flat.len(),
            });
        }
        let mut rest = flat;
        for (w, b) in self.weights.iter_mut().zip(&mut self.biases) {
            let rows = w.nrows();
            for j in 0..w.ncols() {
                let (col, tail) = rest.split_at(rows);
                w.col_as_slice_mut(j).copy_from_slice(col);
                rest = tail;
            }
            let (bias, tail) = rest.split_at(b.len());
            b.copy_from_slice(bias);
            rest = tail;
        }
        Ok(())
    }

    /// Builds a network of layer widths `sizes` from a flat parameter vector
    /// in the order of [`Mlp::to_flat`].
    pub fn from_flat(sizes: &[usize], flat: &[f32]) -> Result<Self, MlpError> {
        let mut mlp = Self::zeros(sizes)?;
        mlp.load_flat(flat)?;
        Ok(mlp)
    }

    /// A plain, serialisable snapshot of the parameters.
    pub fn to_params(&self) -> MlpParams {
        let weights = self
            .weights
            .iter()
            .map(|w| {
                let mut flat = Vec::with_capacity(w.nrows() * w.ncols());
                for j in 0..w.ncols() {
                    flat.extend_from_slice(w.col_as_slice(j));
                }
                flat
            })
            .collect();
        MlpParams {
            sizes: self.sizes.clone(),
            weights,
            biases: self.biases.clone(),
        }
    }

    /// Rebuilds a network from a snapshot, checking every tensor's length.
    pub fn from_params(params: &MlpParams) -> Result<Self, MlpError> {
        check_sizes(&params.sizes)?;
        // The tensors must match the sizes before anything is allocated from the sizes: a damaged
        // size (say 2^46) would otherwise ask for more memory than exists.
        let n_layers = params.sizes.len() - 1;
        if params.weights.len() == n_layers && params.biases.len() == n_layers {
            for (l, w) in params.sizes.windows(2).enumerate() {
                let expected = w[1].saturating_mul(w[0]);
                if params.weights[l].len() != expected {
                    return Err(MlpError::TensorLength {
                        what: "weight",
                        layer: l,
                        expected,
                        got: params.weights[l].len(),
                    });
                }
            }
        }
        // Updates of finite gradients with a clipped norm keep every parameter finite; a NaN
        // would make every greedy choice the first action (`argmax` lets no NaN win).
        for (what, tensors) in [("weight", &params.weights), ("bias", &params.biases)] {
            for (layer, tensor) in tensors.iter().enumerate() {
                if let Some(&value) = tensor.iter().find(|x| !x.is_finite()) {
                    return Err(MlpError::NonFinite {
                        what,
                        layer,
                        value: value.to_string(),
                    });
                }
            }
        }
        let mut mlp = Self::zeros(&params.sizes)?;
        let n_layers = mlp.n_layers();
        for (what, got) in [
            ("weight", params.weights.len()),
            ("bias", params.biases.len()),
        ] {
            if got != n_layers {
                return Err(MlpError::TensorCount {
                    what,
                    expected: n_layers,
                    got,
                });
            }
        }
        for l in 0..n_layers {
            let w = &mut mlp.weights[l];
            let (rows, cols) = (w.nrows(), w.ncols());
            let flat = &params.weights[l];
            if flat.len() != rows * cols {
                return Err(MlpError::TensorLength {
                    what: "weight",
                    layer: l,
                    expected: rows * cols,
                    got: flat.len(),
                });
            }
            for j in 0..cols {
                w.col_as_slice_mut(j)
                    .copy_from_slice(&flat[j * rows..(j + 1) * rows]);
            }
            let bias = &params.biases[l];
            if bias.len() != rows {
                return Err(MlpError::TensorLength {
                    what: "bias",
                    layer: l,
                    expected: rows,
                    got: bias.len(),
                });
            }
            mlp.biases[l].copy_from_slice(bias);
        }
        Ok(mlp)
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

/// Plain snapshot of an [`Mlp`] for policy files and checkpoints.
///
/// `weights[l]` is layer `l`'s `sizes[l + 1] x sizes[l]` matrix flattened
/// column-major (element `(i, j)` at `j * sizes[l + 1] + i`); `biases[l]` has
/// `sizes[l + 1]` entries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MlpParams {
    /// Layer widths, input first.
    pub sizes: Vec<usize>,
    /// Per-layer weights, column-major.
    pub weights: Vec<Vec<f32>>,
    /// Per-layer biases.
    pub biases: Vec<Vec<f32>>,
}

impl From<&Mlp> for MlpParams {
    fn from(mlp: &Mlp) -> Self {
        mlp.to_params()
    }
}

impl TryFrom<&MlpParams> for Mlp {
    type Error = MlpError;

    fn try_from(params: &MlpParams) -> Result<Self, MlpError> {
        Mlp::from_params(params)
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
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn rand_input(rows: usize, cols: usize, rng: &mut impl Rng) -> Mat<f32> {
        Mat::from_fn(rows, cols, |_, _| rng.random_range(-1.0f32..1.0))
    }

    /// 0.5 * sum of squared outputs minus targets, divided by the batch,
    /// computed in f64 from the f32 outputs.
    fn mse_loss(out: MatRef<'_, f32>, target: &Mat<f32>) -> f64 {
        let mut sum = 0.0;
        for j in 0..out.ncols() {
            for i in 0..out.nrows() {
                let d = f64::from(out[(i, j)]) - f64::from(target[(i, j)]);
                sum += 0.5 * d * d;
            }
        }
        sum / out.ncols() as f64
    }

    fn relu_masks(ws: &Workspace, n_layers: usize) -> Vec<bool> {
        let mut masks = Vec::new();
        for k in 1..n_layers {
            let a = ws.activation(k);
            for j in 0..a.ncols() {
                for i in 0..a.nrows() {
                    masks.push(a[(i, j)] > 0.0);
                }
            }
        }
        masks
    }

    /// Finite-difference check of every weight and bias of every layer.
    ///
    /// Why f32 with eps = 1e-2 is sound here: while no ReLU changes state,
    /// the output is an affine function of any *single* parameter (the
    /// layers after it are a fixed linear map, those before it feed it a
    /// fixed input), so the MSE loss is exactly quadratic in it and the
    /// central difference has no truncation error at all. The only error is
    /// f32 rounding of the loss, ~1e-7 relative on L ~ 1 divided by 2 eps,
    /// i.e. a few 1e-6 absolute. The test asserts that no ReLU flips under
    /// any perturbation (so there is no kink within eps), and that each
    /// tensor has a non-trivial gradient so no check is vacuous. The
    /// tolerance 2e-4 + 1e-3 |g| leaves ~50x margin over the rounding error
    /// yet catches any real mistake (a wrong transpose, mask or batch
    /// factor shifts gradients by O(|g|)).
    #[test]
    fn gradient_matches_finite_differences_for_every_tensor() {
        let sizes = [3, 4, 4, 2];
        let batch = 3;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut mlp = Mlp::new(&sizes, &mut rng).unwrap();
        // Non-zero biases so their gradients matter too.
        for l in 0..mlp.n_layers() {
            for b in mlp.bias_mut(l) {
                *b = rng.random_range(-0.3..0.3);
            }
        }
        let input = rand_input(3, batch, &mut rng);
        let target = rand_input(2, batch, &mut rng);

        let mut ws = Workspace::new(&mlp, batch);
        let mut grads = Gradients::new(&mlp);
        mlp.forward(input.as_ref(), &mut ws);
        let base_masks = relu_masks(&ws, mlp.n_layers());
        // dL/dout = (out - target) / batch for L = 0.5 mean-over-batch SSE.
        let d_out = Mat::from_fn(2, batch, |i, j| {
            (ws.output()[(i, j)] - target[(i, j)]) / batch as f32
        });
        mlp.backward(&mut ws, d_out.as_ref(), &mut grads);

        let eps = 1e-2f32;
        let mut max_err = 0.0f64;
        let mut checked = 0;
        let fd_loss = |mlp: &Mlp, ws: &mut Workspace| {
            mlp.forward(input.as_ref(), ws);
            assert_eq!(
                relu_masks(ws, mlp.n_layers()),
                base_masks,
                "a ReLU flipped within eps: pick another seed"
            );
            mse_loss(ws.output(), &target)
        };
        let mut check = |analytic: f32, numeric: f64, what: &str| {
            let err = (numeric - f64::from(analytic)).abs();
            let tol = 2e-4 + 1e-3 * f64::from(analytic.abs());
            assert!(err <= tol, "{what}: analytic {analytic}, numeric {numeric}");
            max_err = max_err.max(err);
            checked += 1;
        };

        for l in 0..mlp.n_layers() {
            let (rows, cols) = (mlp.weight(l).nrows(), mlp.weight(l).ncols());
            assert!(grads.weight(l).norm_l2() > 1e-3, "weight grad {l} vacuous");
            assert!(
                grads.bias(l).iter().any(|g| g.abs() > 1e-3),
                "bias grad {l} vacuous"
            );
            for i in 0..rows {
                for j in 0..cols {
                    let orig = mlp.weight(l)[(i, j)];
                    mlp.weight_mut(l)[(i, j)] = orig + eps;
                    let up = fd_loss(&mlp, &mut ws);
                    mlp.weight_mut(l)[(i, j)] = orig - eps;
                    let down = fd_loss(&mlp, &mut ws);
                    mlp.weight_mut(l)[(i, j)] = orig;
                    let numeric = (up - down) / (2.0 * f64::from(eps));
                    check(grads.weight(l)[(i, j)], numeric, &format!("W{l}[{i},{j}]"));
                }
                let orig = mlp.bias(l)[i];
                mlp.bias_mut(l)[i] = orig + eps;
                let up = fd_loss(&mlp, &mut ws);
                mlp.bias_mut(l)[i] = orig - eps;
                let down = fd_loss(&mlp, &mut ws);
                mlp.bias_mut(l)[i] = orig;
                let numeric = (up - down) / (2.0 * f64::from(eps));
                check(grads.bias(l)[i], numeric, &format!("b{l}[{i}]"));
            }
        }
        assert_eq!(checked, param_count(&sizes));
        eprintln!("max |analytic - numeric| = {max_err:e} over {checked} parameters");
    }

    #[test]
    fn forward_matches_hand_computation() {
        // 2 -> 2 (ReLU) -> 1.
        let mut mlp = Mlp::zeros(&[2, 2, 1]).unwrap();
        // W0 = [[1, -1], [2, 0.5]], b0 = [0.5, -1]
        mlp.weight_mut(0)[(0, 0)] = 1.0;
        mlp.weight_mut(0)[(0, 1)] = -1.0;
        mlp.weight_mut(0)[(1, 0)] = 2.0;
        mlp.weight_mut(0)[(1, 1)] = 0.5;
        mlp.bias_mut(0).copy_from_slice(&[0.5, -1.0]);
        // W1 = [[3, -2]], b1 = [0.25]
        mlp.weight_mut(1)[(0, 0)] = 3.0;
        mlp.weight_mut(1)[(0, 1)] = -2.0;
        mlp.bias_mut(1)[0] = 0.25;

        // x = (1, 2): z0 = (1 - 2 + 0.5, 2 + 1 - 1) = (-0.5, 2) -> a = (0, 2)
        //   out = 3*0 - 2*2 + 0.25 = -3.75
        // x = (2, -1): z0 = (2 + 1 + 0.5, 4 - 0.5 - 1) = (3.5, 2.5)
        //   out = 10.5 - 5 + 0.25 = 5.75
        let input = Mat::from_fn(2, 2, |i, j| [[1.0, 2.0], [2.0, -1.0]][j][i]);
        let mut ws = Workspace::new(&mlp, 4);
        mlp.forward(input.as_ref(), &mut ws);
        assert_eq!(ws.batch(), 2);
        assert_eq!(ws.output()[(0, 0)], -3.75);
        assert_eq!(ws.output()[(0, 1)], 5.75);
        assert_eq!(ws.activation(1)[(0, 0)], 0.0);
        assert_eq!(ws.activation(1)[(1, 0)], 2.0);

        let mut single = SingleWorkspace::new(&mlp);
        let mut q = [0.0];
        mlp.q_values(&[1.0, 2.0], &mut single, &mut q);
        assert_eq!(q, [-3.75]);
        mlp.q_values(&[2.0, -1.0], &mut single, &mut q);
        assert_eq!(q, [5.75]);
    }

    #[test]
    fn single_path_agrees_with_batched_forward() {
        // The second shape exercises every row-block size of the single
        // path: 120 = 64 + 32 + 16 + 8, 57 = 32 + 16 + 8 + 1.
        for sizes in [[20, 64, 64, 5], [7, 120, 57, 3]] {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let mut mlp = Mlp::new(&sizes, &mut rng).unwrap();
            for l in 0..mlp.n_layers() {
                for b in mlp.bias_mut(l) {
                    *b = rng.random_range(-0.5..0.5);
                }
            }
            let n_in = sizes[0];
            let n_out = sizes[3];
            let input = rand_input(n_in, 16, &mut rng);
            let mut ws = Workspace::new(&mlp, 16);
            mlp.forward(input.as_ref(), &mut ws);
            let mut single = SingleWorkspace::new(&mlp);
            let mut q = vec![0.0; n_out];
            for j in 0..16 {
                let obs: Vec<f32> = (0..n_in).map(|i| input[(i, j)]).collect();
                mlp.q_values(&obs, &mut single, &mut q);
                for (a, &single_q) in q.iter().enumerate() {
                    let batched = ws.output()[(a, j)];
                    assert!((single_q - batched).abs() <= 1e-5 * (1.0 + batched.abs()));
                }
                let greedy = mlp.argmax(&obs, &mut single);
                assert_eq!(greedy, argmax(&q));
            }
        }
    }

    /// Whether the storage rows between `nrows` and the next multiple of 16
    /// are zero in every column.
    fn padding_is_zero(m: &Mat<f32>) -> bool {
        let padded = m.nrows().next_multiple_of(16);
        let stride = m.col_stride() as usize;
        assert!(stride >= padded, "faer padding is narrower than assumed");
        (0..m.ncols()).all(|j| {
            (m.nrows()..padded).all(|i| {
                // SAFETY: `i < stride`, so the element lies inside column j's
                // allocation; padded_zeros initialised it.
                unsafe { *m.as_ptr().add(j * stride + i) == 0.0 }
            })
        })
    }

    #[test]
    fn storage_padding_stays_zero() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mlp = Mlp::new(&[20, 50, 5], &mut rng).unwrap();
        let mut target = mlp.clone();
        target.polyak_from(&mlp, 0.5);
        let ws = Workspace::new(&mlp, 7);
        for m in mlp.weights.iter().chain(&target.weights) {
            assert!(padding_is_zero(m));
        }
        for m in ws.acts.iter().chain(&ws.deltas).chain([&ws.d_output]) {
            assert!(padding_is_zero(m));
        }
    }

    #[test]
    fn argmax_prefers_first_of_ties_and_skips_nan() {
        assert_eq!(argmax(&[1.0, 3.0, 3.0, -1.0]), 1);
        assert_eq!(argmax(&[f32::NAN, 2.0, 1.0]), 1);
        assert_eq!(argmax(&[-5.0]), 0);
    }

    #[test]
    fn copy_and_polyak_sync() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let online = Mlp::new(&[4, 8, 3], &mut rng).unwrap();
        let original = Mlp::new(&[4, 8, 3], &mut rng).unwrap();
        let mut target = original.clone();

        target.polyak_from(&online, 0.25);
        for l in 0..2 {
            let (w, ow, tw) = (original.weight(l), online.weight(l), target.weight(l));
            for i in 0..w.nrows() {
                for j in 0..w.ncols() {
                    let want = 0.25 * ow[(i, j)] + 0.75 * w[(i, j)];
                    assert!((tw[(i, j)] - want).abs() <= 1e-6);
                }
            }
            for ((&b, &ob), &tb) in original
                .bias(l)
                .iter()
                .zip(online.bias(l))
                .zip(target.bias(l))
            {
                assert!((tb - (0.25 * ob + 0.75 * b)).abs() <= 1e-6);
            }
        }

        let mut untouched = original.clone();
        untouched.polyak_from(&online, 0.0);
        assert_eq!(untouched, original);

        target.copy_from(&online);
        assert_eq!(target, online);
    }

    #[test]
    fn flat_and_snapshot_roundtrip_give_identical_outputs() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut mlp = Mlp::new(&[6, 10, 7, 3], &mut rng).unwrap();
        for l in 0..mlp.n_layers() {
            for b in mlp.bias_mut(l) {
                *b = rng.random_range(-1.0..1.0);
            }
        }
        let mut flat = Vec::new();
        mlp.to_flat(&mut flat);
        assert_eq!(flat.len(), mlp.n_params());
        assert_eq!(flat.len(), 6 * 10 + 10 + 10 * 7 + 7 + 7 * 3 + 3);
        // Column-major order: the second value is W0[1, 0].
        assert_eq!(flat[1], mlp.weight(0)[(1, 0)]);
        let from_flat = Mlp::from_flat(&[6, 10, 7, 3], &flat).unwrap();

        let json = serde_json::to_string(&mlp.to_params()).unwrap();
        let params: MlpParams = serde_json::from_str(&json).unwrap();
        let from_snapshot = Mlp::try_from(&params).unwrap();

        let input = rand_input(6, 5, &mut rng);
        let mut ws = Workspace::new(&mlp, 5);
        mlp.forward(input.as_ref(), &mut ws);
        let want = ws.output().to_owned();
        for copy in [&from_flat, &from_snapshot] {
            assert_eq!(copy, &mlp);
            copy.forward(input.as_ref(), &mut ws);
            assert_eq!(ws.output().to_owned(), want);
        }
    }

    #[test]
    fn bad_shapes_are_reported() {
        assert_eq!(
            Mlp::zeros(&[3]).unwrap_err(),
            MlpError::TooFewLayers { got: 1 }
        );
        assert_eq!(
            Mlp::zeros(&[3, 0, 2]).unwrap_err(),
            MlpError::ZeroWidth { index: 1 }
        );
        assert_eq!(
            Mlp::from_flat(&[2, 2], &[0.0; 5]).unwrap_err(),
            MlpError::FlatLength {
                expected: 6,
                got: 5
            }
        );
        let mut params = Mlp::zeros(&[2, 3, 1]).unwrap().to_params();
        params.biases[1].push(0.0);
        assert_eq!(
            Mlp::from_params(&params).unwrap_err(),
            MlpError::TensorLength {
                what: "bias",
                layer: 1,
                expected: 1,
                got: 2
            }
        );
        let mut params = Mlp::zeros(&[2, 3, 1]).unwrap().to_params();
        params.weights[1][2] = f32::INFINITY;
        assert_eq!(
            Mlp::from_params(&params).unwrap_err(),
            MlpError::NonFinite {
                what: "weight",
                layer: 1,
                value: "inf".into()
            }
        );
        params.weights[1][2] = 0.5;
        params.biases[0][1] = f32::NAN;
        assert_eq!(
            Mlp::from_params(&params).unwrap_err().to_string(),
            "bias tensor of layer 0 holds NaN, parameters must be finite"
        );
    }

    #[test]
    fn gradient_norm_and_clipping() {
        let mlp = Mlp::zeros(&[2, 1]).unwrap();
        let mut grads = Gradients::new(&mlp);
        grads.weights[0][(0, 0)] = 3.0;
        grads.weights[0][(0, 1)] = 0.0;
        grads.biases[0][0] = 4.0;
        assert_eq!(grads.global_norm(), 5.0);

        // Below the limit: untouched.
        assert_eq!(grads.clip_global_norm(10.0), 5.0);
        assert_eq!(grads.biases[0][0], 4.0);

        // Above: scaled to norm 1, direction kept.
        assert_eq!(grads.clip_global_norm(1.0), 5.0);
        assert!((grads.global_norm() - 1.0).abs() < 1e-5);
        assert!((grads.weights[0][(0, 0)] - 0.6).abs() < 1e-5);
        assert!((grads.biases[0][0] - 0.8).abs() < 1e-5);
    }

    #[test]
    fn init_is_seeded_and_bounded() {
        let a = Mlp::new(&[20, 64, 5], &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        let b = Mlp::new(&[20, 64, 5], &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        let c = Mlp::new(&[20, 64, 5], &mut ChaCha8Rng::seed_from_u64(2)).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        let bound = (6.0f32 / 20.0).sqrt();
        let w = a.weight(0);
        let max = (0..64)
            .flat_map(|i| (0..20).map(move |j| w[(i, j)].abs()))
            .fold(0.0f32, f32::max);
        assert!(max <= bound && max > 0.9 * bound);
        assert!(a.bias(0).iter().all(|&b| b == 0.0));
    }
}
