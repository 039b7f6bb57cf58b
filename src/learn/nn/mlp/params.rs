//! Persistence of an [`Mlp`]: its parameters as one flat vector (the Adam moments' order) and as
//! the [`MlpParams`] snapshot of policy files and checkpoints, checked on the way back in, and the
//! [`MlpError`]s of building or loading one wrongly.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::{check_sizes, Mlp};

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

impl Mlp {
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
