//! Fitting the network to the labels: softmax cross-entropy on its five outputs read as action
//! logits, with Adam.

use super::label::EpisodeLabels;
use crate::learn::nn::adam::Adam;
use crate::learn::nn::mlp::{Gradients, Mlp, SingleWorkspace, Workspace};
use crate::sim::Action;
use faer::Mat;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The labelled data: observations one after another, the expert's action for each, and with
/// soft targets the distribution each is trained towards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct Dataset {
    pub dim: usize,
    pub obs: Vec<f32>,
    pub labels: Vec<u8>,
    pub targets: Vec<[f32; Action::COUNT]>,
}

impl Dataset {
    pub fn new(dim: usize) -> Dataset {
        Dataset {
            dim,
            obs: Vec::new(),
            labels: Vec::new(),
            targets: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.labels.len()
    }

    pub fn push(&mut self, episode: &EpisodeLabels) {
        self.obs.extend_from_slice(&episode.obs);
        self.labels.extend_from_slice(&episode.labels);
        self.targets.extend_from_slice(&episode.targets);
    }

    /// Whether the parts agree in length (a file read back); the error says which does not.
    pub fn check(&self) -> Result<(), String> {
        let n = self.labels.len();
        if self.dim == 0 || self.obs.len() != n * self.dim {
            return Err(format!(
                "{} observation values for {} labels of dimension {}",
                self.obs.len(),
                n,
                self.dim
            ));
        }
        if !(self.targets.is_empty() || self.targets.len() == n) {
            return Err(format!(
                "{} soft targets for {} labels",
                self.targets.len(),
                n
            ));
        }
        if let Some(bad) = self
            .labels
            .iter()
            .find(|&&y| usize::from(y) >= Action::COUNT)
        {
            return Err(format!(
                "label {bad} is not one of the {} actions",
                Action::COUNT
            ));
        }
        Ok(())
    }
}

/// `epochs` passes of minibatch cross-entropy over the first `states` of the data (the
/// iterations so far); returns the last epoch's mean.
pub(super) fn train(
    net: &mut Mlp,
    adam: &mut Adam,
    data: &Dataset,
    states: usize,
    epochs: usize,
    batch_size: usize,
    rng: &mut ChaCha8Rng,
) -> f64 {
    let b = batch_size;
    let mut ws = Workspace::new(net, b);
    let mut grads = Gradients::new(net);
    let mut input = Mat::<f32>::zeros(data.dim, b);
    let mut d_logits = Mat::<f32>::zeros(Action::COUNT, b);
    let mut order: Vec<usize> = (0..states).collect();
    let mut last = 0.0;
    for _ in 0..epochs {
        order.shuffle(rng);
        let (mut total, mut count) = (0.0f64, 0usize);
        for chunk in order.chunks(b) {
            let n = chunk.len();
            for (j, &i) in chunk.iter().enumerate() {
                for (r, v) in data.obs[i * data.dim..(i + 1) * data.dim]
                    .iter()
                    .enumerate()
                {
                    input[(r, j)] = *v;
                }
            }
            net.forward(input.as_ref().subcols(0, n), &mut ws);
            let logits = ws.output();
            // Softmax cross-entropy: dL/dz = (softmax(z) - target) / n.
            for (j, &i) in chunk.iter().enumerate() {
                let max = (0..Action::COUNT)
                    .map(|a| logits[(a, j)])
                    .fold(f32::NEG_INFINITY, f32::max);
                let mut sum = 0.0f32;
                for a in 0..Action::COUNT {
                    let e = (logits[(a, j)] - max).exp();
                    d_logits[(a, j)] = e;
                    sum += e;
                }
                // The target: the soft distribution if there is one, else the chosen action.
                let y = data.labels[i] as usize;
                let mut target = [0.0f32; Action::COUNT];
                match data.targets.get(i) {
                    Some(t) => target = *t,
                    None => target[y] = 1.0,
                }
                for a in 0..Action::COUNT {
                    let log_p = logits[(a, j)] - max - sum.ln();
                    total -= f64::from(target[a] * log_p);
                    let p = d_logits[(a, j)] / sum;
                    d_logits[(a, j)] = (p - target[a]) / n as f32;
                }
            }
            count += n;
            net.backward(&mut ws, d_logits.as_ref().subcols(0, n), &mut grads);
            grads.clip_global_norm(10.0);
            adam.step(net, &grads);
        }
        last = total / count.max(1) as f64;
    }
    last
}

/// Share of the first `n` states where the network's greedy action is the expert's.
pub(super) fn agreement(net: &Mlp, data: &Dataset, n: usize) -> f64 {
    let mut ws = SingleWorkspace::new(net);
    let hits = data.labels[..n]
        .iter()
        .enumerate()
        .filter(|(i, &y)| {
            net.argmax(&data.obs[i * data.dim..(i + 1) * data.dim], &mut ws) == y as usize
        })
        .count();
    hits as f64 / n.max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_states() -> Dataset {
        Dataset {
            dim: 2,
            obs: vec![1.0, 0.0, 0.0, 1.0],
            labels: vec![3, 1],
            targets: Vec::new(),
        }
    }

    #[test]
    fn a_dataset_checks_its_parts() {
        assert_eq!(two_states().check(), Ok(()));
        let mut bad = two_states();
        bad.obs.pop();
        assert!(bad
            .check()
            .unwrap_err()
            .contains("3 observation values for 2 labels"));
        let mut bad = two_states();
        bad.labels[0] = 5;
        assert!(bad.check().unwrap_err().contains("label 5"));
        let mut bad = two_states();
        bad.targets = vec![[0.2; 5]];
        assert!(bad
            .check()
            .unwrap_err()
            .contains("1 soft targets for 2 labels"));
    }
}
