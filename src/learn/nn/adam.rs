//! Adam (Kingma & Ba 2015, Algorithm 1) over the parameters of an [`Mlp`].
//!
//! The moment buffers are allocated once, flat per tensor in the fixed
//! parameter order of [`crate::learn::nn::mlp`] (`W_0, b_0, W_1, b_1, ...`, weights
//! column-major), so the whole optimiser state serialises as plain vectors
//! for checkpoints.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::kernels::{self, AdamCoefficients};
use super::mlp::{Gradients, Mlp};

/// Adam hyperparameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdamConfig {
    /// Step size (alpha in the Adam paper).
    pub learning_rate: f32,
    /// Decay of the first-moment (mean) estimate.
    pub beta1: f32,
    /// Decay of the second-moment (uncentred variance) estimate.
    pub beta2: f32,
    /// Added to the root of the second moment so the step stays finite.
    pub epsilon: f32,
}

impl Default for AdamConfig {
    /// The Adam paper's defaults: lr 1e-3, beta1 0.9, beta2 0.999, eps 1e-8.
    fn default() -> Self {
        Self {
            learning_rate: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
        }
    }
}

/// A restored optimiser state that does not fit the network.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum AdamError {
    /// Different number of moment tensors than the network has parameter tensors.
    #[error("optimiser state has {got} moment tensors, the network has {expected}")]
    TensorCount {
        /// Tensors in the network (`2 * layers`).
        expected: usize,
        /// Tensors in the state.
        got: usize,
    },
    /// A moment tensor of the wrong length.
    #[error("moment tensor {tensor} has {got} values, the network's has {expected}")]
    TensorLength {
        /// Index in parameter order.
        tensor: usize,
        /// Length of the network's tensor.
        expected: usize,
        /// Length in the state.
        got: usize,
    },
    /// A hyperparameter other than the one the settings give.
    #[error("optimiser {key} is {got}, the settings give {expected}")]
    Setting {
        /// `beta1`, `beta2`, `epsilon` or `learning_rate`.
        key: &'static str,
        /// What the settings give.
        expected: String,
        /// What the state holds.
        got: String,
    },
    /// A moment no sequence of finite gradients gives.
    #[error("optimiser {which} moment tensor {tensor} holds {value}, which no update gives")]
    Moment {
        /// `first` or `second`.
        which: &'static str,
        /// Index in parameter order.
        tensor: usize,
        /// The first such value.
        value: String,
    },
}

/// Adam optimiser state: hyperparameters, step count and both moments.
/// Serialisable as a whole for checkpoints; check a restored state with
/// [`Adam::check_fits`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    /// Hyperparameters.
    pub config: AdamConfig,
    /// Number of steps taken (`t` in the Adam paper).
    step: u64,
    /// First moments, one flat vector per parameter tensor.
    m: Vec<Vec<f32>>,
    /// Second moments, one flat vector per parameter tensor.
    v: Vec<Vec<f32>>,
}

impl Adam {
    /// Zero moments shaped like `mlp`'s parameters.
    pub fn new(mlp: &Mlp, config: AdamConfig) -> Self {
        let shapes = tensor_lengths(mlp);
        Self {
            config,
            step: 0,
            m: shapes.iter().map(|&n| vec![0.0; n]).collect(),
            v: shapes.iter().map(|&n| vec![0.0; n]).collect(),
        }
    }

    /// Steps taken so far.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// First-moment buffers in parameter order.
    pub fn first_moments(&self) -> &[Vec<f32>] {
        &self.m
    }

    /// Second-moment buffers in parameter order.
    pub fn second_moments(&self) -> &[Vec<f32>] {
        &self.v
    }

    /// Whether this state's moment shapes match `mlp` (e.g. after loading a
    /// checkpoint).
    pub fn check_fits(&self, mlp: &Mlp) -> Result<(), AdamError> {
        let shapes = tensor_lengths(mlp);
        for moments in [&self.m, &self.v] {
            if moments.len() != shapes.len() {
                return Err(AdamError::TensorCount {
                    expected: shapes.len(),
                    got: moments.len(),
                });
            }
            for (tensor, (buf, &expected)) in moments.iter().zip(&shapes).enumerate() {
                if buf.len() != expected {
                    return Err(AdamError::TensorLength {
                        tensor,
                        expected,
                        got: buf.len(),
                    });
                }
            }
        }
        Ok(())
    }

    /// Whether a restored state is one a run of `settings` reaches: the same `beta1`, `beta2`
    /// and `epsilon` (they never change; the step size follows the schedule and is set before
    /// every step, so it need only be finite and >= 0), finite moments, and a second moment
    /// >= 0 (Algorithm 1's `v_t` is an average of squared gradients).
    pub fn check_state(&self, settings: &AdamConfig) -> Result<(), AdamError> {
        for (key, expected, got) in [
            ("beta1", settings.beta1, self.config.beta1),
            ("beta2", settings.beta2, self.config.beta2),
            ("epsilon", settings.epsilon, self.config.epsilon),
        ] {
            if got != expected {
                return Err(AdamError::Setting {
                    key,
                    expected: expected.to_string(),
                    got: got.to_string(),
                });
            }
        }
        // A schedule may end at a step size of 0 (`learning_rate_end = 0`, PQN's default), and a
        // run stopped after its end holds that 0: any finite value >= 0 is one it could hold.
        let lr = self.config.learning_rate;
        if !(lr.is_finite() && lr >= 0.0) {
            return Err(AdamError::Setting {
                key: "learning_rate",
                expected: "a finite step size >= 0".into(),
                got: lr.to_string(),
            });
        }
        for (which, moments, low) in [
            ("first", &self.m, f32::NEG_INFINITY),
            ("second", &self.v, 0.0),
        ] {
            for (tensor, buf) in moments.iter().enumerate() {
                if let Some(&value) = buf.iter().find(|x| !(x.is_finite() && **x >= low)) {
                    return Err(AdamError::Moment {
                        which,
                        tensor,
                        value: value.to_string(),
                    });
                }
            }
        }
        Ok(())
    }

    /// One Adam update of `params` with `grads`; allocates nothing.
    ///
    /// `m <- b1 m + (1 - b1) g`, `v <- b2 v + (1 - b2) g^2`, then
    /// `theta <- theta - lr * m_hat / (sqrt(v_hat) + eps)` with the bias
    /// corrections `m_hat = m / (1 - b1^t)`, `v_hat = v / (1 - b2^t)`.
    /// Moments smaller than 1e-30 are stored as exact zeros, so the moments
    /// of never-updated parameters cannot get stuck as slow subnormal floats.
    ///
    /// # Panics
    /// If the moments, `params` and `grads` do not all have the same shapes.
    pub fn step(&mut self, params: &mut Mlp, grads: &Gradients) {
        assert_eq!(
            params.sizes, grads.sizes,
            "gradients belong to another network shape"
        );
        assert_eq!(
            self.m.len(),
            2 * params.n_layers(),
            "optimiser built for another network"
        );
        let coefficients = self.next_coefficients();
        let update = |theta: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]| {
            assert_eq!(
                theta.len(),
                m.len(),
                "moment length differs from parameter length"
            );
            assert_eq!(
                theta.len(),
                g.len(),
                "gradient length differs from parameter length"
            );
            kernels::adam_update(theta, g, m, v, coefficients);
        };

        for l in 0..params.n_layers() {
            let (m_w, m_rest) = self.m[2 * l..].split_at_mut(1);
            let (v_w, v_rest) = self.v[2 * l..].split_at_mut(1);
            let w = &mut params.weights[l];
            let gw = &grads.weights[l];
            let rows = w.nrows();
            assert_eq!(
                m_w[0].len(),
                rows * w.ncols(),
                "moment shape differs from weight shape"
            );
            for j in 0..w.ncols() {
                let span = j * rows..(j + 1) * rows;
                update(
                    w.col_as_slice_mut(j),
                    gw.col_as_slice(j),
                    &mut m_w[0][span.clone()],
                    &mut v_w[0][span],
                );
            }
            update(
                &mut params.biases[l],
                &grads.biases[l],
                &mut m_rest[0],
                &mut v_rest[0],
            );
        }
    }
}

impl Adam {
    /// Zero moments for plain tensors of these lengths: parameters that live outside an
    /// [`Mlp`] (LayerNorm's gains and shifts), stepped by [`Adam::step_tensors`].
    pub fn for_tensors(lengths: &[usize], config: AdamConfig) -> Self {
        Self {
            config,
            step: 0,
            m: lengths.iter().map(|&n| vec![0.0; n]).collect(),
            v: lengths.iter().map(|&n| vec![0.0; n]).collect(),
        }
    }

    /// Whether this state's moments fit tensors of these lengths.
    pub fn fits_tensors(&self, lengths: &[usize]) -> bool {
        [&self.m, &self.v].iter().all(|moments| {
            moments.len() == lengths.len()
                && moments.iter().zip(lengths).all(|(b, &n)| b.len() == n)
        })
    }

    /// [`Adam::step`] over plain tensors; allocates nothing.
    ///
    /// # Panics
    /// If the tensors do not have the shapes the moments were built for.
    pub fn step_tensors(&mut self, params: &mut [Vec<f32>], grads: &[Vec<f32>]) {
        assert_eq!(
            params.len(),
            self.m.len(),
            "optimiser built for other tensors"
        );
        assert_eq!(grads.len(), self.m.len(), "gradients of other tensors");
        let coefficients = self.next_coefficients();
        for (((theta, g), m), v) in params
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            assert!(
                theta.len() == m.len() && g.len() == m.len(),
                "tensor length"
            );
            kernels::adam_update(theta, g, m, v, coefficients);
        }
    }

    /// Counts one step and gives its update coefficients.
    fn next_coefficients(&mut self) -> AdamCoefficients {
        self.step += 1;
        let AdamConfig {
            learning_rate,
            beta1,
            beta2,
            epsilon,
        } = self.config;
        // Bias corrections in f64: 1 - 0.999^t is tiny early on and the
        // powers are computed from scratch so a long run does not drift.
        let t = self.step as f64;
        let correction1 = 1.0 - f64::from(beta1).powf(t);
        let correction2 = 1.0 - f64::from(beta2).powf(t);
        AdamCoefficients {
            beta1,
            beta2,
            step_size: (f64::from(learning_rate) / correction1) as f32,
            inv_sqrt_correction2: (1.0 / correction2.sqrt()) as f32,
            epsilon,
        }
    }
}

/// Lengths of `mlp`'s parameter tensors in parameter order.
fn tensor_lengths(mlp: &Mlp) -> Vec<usize> {
    mlp.sizes()
        .windows(2)
        .flat_map(|w| [w[1] * w[0], w[1]])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_steps_by_hand() {
        // One weight w and one bias b: a 1 -> 1 net.
        let mut mlp = Mlp::zeros(&[1, 1]).unwrap();
        mlp.weight_mut(0)[(0, 0)] = 1.0;
        mlp.bias_mut(0)[0] = -0.5;
        let config = AdamConfig {
            learning_rate: 0.1,
            ..AdamConfig::default()
        };
        let mut adam = Adam::new(&mlp, config);
        let mut grads = Gradients::new(&mlp);

        // Step 1 with g_w = 2, g_b = -0.5:
        // m = 0.1 g, v = 0.001 g^2, m_hat = g, v_hat = g^2,
        // so theta -= 0.1 * g / (|g| + 1e-8) = 0.1 * sign(g) (to 1e-8).
        grads.weights[0][(0, 0)] = 2.0;
        grads.biases[0][0] = -0.5;
        adam.step(&mut mlp, &grads);
        assert_eq!(adam.step_count(), 1);
        assert!((mlp.weight(0)[(0, 0)] - 0.9).abs() < 1e-6);
        assert!((mlp.bias(0)[0] - -0.4).abs() < 1e-6);
        // (1 - 0.999) is 0.00099998713 in f32, hence relative tolerances on v.
        assert!((adam.first_moments()[0][0] - 0.2).abs() < 1e-7);
        assert!((adam.second_moments()[0][0] / 0.004 - 1.0).abs() < 2e-5);

        // Step 2 with g_w = 1:
        // m = 0.9 * 0.2 + 0.1 * 1 = 0.28,      m_hat = 0.28 / (1 - 0.81)     = 1.4736842
        // v = 0.999 * 0.004 + 0.001 * 1 = 0.004996, v_hat = 0.004996 / 0.001999 = 2.4992496
        // w = 0.9 - 0.1 * 1.4736842 / (sqrt(2.4992496) + 1e-8) = 0.9 - 0.0932180 = 0.8067820
        grads.weights[0][(0, 0)] = 1.0;
        grads.biases[0][0] = 0.0;
        adam.step(&mut mlp, &grads);
        assert!((adam.first_moments()[0][0] - 0.28).abs() < 1e-6);
        assert!((adam.second_moments()[0][0] / 0.004996 - 1.0).abs() < 2e-5);
        assert!((mlp.weight(0)[(0, 0)] - 0.806_782).abs() < 1e-6);
        // Bias, g = 0: m = 0.9 * -0.05 = -0.045, m_hat = -0.2368421;
        // v = 0.999 * 0.00025 = 0.00024975, v_hat = 0.1249375;
        // b = -0.4 + 0.1 * 0.2368421 / 0.3534649 = -0.4 + 0.0670058 = -0.3329942
        assert!((mlp.bias(0)[0] - -0.332_994_2).abs() < 1e-6);
    }

    #[test]
    fn state_roundtrips_and_is_checked() {
        let mut mlp = Mlp::zeros(&[3, 4, 2]).unwrap();
        let mut adam = Adam::new(&mlp, AdamConfig::default());
        let mut grads = Gradients::new(&mlp);
        grads.weights[1][(1, 2)] = 0.5;
        grads.biases[0][3] = -1.0;
        adam.step(&mut mlp, &grads);

        let json = serde_json::to_string(&adam).unwrap();
        let restored: Adam = serde_json::from_str(&json).unwrap();
        assert_eq!(restored, adam);
        assert_eq!(restored.step_count(), 1);
        assert!(restored.check_fits(&mlp).is_ok());

        let other = Mlp::zeros(&[3, 5, 2]).unwrap();
        assert_eq!(
            restored.check_fits(&other).unwrap_err(),
            AdamError::TensorLength {
                tensor: 0,
                expected: 15,
                got: 12
            }
        );

        // A state whose hyperparameters or moments no run of these settings reaches.
        let settings = AdamConfig::default();
        assert!(restored.check_state(&settings).is_ok());
        let mut other = restored.clone();
        other.config.beta2 = 1.5;
        assert_eq!(
            other.check_state(&settings).unwrap_err().to_string(),
            "optimiser beta2 is 1.5, the settings give 0.999"
        );
        // A schedule that has ended at 0 leaves a step size of 0; a negative or NaN one no
        // schedule gives.
        let mut other = restored.clone();
        other.config.learning_rate = 0.0;
        assert!(other.check_state(&settings).is_ok());
        for bad in [-1e-4, f32::NAN] {
            other.config.learning_rate = bad;
            assert!(other
                .check_state(&settings)
                .unwrap_err()
                .to_string()
                .starts_with("optimiser learning_rate is "));
        }
        let mut other = restored.clone();
        other.v[2][1] = -1.0;
        assert_eq!(
            other.check_state(&settings).unwrap_err().to_string(),
            "optimiser second moment tensor 2 holds -1, which no update gives"
        );
        let mut other = restored;
        other.m[0][0] = f32::NAN;
        assert!(other.check_state(&settings).is_err());
    }
}
