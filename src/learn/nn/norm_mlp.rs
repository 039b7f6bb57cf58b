//! PQN's Q-network: the [`Mlp`] with a LayerNorm (Ba et al. 2016) after every hidden
//! layer, forward and backward by hand.
//!
//! Hidden layer `l`: `z = W_l a_l + b_l`, then per sample `x = (z - mean z) / sqrt(var z + eps)`,
//! `y = g_l * x + s_l`, `a_{l+1} = relu(y)`; the last layer is linear (the Q-values). Without a
//! target network, the normalisation is what keeps the online network's own bootstrapped
//! targets from diverging (the PQN paper's argument); it also makes the network indifferent to
//! the scale of the observation's entries.
//!
//! Backward through the normalisation of one sample of width `n` (`dy` the gradient after the
//! gain): `dg += dy * x`, `ds += dy`, `dx = g * dy`, and
//! `dz = (dx - mean(dx) - x * mean(dx * x)) / sqrt(var z + eps)`.
//!
//! Batches are one sample per column, as in [`Mlp`]. Nothing here allocates after
//! [`NormWorkspace::new`].

use crate::learn::nn::kernels;
use crate::learn::nn::mlp::{padded_zeros, Gradients, Mlp, MlpError, MlpParams};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// An [`Mlp`] whose hidden layers are each followed by a LayerNorm with a gain and a shift per
/// unit (gains start at 1, shifts at 0).
#[derive(Debug, PartialEq)]
pub struct NormMlp {
    pub(crate) mlp: Mlp,
    /// `norm[2 l]` is hidden layer `l`'s gain, `norm[2 l + 1]` its shift: the tensor list
    /// [`crate::learn::nn::adam::Adam::step_tensors`] steps.
    pub(crate) norm: Vec<Vec<f32>>,
}

/// Plain snapshot of a [`NormMlp`] for policy files and checkpoints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NormMlpParams {
    pub mlp: MlpParams,
    /// Gain then shift of each hidden layer.
    pub norm: Vec<Vec<f32>>,
}

impl Clone for NormMlp {
    fn clone(&self) -> Self {
        NormMlp {
            mlp: self.mlp.clone(),
            norm: self.norm.clone(),
        }
    }
}

impl NormMlp {
    /// Layer widths `sizes` (input first, actions last), weights drawn as [`Mlp::new`] draws them.
    pub fn new(sizes: &[usize], rng: &mut impl Rng) -> Result<NormMlp, MlpError> {
        let mlp = Mlp::new(sizes, rng)?;
        Ok(NormMlp::around(mlp))
    }

    fn around(mlp: Mlp) -> NormMlp {
        let norm = mlp.sizes()[1..mlp.sizes().len() - 1]
            .iter()
            .flat_map(|&n| [vec![1.0; n], vec![0.0; n]])
            .collect();
        NormMlp { mlp, norm }
    }

    pub fn sizes(&self) -> &[usize] {
        self.mlp.sizes()
    }

    pub fn n_inputs(&self) -> usize {
        self.mlp.n_inputs()
    }

    pub fn n_outputs(&self) -> usize {
        self.mlp.n_outputs()
    }

    /// The linear layers (what [`Adam::new`](crate::learn::nn::adam::Adam::new) is built on).
    pub fn linear(&self) -> &Mlp {
        &self.mlp
    }

    /// One optimiser step of every parameter: `adam` on the linear layers, `adam_norm` on the
    /// gains and shifts (both stepping together, so their step counts stay equal).
    pub fn step(
        &mut self,
        adam: &mut crate::learn::nn::adam::Adam,
        adam_norm: &mut crate::learn::nn::adam::Adam,
        grads: &NormGradients,
    ) {
        adam.step(&mut self.mlp, &grads.mlp);
        adam_norm.step_tensors(&mut self.norm, &grads.norm);
    }

    /// Lengths of the normalisation's tensors (gain, shift per hidden layer).
    pub fn norm_lengths(&self) -> Vec<usize> {
        self.norm.iter().map(Vec::len).collect()
    }

    pub fn to_params(&self) -> NormMlpParams {
        NormMlpParams {
            mlp: self.mlp.to_params(),
            norm: self.norm.clone(),
        }
    }

    /// Rebuilds a network from a snapshot, checking every tensor's length.
    pub fn from_params(params: &NormMlpParams) -> Result<NormMlp, String> {
        let mlp = Mlp::from_params(&params.mlp).map_err(|e| e.to_string())?;
        let net = NormMlp::around(mlp);
        if net.norm_lengths() != params.norm.iter().map(Vec::len).collect::<Vec<_>>() {
            return Err(format!(
                "the normalisation's tensors do not fit a network of sizes {:?}",
                net.sizes()
            ));
        }
        if params.norm.iter().flatten().any(|x| !x.is_finite()) {
            return Err("the normalisation holds a non-finite parameter".into());
        }
        Ok(NormMlp {
            norm: params.norm.clone(),
            ..net
        })
    }

    /// Batched forward pass over `input` (`n_inputs x B`, `B <= ws` capacity); the Q-values are
    /// [`NormWorkspace::output`].
    pub fn forward(&self, input: MatRef<'_, f32>, ws: &mut NormWorkspace) {
        let batch = input.ncols();
        assert_eq!(input.nrows(), self.n_inputs(), "input rows");
        assert!(batch <= ws.max_batch, "batch {batch} over {}", ws.max_batch);
        ws.batch = batch;
        ws.acts[0].as_mut().subcols_mut(0, batch).copy_from(input);
        let layers = self.mlp.n_layers();
        for l in 0..layers {
            let (done, todo) = ws.acts.split_at_mut(l + 1);
            let dst = &mut todo[0];
            matmul(
                dst.as_mut().subcols_mut(0, batch),
                Accum::Replace,
                self.mlp.weight(l),
                done[l].as_ref().subcols(0, batch),
                1.0,
                Par::Seq,
            );
            let bias = self.mlp.bias(l);
            if l + 1 == layers {
                for j in 0..batch {
                    for (z, &b) in dst.col_as_slice_mut(j).iter_mut().zip(bias) {
                        *z += b;
                    }
                }
                continue;
            }
            kernels::layer_norm_forward(
                dst,
                bias,
                &self.norm[2 * l],
                &self.norm[2 * l + 1],
                &mut ws.normed[l],
                &mut ws.inv_std[l],
                batch,
            );
        }
    }

    /// Backward pass for the batch of the last [`NormMlp::forward`] on `ws`, from
    /// `d_output` = dL/dQ (`n_outputs x B`, any batch averaging already in it). Overwrites
    /// `grads`.
    pub fn backward(
        &self,
        ws: &mut NormWorkspace,
        d_output: MatRef<'_, f32>,
        grads: &mut NormGradients,
    ) {
        let batch = ws.batch;
        assert_eq!(
            (d_output.nrows(), d_output.ncols()),
            (self.n_outputs(), batch),
            "d_output must be n_outputs x batch of the last forward"
        );
        ws.d_output
            .as_mut()
            .subcols_mut(0, batch)
            .copy_from(d_output);
        let layers = self.mlp.n_layers();
        for l in (0..layers).rev() {
            // `deltas[l]` (hidden) or `d_output` (last) holds dL/dz_l.
            let (lower, upper) = ws.deltas.split_at_mut(l);
            let delta = if l + 1 == layers {
                ws.d_output.as_ref().subcols(0, batch)
            } else {
                upper[0].as_ref().subcols(0, batch)
            };
            let a_in = ws.acts[l].as_ref().subcols(0, batch);
            let d_input = lower.last_mut().map(|p| p.as_mut().subcols_mut(0, batch));
            self.mlp
                .layer_backward(l, delta, a_in, &mut grads.mlp, d_input);
            if l == 0 {
                break;
            }
            // dL/da_l = W_l^T delta_l, now in deltas[l - 1], back through relu, the gain and the
            // normalisation of hidden layer l - 1 into its dL/dz.
            let h = l - 1;
            let prev = &mut lower[h];
            let (d_gain, d_shift) = {
                let (a, b) = grads.norm.split_at_mut(2 * h + 1);
                (&mut a[2 * h], &mut b[0])
            };
            d_gain.fill(0.0);
            d_shift.fill(0.0);
            kernels::layer_norm_backward(
                prev,
                &ws.acts[l],
                &ws.normed[h],
                &ws.inv_std[h],
                &self.norm[2 * h],
                d_gain,
                d_shift,
                batch,
            );
        }
    }

    /// The greedy action of one observation (lowest index among ties), on `ws`: the layers one
    /// sample at a time ([`kernels::dense_single`], cheaper than a product of one column), the
    /// same arithmetic as a column of [`NormMlp::forward`] up to the order of the dot products'
    /// sums.
    pub fn greedy(&self, observation: &[f32], ws: &mut NormWorkspace) -> usize {
        crate::learn::nn::mlp::argmax(self.run_single(observation, ws))
    }

    /// The Q-values of one observation into `out` (`n_outputs` long), by the path
    /// [`NormMlp::greedy`] takes (a dueling DQN head needs the values, not only their argmax).
    pub fn q_values(&self, observation: &[f32], ws: &mut NormWorkspace, out: &mut [f32]) {
        out.copy_from_slice(self.run_single(observation, ws));
    }

    /// One observation through every layer on `ws`; returns the output layer's values.
    fn run_single<'w>(&self, observation: &[f32], ws: &'w mut NormWorkspace) -> &'w [f32] {
        assert_eq!(observation.len(), self.n_inputs(), "observation length");
        ws.batch = 1;
        ws.acts[0].col_as_slice_mut(0).copy_from_slice(observation);
        let layers = self.mlp.n_layers();
        for l in 0..layers {
            let (done, todo) = ws.acts.split_at_mut(l + 1);
            let y = &mut todo[0];
            kernels::dense_single(
                &self.mlp.weights[l],
                self.mlp.bias(l),
                done[l].col_as_slice(0),
                y.col_as_slice_mut(0),
                false,
            );
            if l + 1 < layers {
                kernels::layer_norm_forward(
                    y,
                    &ws.zeros,
                    &self.norm[2 * l],
                    &self.norm[2 * l + 1],
                    &mut ws.normed[l],
                    &mut ws.inv_std[l],
                    1,
                );
            }
        }
        &ws.acts[layers].col_as_slice(0)[..self.n_outputs()]
    }
}

/// Buffers of [`NormMlp`]'s passes for batches of up to `max_batch` samples.
#[derive(Debug)]
pub struct NormWorkspace {
    max_batch: usize,
    batch: usize,
    /// `acts[0]` the input, `acts[l + 1]` layer `l`'s output (post-relu when hidden).
    acts: Vec<Mat<f32>>,
    /// Hidden layer `l`'s normalised pre-activation `x`.
    normed: Vec<Mat<f32>>,
    /// Hidden layer `l`'s `1 / sqrt(var z + eps)`, per sample.
    inv_std: Vec<Vec<f32>>,
    /// dL/dz of hidden layer `l`.
    deltas: Vec<Mat<f32>>,
    d_output: Mat<f32>,
    /// A zero bias as wide as the widest layer (the one-sample path adds the bias itself).
    zeros: Vec<f32>,
}

impl NormWorkspace {
    pub fn new(net: &NormMlp, max_batch: usize) -> NormWorkspace {
        let sizes = net.sizes();
        let hidden = &sizes[1..sizes.len() - 1];
        NormWorkspace {
            max_batch,
            batch: 0,
            acts: sizes.iter().map(|&n| padded_zeros(n, max_batch)).collect(),
            normed: hidden.iter().map(|&n| padded_zeros(n, max_batch)).collect(),
            inv_std: hidden.iter().map(|_| vec![0.0; max_batch]).collect(),
            deltas: hidden.iter().map(|&n| padded_zeros(n, max_batch)).collect(),
            d_output: padded_zeros(net.n_outputs(), max_batch),
            zeros: vec![0.0; *sizes.iter().max().expect("layers")],
        }
    }

    pub fn max_batch(&self) -> usize {
        self.max_batch
    }

    /// Q-values of the last forward pass, `n_outputs x batch`.
    pub fn output(&self) -> MatRef<'_, f32> {
        self.acts
            .last()
            .expect("an output layer")
            .as_ref()
            .subcols(0, self.batch)
    }
}

/// Gradients of every parameter of a [`NormMlp`].
#[derive(Debug, Clone, PartialEq)]
pub struct NormGradients {
    pub(crate) mlp: Gradients,
    pub(crate) norm: Vec<Vec<f32>>,
}

impl NormGradients {
    pub fn new(net: &NormMlp) -> NormGradients {
        NormGradients {
            mlp: Gradients::new(&net.mlp),
            norm: net.norm.iter().map(|t| vec![0.0; t.len()]).collect(),
        }
    }

    /// Scales every gradient so their global L2 norm is at most `max_norm`; returns the norm
    /// before.
    pub fn clip_global_norm(&mut self, max_norm: f32) -> f32 {
        let mlp = f64::from(self.mlp.global_norm());
        let norm_sq: f64 = self
            .norm
            .iter()
            .flatten()
            .map(|&g| f64::from(g) * f64::from(g))
            .sum();
        let total = (mlp * mlp + norm_sq).sqrt() as f32;
        if total > max_norm && total.is_finite() {
            let factor = max_norm / total;
            self.mlp.scale(factor);
            self.norm.iter_mut().flatten().for_each(|g| *g *= factor);
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Loss 0.5 * sum (Q - t)^2 over a batch of three, and its gradient dL/dQ = Q - t.
    fn loss(
        net: &NormMlp,
        input: &Mat<f32>,
        targets: &Mat<f32>,
        ws: &mut NormWorkspace,
    ) -> (f64, Mat<f32>) {
        net.forward(input.as_ref(), ws);
        let q = ws.output();
        let mut d = Mat::zeros(q.nrows(), q.ncols());
        let mut l = 0.0;
        for j in 0..q.ncols() {
            for i in 0..q.nrows() {
                let e = q[(i, j)] - targets[(i, j)];
                d[(i, j)] = e;
                l += 0.5 * f64::from(e) * f64::from(e);
            }
        }
        (l, d)
    }

    /// Every gradient of the backward pass (weights, biases, gains, shifts) agrees with central
    /// finite differences of the loss, through relu, the normalisation and two hidden layers.
    #[test]
    fn backward_matches_finite_differences() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut net = NormMlp::new(&[4, 6, 5, 3], &mut rng).unwrap();
        for t in net.norm.iter_mut().flatten() {
            *t += rng.random_range(-0.3..0.3);
        }
        let input = Mat::from_fn(4, 3, |_, _| rng.random_range(-1.0..1.0));
        let targets = Mat::from_fn(3, 3, |_, _| rng.random_range(-1.0..1.0));
        let mut ws = NormWorkspace::new(&net, 3);
        let (_, d) = loss(&net, &input, &targets, &mut ws);
        let mut grads = NormGradients::new(&net);
        net.backward(&mut ws, d.as_ref(), &mut grads);

        let h = 1e-3f32;
        let mut checked = 0;
        let mut numeric = |net: &mut NormMlp, get: &dyn Fn(&mut NormMlp) -> &mut f32| {
            let x = *get(net);
            *get(net) = x + h;
            let up = loss(net, &input, &targets, &mut ws).0;
            *get(net) = x - h;
            let down = loss(net, &input, &targets, &mut ws).0;
            *get(net) = x;
            ((up - down) / (2.0 * f64::from(h))) as f32
        };
        let close = |analytic: f32, numeric: f32, what: &str| {
            assert!(
                (analytic - numeric).abs() <= 2e-3 + 2e-2 * numeric.abs(),
                "{what}: backward {analytic}, finite differences {numeric}"
            );
        };
        for l in 0..3 {
            let (rows, cols) = (net.mlp.weight(l).nrows(), net.mlp.weight(l).ncols());
            for i in 0..rows {
                for j in 0..cols {
                    let n = numeric(&mut net, &|n| &mut n.mlp.weights[l][(i, j)]);
                    close(grads.mlp.weight(l)[(i, j)], n, &format!("W{l}[{i},{j}]"));
                    checked += 1;
                }
                let n = numeric(&mut net, &|n| &mut n.mlp.biases[l][i]);
                close(grads.mlp.bias(l)[i], n, &format!("b{l}[{i}]"));
            }
        }
        for t in 0..net.norm.len() {
            for i in 0..net.norm[t].len() {
                let n = numeric(&mut net, &|n| &mut n.norm[t][i]);
                close(grads.norm[t][i], n, &format!("norm{t}[{i}]"));
                checked += 1;
            }
        }
        assert!(checked > 80);
    }

    /// The one-sample path picks the batched pass's action, with Q-values equal to 1e-5.
    #[test]
    fn greedy_agrees_with_the_batched_pass() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let net = NormMlp::new(&[7, 32, 24, 5], &mut rng).unwrap();
        let mut batched = NormWorkspace::new(&net, 64);
        let mut single = NormWorkspace::new(&net, 1);
        let input = Mat::from_fn(7, 64, |_, _| rng.random_range(-1.0..1.0));
        net.forward(input.as_ref(), &mut batched);
        for j in 0..64 {
            let obs: Vec<f32> = (0..7).map(|i| input[(i, j)]).collect();
            let a = net.greedy(&obs, &mut single);
            let q: Vec<f32> = (0..5).map(|i| batched.output()[(i, j)]).collect();
            let best = q.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
            assert!(q[a] >= best - 1e-5, "column {j}: {q:?} -> {a}");
        }
    }

    /// By hand: one hidden unit pair [1, 3] normalises to [-1, 1] (mean 2, sd 1), so with gain 1
    /// and shift 0 the relu keeps [0, 1]; the output weights [2, 5] give Q = 5.
    #[test]
    fn forward_normalises_each_sample() {
        let mut net = NormMlp::around(Mlp::zeros(&[1, 2, 1]).unwrap());
        net.mlp.weight_mut(0)[(0, 0)] = 1.0;
        net.mlp.weight_mut(0)[(1, 0)] = 3.0;
        net.mlp.weight_mut(1)[(0, 0)] = 2.0;
        net.mlp.weight_mut(1)[(0, 1)] = 5.0;
        let mut ws = NormWorkspace::new(&net, 2);
        let input = Mat::from_fn(1, 2, |_, j| [1.0f32, 10.0][j]);
        net.forward(input.as_ref(), &mut ws);
        let q = ws.output();
        // Any positive scale of the input normalises to the same [-1, 1].
        for j in 0..2 {
            assert!((q[(0, j)] - 5.0).abs() < 1e-4, "{}", q[(0, j)]);
        }
        let restored = NormMlp::from_params(&net.to_params()).unwrap();
        assert_eq!(restored, net);
        let mut bad = net.to_params();
        bad.norm[0].pop();
        assert!(NormMlp::from_params(&bad).is_err());
    }
}
