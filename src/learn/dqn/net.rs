//! The DQN's Q-network, one of two: the plain [`Mlp`] (the paper's, and the default), or the
//! [`NormMlp`] with a LayerNorm after every hidden layer that PQN trains (`layer_norm = true`,
//! `docs/learners.md`). Both have the same linear layers, so the learner's update (eq. 14) reads
//! the same over either: a forward pass, a backward pass from dL/dQ, a global-norm clip and one
//! Adam step, the normalisation's gains and shifts stepped by an Adam of their own as PQN's are.
//!
//! Each type here is an enum over the two, built once from the settings: its buffers stay
//! allocated once, and the plain variant runs exactly the code the DQN ran before the option
//! existed (its policy files and checkpoints are byte for byte the same).

use crate::learn::nn::adam::{Adam, AdamConfig, AdamError};
use crate::learn::nn::mlp::{Gradients, Mlp, MlpError, MlpParams, SingleWorkspace, Workspace};
use crate::learn::nn::norm_mlp::{NormGradients, NormMlp, NormMlpParams, NormWorkspace};
use faer::MatRef;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// A DQN's online, target or averaged network.
#[derive(Debug, Clone, PartialEq)]
pub enum QNet {
    Plain(Mlp),
    Norm(NormMlp),
}

/// A snapshot of a [`QNet`]: what a policy file's payload and a checkpoint hold. The plain
/// variant is serialized as the bare [`MlpParams`] it always was; the LayerNorm one as
/// [`NormMlpParams`], the layout of a PQN policy's payload.
#[derive(Debug, Clone, PartialEq)]
pub enum QNetParams {
    Plain(MlpParams),
    Norm(NormMlpParams),
}

impl QNetParams {
    /// The payload bytes (bincode), as above.
    pub fn encode(&self) -> Vec<u8> {
        match self {
            QNetParams::Plain(p) => bincode::serialize(p),
            QNetParams::Norm(p) => bincode::serialize(p),
        }
        .expect("weights serialize")
    }

    /// Reads payload bytes of the kind `layer_norm` says. The bytes must be that network's and
    /// nothing more: a LayerNorm network's payload begins with a whole plain one, so read as
    /// plain it would otherwise load and play without its normalisation.
    pub fn decode(bytes: &[u8], layer_norm: bool) -> Result<QNetParams, String> {
        fn whole<T: serde::de::DeserializeOwned + Serialize>(bytes: &[u8]) -> Result<T, String> {
            let value: T = bincode::deserialize(bytes).map_err(|e| e.to_string())?;
            let used = bincode::serialized_size(&value).map_err(|e| e.to_string())?;
            if used != bytes.len() as u64 {
                return Err(format!(
                    "the network takes {used} of the payload's {} bytes (is dqn.layer_norm right?)",
                    bytes.len()
                ));
            }
            Ok(value)
        }
        Ok(if layer_norm {
            QNetParams::Norm(whole(bytes)?)
        } else {
            QNetParams::Plain(whole(bytes)?)
        })
    }
}

impl QNet {
    /// Fresh weights for layer widths `sizes`, drawn as [`Mlp::new`] draws them (the LayerNorm
    /// network draws the same linear weights and starts its gains at 1 and shifts at 0).
    pub fn new(sizes: &[usize], layer_norm: bool, rng: &mut impl Rng) -> Result<QNet, MlpError> {
        Ok(if layer_norm {
            QNet::Norm(NormMlp::new(sizes, rng)?)
        } else {
            QNet::Plain(Mlp::new(sizes, rng)?)
        })
    }

    /// Rebuilds a network from a snapshot, checking every tensor.
    pub fn from_params(params: &QNetParams) -> Result<QNet, String> {
        match params {
            QNetParams::Plain(p) => Mlp::from_params(p)
                .map(QNet::Plain)
                .map_err(|e| e.to_string()),
            QNetParams::Norm(p) => NormMlp::from_params(p).map(QNet::Norm),
        }
    }

    pub fn to_params(&self) -> QNetParams {
        match self {
            QNet::Plain(m) => QNetParams::Plain(m.to_params()),
            QNet::Norm(n) => QNetParams::Norm(n.to_params()),
        }
    }

    pub fn is_layer_norm(&self) -> bool {
        matches!(self, QNet::Norm(_))
    }

    /// The linear layers (all of the plain network).
    pub fn linear(&self) -> &Mlp {
        match self {
            QNet::Plain(m) => m,
            QNet::Norm(n) => n.linear(),
        }
    }

    pub fn sizes(&self) -> &[usize] {
        self.linear().sizes()
    }

    pub fn n_inputs(&self) -> usize {
        self.linear().n_inputs()
    }

    pub fn n_outputs(&self) -> usize {
        self.linear().n_outputs()
    }

    /// The normalisation's gains and shifts (none for the plain network).
    pub(crate) fn norm(&self) -> &[Vec<f32>] {
        match self {
            QNet::Plain(_) => &[],
            QNet::Norm(n) => &n.norm,
        }
    }

    /// Batched forward pass over `input` (one sample per column); the output is
    /// [`QWorkspace::output`].
    ///
    /// # Panics
    /// If `ws` was built for the other kind of network.
    pub fn forward(&self, input: MatRef<'_, f32>, ws: &mut QWorkspace) {
        match (self, ws) {
            (QNet::Plain(m), QWorkspace::Plain(w)) => m.forward(input, w),
            (QNet::Norm(n), QWorkspace::Norm(w)) => n.forward(input, w),
            _ => panic!("workspace of another network kind"),
        }
    }

    /// Backward pass of the last [`QNet::forward`] on `ws` from dL/d(output); overwrites `grads`.
    pub fn backward(&self, ws: &mut QWorkspace, d_output: MatRef<'_, f32>, grads: &mut QGradients) {
        match (self, ws, grads) {
            (QNet::Plain(m), QWorkspace::Plain(w), QGradients::Plain(g)) => {
                m.backward(w, d_output, g)
            }
            (QNet::Norm(n), QWorkspace::Norm(w), QGradients::Norm(g)) => n.backward(w, d_output, g),
            _ => panic!("buffers of another network kind"),
        }
    }

    /// The raw outputs of one observation into `out` (`n_outputs` long).
    pub fn q_values(&self, obs: &[f32], ws: &mut QSingle, out: &mut [f32]) {
        match (self, ws) {
            (QNet::Plain(m), QSingle::Plain(w)) => m.q_values(obs, w, out),
            (QNet::Norm(n), QSingle::Norm(w)) => n.q_values(obs, w, out),
            _ => panic!("workspace of another network kind"),
        }
    }

    /// The index of the largest output of one observation (lowest among ties).
    pub fn argmax(&self, obs: &[f32], ws: &mut QSingle) -> usize {
        match (self, ws) {
            (QNet::Plain(m), QSingle::Plain(w)) => m.argmax(obs, w),
            (QNet::Norm(n), QSingle::Norm(w)) => n.greedy(obs, w),
            _ => panic!("workspace of another network kind"),
        }
    }

    /// Hard sync: every parameter of `other` (gains and shifts too).
    pub fn copy_from(&mut self, other: &QNet) {
        match (self, other) {
            (QNet::Plain(m), QNet::Plain(o)) => m.copy_from(o),
            (QNet::Norm(n), QNet::Norm(o)) => {
                n.mlp.copy_from(&o.mlp);
                for (t, ot) in n.norm.iter_mut().zip(&o.norm) {
                    t.copy_from_slice(ot);
                }
            }
            _ => panic!("copy_from between network kinds"),
        }
    }

    /// Polyak sync `self <- tau other + (1 - tau) self` of every parameter, gains and shifts
    /// included (as [`Mlp::polyak_from`]).
    pub fn polyak_from(&mut self, other: &QNet, tau: f32) {
        match (self, other) {
            (QNet::Plain(m), QNet::Plain(o)) => m.polyak_from(o, tau),
            (QNet::Norm(n), QNet::Norm(o)) => {
                n.mlp.polyak_from(&o.mlp, tau);
                let keep = 1.0 - tau;
                for (t, ot) in n.norm.iter_mut().zip(&o.norm) {
                    for (d, &s) in t.iter_mut().zip(ot) {
                        *d = tau * s + keep * *d;
                    }
                }
            }
            _ => panic!("polyak_from between network kinds"),
        }
    }
}

/// A batched pass's buffers for a [`QNet`] of one kind.
#[derive(Debug)]
pub enum QWorkspace {
    Plain(Workspace),
    Norm(NormWorkspace),
}

impl QWorkspace {
    pub fn new(net: &QNet, max_batch: usize) -> QWorkspace {
        match net {
            QNet::Plain(m) => QWorkspace::Plain(Workspace::new(m, max_batch)),
            QNet::Norm(n) => QWorkspace::Norm(NormWorkspace::new(n, max_batch)),
        }
    }

    /// The outputs of the last forward pass, `n_outputs x batch`.
    pub fn output(&self) -> MatRef<'_, f32> {
        match self {
            QWorkspace::Plain(w) => w.output(),
            QWorkspace::Norm(w) => w.output(),
        }
    }
}

/// One observation's buffers for a [`QNet`] (the LayerNorm network's is a batch of one).
#[derive(Debug)]
pub enum QSingle {
    Plain(SingleWorkspace),
    Norm(NormWorkspace),
}

impl QSingle {
    pub fn new(net: &QNet) -> QSingle {
        match net {
            QNet::Plain(m) => QSingle::Plain(SingleWorkspace::new(m)),
            QNet::Norm(n) => QSingle::Norm(NormWorkspace::new(n, 1)),
        }
    }
}

/// The gradients of every parameter of a [`QNet`].
#[derive(Debug)]
pub enum QGradients {
    Plain(Gradients),
    Norm(NormGradients),
}

impl QGradients {
    pub fn new(net: &QNet) -> QGradients {
        match net {
            QNet::Plain(m) => QGradients::Plain(Gradients::new(m)),
            QNet::Norm(n) => QGradients::Norm(NormGradients::new(n)),
        }
    }

    /// Scales every gradient so their global L2 norm (gains and shifts included) is at most
    /// `max_norm`; returns the norm before.
    pub fn clip_global_norm(&mut self, max_norm: f32) -> f32 {
        match self {
            QGradients::Plain(g) => g.clip_global_norm(max_norm),
            QGradients::Norm(g) => g.clip_global_norm(max_norm),
        }
    }
}

/// Adam over a [`QNet`]: over the linear layers, and for the LayerNorm network a second one
/// over its gains and shifts, stepping together with the same step size (as PQN's pair,
/// [`NormMlp::step`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QAdam {
    pub linear: Adam,
    pub norm: Option<Adam>,
}

impl QAdam {
    pub fn new(net: &QNet, config: AdamConfig) -> QAdam {
        QAdam {
            linear: Adam::new(net.linear(), config),
            norm: match net {
                QNet::Plain(_) => None,
                QNet::Norm(n) => Some(Adam::for_tensors(&n.norm_lengths(), config)),
            },
        }
    }

    pub fn set_learning_rate(&mut self, learning_rate: f32) {
        self.linear.config.learning_rate = learning_rate;
        if let Some(norm) = &mut self.norm {
            norm.config.learning_rate = learning_rate;
        }
    }

    /// One step of every parameter of `net` along `grads`.
    pub fn step(&mut self, net: &mut QNet, grads: &QGradients) {
        match (net, grads, &mut self.norm) {
            (QNet::Plain(m), QGradients::Plain(g), None) => self.linear.step(m, g),
            (QNet::Norm(n), QGradients::Norm(g), Some(norm)) => n.step(&mut self.linear, norm, g),
            _ => panic!("optimiser of another network kind"),
        }
    }

    /// Whether a checkpoint's state fits `net` and is sane for `settings` (the step size is
    /// the schedule's, so only the fixed coefficients are compared).
    pub fn check(&self, net: &QNet, settings: &QAdam) -> Result<(), String> {
        let linear = |e: AdamError| e.to_string();
        self.linear
            .check_fits(net.linear())
            .and_then(|()| self.linear.check_state(&settings.linear.config))
            .map_err(linear)?;
        match (&self.norm, &settings.norm) {
            (None, None) => Ok(()),
            (Some(norm), Some(want)) => {
                let lengths: Vec<usize> = net.norm().iter().map(Vec::len).collect();
                if !norm.fits_tensors(&lengths) {
                    return Err("the normalisation's optimiser state does not fit".into());
                }
                norm.check_state(&want.config)
                    .map_err(|e| format!("normalisation: {e}"))
            }
            _ => Err("the optimiser state is for another network kind".into()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn norm_net(seed: u64) -> QNet {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut net = QNet::new(&[3, 4, 2], true, &mut rng).unwrap();
        if let QNet::Norm(n) = &mut net {
            for (i, g) in n.norm.iter_mut().flatten().enumerate() {
                *g = i as f32 * 0.5 - 1.0;
            }
        }
        net
    }

    /// The syncs of the target and averaged networks reach the gains and shifts: a hard copy
    /// makes them equal, and a Polyak step of tau = 0.25 moves each a quarter of the way, by
    /// hand on one gain.
    #[test]
    fn syncs_move_the_normalisation_too() {
        let online = norm_net(1);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let mut target = QNet::new(&[3, 4, 2], true, &mut rng).unwrap();
        assert_ne!(target.norm(), online.norm());
        // Gains start at 1, shifts at 0; the online net's first gain is -1: 0.25 (-1) + 0.75 (1).
        target.polyak_from(&online, 0.25);
        assert_eq!(target.norm()[0][0], -0.25 + 0.75);
        assert_eq!(target.norm()[1][0], 0.25 * 1.0);
        target.copy_from(&online);
        assert_eq!(target, online);
    }

    /// A payload decodes as the network the settings name, and only as that one.
    #[test]
    fn a_payload_reads_only_as_its_own_kind() {
        let norm = norm_net(3).to_params();
        let bytes = norm.encode();
        assert_eq!(QNetParams::decode(&bytes, true).unwrap(), norm);
        let err = QNetParams::decode(&bytes, false).unwrap_err();
        assert!(err.contains("is dqn.layer_norm right?"), "{err}");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let plain = QNet::new(&[3, 4, 2], false, &mut rng).unwrap().to_params();
        let bytes = plain.encode();
        assert_eq!(QNetParams::decode(&bytes, false).unwrap(), plain);
        assert!(QNetParams::decode(&bytes, true).is_err());
        // The plain payload is the bare MlpParams every policy before the option held.
        let QNetParams::Plain(p) = &plain else {
            unreachable!()
        };
        assert_eq!(bytes, bincode::serialize(p).unwrap());
    }

    /// A column's outputs do not depend on the batch it is forwarded in: every subset of 8
    /// observations, gathered into a batch of its own (1 to 8 columns), gives each of its
    /// columns the bits the whole batch gave it, for the plain and the LayerNorm network at
    /// 64-64 and 256-256. The DQN's batched acting forwards only the games that decide.
    #[test]
    fn a_column_forwards_alike_in_any_batch() {
        use rand::Rng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for (width, layer_norm) in [(64, false), (64, true), (256, false), (256, true)] {
            let net = QNet::new(&[18, width, width, 5], layer_norm, &mut rng).unwrap();
            let obs = faer::Mat::<f32>::from_fn(18, 8, |_, _| rng.random_range(-2.0..2.0));
            let mut all = QWorkspace::new(&net, 8);
            net.forward(obs.as_ref(), &mut all);
            let mut some = QWorkspace::new(&net, 8);
            for mask in 1u32..256 {
                let cols: Vec<usize> = (0..8).filter(|j| mask >> j & 1 == 1).collect();
                let gathered = faer::Mat::<f32>::from_fn(18, cols.len(), |i, k| obs[(i, cols[k])]);
                net.forward(gathered.as_ref(), &mut some);
                for (k, &j) in cols.iter().enumerate() {
                    for i in 0..5 {
                        assert_eq!(
                            some.output()[(i, k)].to_bits(),
                            all.output()[(i, j)].to_bits(),
                            "width {width}, layer_norm {layer_norm}, columns {cols:?}"
                        );
                    }
                }
            }
        }
    }
}
