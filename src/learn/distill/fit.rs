//! Fitting the network to the labels, with Adam: softmax cross-entropy on its outputs read as
//! logits of the student's choices (eq. 20's five drives or tracked headings,
//! `agents::planner::ActionSet`), or a regression of the outputs on the teacher's per-choice
//! values (Rusu et al. 2016), whose argmax is the choice played.

use super::label::EpisodeLabels;
use super::Loss;
use crate::learn::nn::adam::Adam;
use crate::learn::nn::mlp::{Gradients, Mlp, SingleWorkspace, Workspace};
use faer::Mat;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The labelled data: observations one after another, the expert's choice for each, with soft
/// targets the distribution each is trained towards, and with the teacher each choice's value;
/// targets and values hold `actions` numbers per state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct Dataset {
    pub dim: usize,
    /// Choices per state, the network's outputs (`ActionSet::len`).
    pub actions: usize,
    pub obs: Vec<f32>,
    pub labels: Vec<u8>,
    pub targets: Vec<f32>,
    /// The teacher's value of each choice (`Planner::choice_values`), or none.
    pub values: Vec<f32>,
}

/// The teacher's values lie on its bounded scale (`agents::planner::teacher`).
const VALUE_RANGE: std::ops::RangeInclusive<f32> = 0.0..=2.0;

impl Dataset {
    pub fn new(dim: usize, actions: usize) -> Dataset {
        Dataset {
            dim,
            actions,
            obs: Vec::new(),
            labels: Vec::new(),
            targets: Vec::new(),
            values: Vec::new(),
        }
    }

    /// The first `n` records.
    pub fn prefix(&self, n: usize) -> Dataset {
        let cut = |v: &Vec<f32>| v[..(n * self.actions).min(v.len())].to_vec();
        Dataset {
            dim: self.dim,
            actions: self.actions,
            obs: self.obs[..n * self.dim].to_vec(),
            labels: self.labels[..n].to_vec(),
            targets: cut(&self.targets),
            values: cut(&self.values),
        }
    }

    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// Record `i`'s soft target, if the data has them.
    pub fn target(&self, i: usize) -> Option<&[f32]> {
        self.targets.get(i * self.actions..(i + 1) * self.actions)
    }

    /// The teacher's values of record `i`, if the data has them.
    pub fn value(&self, i: usize) -> Option<&[f32]> {
        self.values.get(i * self.actions..(i + 1) * self.actions)
    }

    /// The mean entropy of the first `n` states' targets under `loss`, in nats: the least the
    /// cross-entropy can be on them (0 for hard labels), so the loss reads as its distance from
    /// them (the loss less this is the mean KL divergence from the targets to the network).
    /// Value regression has no such floor: none.
    pub fn target_entropy(&self, loss: Loss, n: usize) -> Option<f64> {
        if loss == Loss::ValueRegression {
            return None;
        }
        let mut total = 0.0f64;
        for i in 0..n {
            if let Some(t) = self.target(i) {
                for &p in t.iter().filter(|&&p| p > 0.0) {
                    total -= f64::from(p) * f64::from(p).ln();
                }
            }
        }
        Some(total / n.max(1) as f64)
    }

    pub fn push(&mut self, episode: &EpisodeLabels) {
        self.obs.extend_from_slice(&episode.obs);
        self.labels.extend_from_slice(&episode.labels);
        self.targets.extend_from_slice(&episode.targets);
        self.values.extend_from_slice(&episode.values);
    }

    /// Whether the parts agree in length and every record holds values the loss can take (a
    /// file read back): finite observations, labels among the actions, soft targets that are
    /// distributions, values on the teacher's scale. The error names the first record that does
    /// not.
    pub fn check(&self) -> Result<(), DatasetError> {
        let n = self.labels.len();
        if self.actions == 0 || self.actions > usize::from(u8::MAX) {
            return Err(DatasetError::Actions {
                found: self.actions,
            });
        }
        if self.dim == 0 || self.obs.len() != n * self.dim {
            return Err(DatasetError::ObservationCount {
                found: self.obs.len(),
                labels: n,
                dim: self.dim,
            });
        }
        let a = self.actions;
        if !(self.targets.is_empty() || self.targets.len() == n * a) {
            return Err(DatasetError::TargetCount {
                found: self.targets.len(),
                labels: n,
                actions: a,
            });
        }
        if !(self.values.is_empty() || self.values.len() == n * a) {
            return Err(DatasetError::ValueCount {
                found: self.values.len(),
                labels: n,
                actions: a,
            });
        }
        for (record, &label) in self.labels.iter().enumerate() {
            if usize::from(label) >= a {
                return Err(DatasetError::Label {
                    record,
                    label,
                    actions: a,
                });
            }
            let obs = &self.obs[record * self.dim..(record + 1) * self.dim];
            if let Some((index, &value)) = obs.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(DatasetError::Observation {
                    record,
                    index,
                    value,
                });
            }
            if let Some((action, &value)) = self.value(record).and_then(|v| {
                v.iter()
                    .enumerate()
                    .find(|(_, x)| !VALUE_RANGE.contains(*x))
            }) {
                return Err(DatasetError::Value {
                    record,
                    action,
                    value,
                });
            }
            let Some(target) = self.target(record) else {
                continue;
            };
            if let Some((action, &value)) = target
                .iter()
                .enumerate()
                .find(|(_, p)| !(0.0..=1.0).contains(*p))
            {
                return Err(DatasetError::TargetValue {
                    record,
                    action,
                    value,
                });
            }
            let sum: f32 = target.iter().sum();
            if (sum - 1.0).abs() > TARGET_SUM_TOLERANCE {
                return Err(DatasetError::TargetSum { record, sum });
            }
        }
        Ok(())
    }
}

/// How far from 1 a soft target's probabilities may sum: softmax in f64 rounded to a few f32
/// values is off by a few ulps, a damaged or foreign distribution by far more.
const TARGET_SUM_TOLERANCE: f32 = 1e-4;

/// What makes labelled data unusable: parts of different lengths, or a record (a labelled
/// state, counted from 0) holding a value the cross-entropy cannot take.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DatasetError {
    #[error("{found} choices per state; a network has 1 to 255")]
    Actions { found: usize },
    #[error("{found} observation values for {labels} labels of dimension {dim}")]
    ObservationCount {
        found: usize,
        labels: usize,
        dim: usize,
    },
    #[error("{found} soft target values for {labels} labels of {actions} choices")]
    TargetCount {
        found: usize,
        labels: usize,
        actions: usize,
    },
    #[error("{found} teacher values for {labels} labels of {actions} choices")]
    ValueCount {
        found: usize,
        labels: usize,
        actions: usize,
    },
    #[error("record {record}: teacher value of action {action} is {value}, values lie in [0, 2]")]
    Value {
        record: usize,
        action: usize,
        value: f32,
    },
    #[error("record {record}: label {label} is not one of the {actions} choices")]
    Label {
        record: usize,
        label: u8,
        actions: usize,
    },
    #[error("record {record}: observation value {index} is {value}, observations must be finite")]
    Observation {
        record: usize,
        index: usize,
        value: f32,
    },
    #[error("record {record}: soft target of action {action} is {value}, probabilities must be in [0, 1]")]
    TargetValue {
        record: usize,
        action: usize,
        value: f32,
    },
    #[error("record {record}: soft targets sum to {sum}, a distribution sums to 1")]
    TargetSum { record: usize, sum: f32 },
}

/// One state's loss, its gradient with respect to the network's outputs `z` written into `grad`
/// (one per output).
///
/// Cross-entropy against the distribution `target`: L = -sum_a target_a log softmax(z)_a, whose
/// gradient is softmax(z) - target. Value regression on the teacher's values `target`:
/// L = 1/2 sum_a (z_a - target_a)^2, whose gradient is z - target.
pub(super) fn sample_loss(loss: Loss, z: &[f32], target: &[f32], grad: &mut [f32]) -> f64 {
    assert!(
        z.len() == target.len() && z.len() == grad.len(),
        "one per output"
    );
    let mut total = 0.0f64;
    match loss {
        Loss::CrossEntropy => {
            let max = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let sum: f32 = z.iter().map(|x| (x - max).exp()).sum();
            for a in 0..z.len() {
                let log_p = z[a] - max - sum.ln();
                total -= f64::from(target[a] * log_p);
                grad[a] = log_p.exp() - target[a];
            }
        }
        Loss::ValueRegression => {
            for a in 0..z.len() {
                let d = z[a] - target[a];
                total += 0.5 * f64::from(d * d);
                grad[a] = d;
            }
        }
    }
    total
}

/// What record `i` is trained towards under `loss`, written into `out`: the teacher's values, the
/// soft distribution if there is one, else the chosen action.
fn target_of(data: &Dataset, loss: Loss, i: usize, out: &mut [f32]) {
    match (loss, data.target(i)) {
        (Loss::ValueRegression, _) => out.copy_from_slice(data.value(i).expect("checked")),
        (Loss::CrossEntropy, Some(t)) => out.copy_from_slice(t),
        (Loss::CrossEntropy, None) => {
            out.fill(0.0);
            out[usize::from(data.labels[i])] = 1.0;
        }
    }
}

/// `epochs` passes of minibatch `loss` (its mean over the batch) over the first `states` of the
/// data (the iterations so far); returns the last epoch's mean.
#[allow(clippy::too_many_arguments)]
pub(super) fn train(
    net: &mut Mlp,
    adam: &mut Adam,
    data: &Dataset,
    loss: Loss,
    states: usize,
    epochs: usize,
    batch_size: usize,
    rng: &mut ChaCha8Rng,
) -> f64 {
    let b = batch_size;
    let mut ws = Workspace::new(net, b);
    let mut grads = Gradients::new(net);
    let mut input = Mat::<f32>::zeros(data.dim, b);
    let a = data.actions;
    let mut d_out = Mat::<f32>::zeros(a, b);
    let (mut z, mut target, mut g) = (vec![0.0f32; a], vec![0.0f32; a], vec![0.0f32; a]);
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
            let out = ws.output();
            for (j, &i) in chunk.iter().enumerate() {
                for (k, z) in z.iter_mut().enumerate() {
                    *z = out[(k, j)];
                }
                target_of(data, loss, i, &mut target);
                total += sample_loss(loss, &z, &target, &mut g);
                // The batch's mean: each state's gradient over n.
                for (k, g) in g.iter().enumerate() {
                    d_out[(k, j)] = g / n as f32;
                }
            }
            count += n;
            net.backward(&mut ws, d_out.as_ref().subcols(0, n), &mut grads);
            grads.clip_global_norm(10.0);
            adam.step(net, &grads);
        }
        last = total / count.max(1) as f64;
    }
    last
}

/// How often the network's greedy action agrees with the teacher on the first `n` states.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Agreement {
    /// Share of the states where it is the expert's action (the teacher's best).
    pub argmax: f64,
    /// With the teacher's values: share of the states where its value is within `epsilon` of
    /// the best action's, so that a near-tie counts as agreement.
    pub within_epsilon: Option<f64>,
    /// With the teacher's values: what `within_epsilon` would be for an action drawn uniformly,
    /// the mean share of the actions within `epsilon` of the best (the floor it is read against;
    /// the argmax's is one over the number of choices).
    pub chance_within_epsilon: Option<f64>,
}

/// The network's [`Agreement`] with the labels of the first `n` states.
pub(super) fn agreement(net: &Mlp, data: &Dataset, n: usize, epsilon: f64) -> Agreement {
    let mut ws = SingleWorkspace::new(net);
    let (mut hits, mut near, mut ties) = (0usize, 0usize, 0usize);
    for i in 0..n {
        let a = net.argmax(&data.obs[i * data.dim..(i + 1) * data.dim], &mut ws);
        hits += usize::from(a == usize::from(data.labels[i]));
        if let Some(v) = data.value(i) {
            let best = v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let close = |x: f32| f64::from(x) >= f64::from(best) - epsilon;
            near += usize::from(close(v[a]));
            ties += v.iter().filter(|&&x| close(x)).count();
        }
    }
    let share = |k: usize| k as f64 / n.max(1) as f64;
    let valued = !data.values.is_empty() && data.values.len() >= n * data.actions;
    Agreement {
        argmax: share(hits),
        within_epsilon: valued.then(|| share(near)),
        chance_within_epsilon: valued.then(|| share(ties) / data.actions as f64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Action;

    fn two_states() -> Dataset {
        Dataset {
            dim: 2,
            actions: Action::COUNT,
            obs: vec![1.0, 0.0, 0.0, 1.0],
            labels: vec![3, 1],
            targets: Vec::new(),
            values: Vec::new(),
        }
    }

    fn soft(targets: Vec<[f32; Action::COUNT]>) -> Dataset {
        Dataset {
            targets: targets.concat(),
            ..two_states()
        }
    }

    #[test]
    fn a_dataset_checks_its_parts() {
        assert_eq!(two_states().check(), Ok(()));
        let mut bad = two_states();
        bad.obs.pop();
        assert_eq!(
            bad.check().unwrap_err().to_string(),
            "3 observation values for 2 labels of dimension 2"
        );
        let mut bad = two_states();
        bad.targets = vec![0.2; 5];
        assert_eq!(
            bad.check().unwrap_err().to_string(),
            "5 soft target values for 2 labels of 5 choices"
        );
        let mut bad = two_states();
        bad.actions = 0;
        assert_eq!(
            bad.check().unwrap_err().to_string(),
            "0 choices per state; a network has 1 to 255"
        );
    }

    /// Each impossible value of a well-formed dataset is refused in one line naming its record.
    #[test]
    fn a_dataset_refuses_impossible_values_by_record() {
        let fine = [0.1, 0.2, 0.3, 0.4, 0.0];
        assert_eq!(soft(vec![fine, [0.2; 5]]).check(), Ok(()));
        let mut bad_label = two_states();
        bad_label.labels[1] = 5;
        let mut nan_obs = two_states();
        nan_obs.obs[2] = f32::NAN;
        let mut inf_obs = two_states();
        inf_obs.obs[1] = f32::INFINITY;
        for (bad, expected) in [
            (bad_label, "record 1: label 5 is not one of the 5 choices"),
            (
                nan_obs,
                "record 1: observation value 0 is NaN, observations must be finite",
            ),
            (
                inf_obs,
                "record 0: observation value 1 is inf, observations must be finite",
            ),
            (
                soft(vec![fine, [0.5, -0.25, 0.25, 0.25, 0.25]]),
                "record 1: soft target of action 1 is -0.25, probabilities must be in [0, 1]",
            ),
            (
                soft(vec![[f32::NAN, 0.25, 0.25, 0.25, 0.25], fine]),
                "record 0: soft target of action 0 is NaN, probabilities must be in [0, 1]",
            ),
            (
                soft(vec![fine, [0.25; 5]]),
                "record 1: soft targets sum to 1.25, a distribution sums to 1",
            ),
        ] {
            let err = bad.check().unwrap_err().to_string();
            assert!(!err.contains('\n'));
            assert_eq!(err, expected);
        }
    }

    /// Both losses worked by hand, and their gradients against central differences.
    #[test]
    fn losses_and_gradients_by_hand() {
        // Cross-entropy of equal logits towards action 3: ln 5; gradient 1/5 - [a = 3].
        let mut g = [0.0f32; 5];
        let l = sample_loss(
            Loss::CrossEntropy,
            &[0.0; 5],
            &[0.0, 0.0, 0.0, 1.0, 0.0],
            &mut g,
        );
        assert!((l - 5f64.ln()).abs() < 1e-6, "{l}");
        for (a, g) in g.iter().enumerate() {
            let expected = if a == 3 { -0.8 } else { 0.2 };
            assert!((g - expected).abs() < 1e-6, "{a}: {g}");
        }
        // Value regression: 1/2 (0.5^2 + 1^2) = 0.625; gradient z - v.
        let z = [1.0, 0.0, 0.0, 0.0, 0.5];
        let v = [0.5, 0.0, 0.0, 0.0, 1.5];
        let l = sample_loss(Loss::ValueRegression, &z, &v, &mut g);
        assert!((l - 0.625).abs() < 1e-9, "{l}");
        assert_eq!(g, [0.5, 0.0, 0.0, 0.0, -1.0]);
        let z = [0.3f32, -1.2, 0.7, 2.0, -0.4];
        for (loss, target) in [
            (Loss::CrossEntropy, [0.1, 0.2, 0.3, 0.4, 0.0]),
            (Loss::ValueRegression, [1.9, 0.2, 1.0, 0.6, 1.4]),
        ] {
            sample_loss(loss, &z, &target, &mut g);
            let mut unused = [0.0f32; 5];
            for a in 0..Action::COUNT {
                let h = 1e-2f32;
                let (mut up, mut down) = (z, z);
                up[a] += h;
                down[a] -= h;
                let numeric = (sample_loss(loss, &up, &target, &mut unused)
                    - sample_loss(loss, &down, &target, &mut unused))
                    / f64::from(2.0 * h);
                assert!(
                    (numeric - f64::from(g[a])).abs() < 1e-3,
                    "{loss:?} action {a}: {numeric} against {}",
                    g[a]
                );
            }
        }
    }

    /// Three states built around the network's own choices: in the first its action is the
    /// teacher's best, in the second 0.03 below the best, in the third 0.1 below. With epsilon
    /// 0.05 the argmax agreement is 1/3 and the agreement within epsilon 2/3.
    /// By hand: targets (1/2, 1/2, 0, 0, 0) have entropy ln 2, a hard label 0; their mean over
    /// both states is ln 2 / 2, over the first alone ln 2; value regression has no floor.
    #[test]
    fn target_entropy_by_hand() {
        let data = soft(vec![[0.5, 0.5, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0, 0.0]]);
        let ln2 = std::f64::consts::LN_2;
        let both = data.target_entropy(Loss::CrossEntropy, 2).unwrap();
        assert!((both - ln2 / 2.0).abs() < 1e-12, "{both}");
        let first = data.target_entropy(Loss::CrossEntropy, 1).unwrap();
        assert!((first - ln2).abs() < 1e-12, "{first}");
        assert_eq!(data.target_entropy(Loss::ValueRegression, 2), None);
        assert_eq!(
            two_states().target_entropy(Loss::CrossEntropy, 2),
            Some(0.0)
        );
    }

    #[test]
    fn agreement_within_epsilon_by_hand() {
        let mut rng = <ChaCha8Rng as rand::SeedableRng>::seed_from_u64(4);
        let net = Mlp::new(&[2, 8, Action::COUNT], &mut rng).unwrap();
        let mut ws = SingleWorkspace::new(&net);
        let obs = vec![1.0, 0.0, 0.0, 1.0, -1.0, 0.5];
        let mut data = Dataset {
            dim: 2,
            actions: Action::COUNT,
            obs: obs.clone(),
            labels: Vec::new(),
            targets: Vec::new(),
            values: Vec::new(),
        };
        for (i, below) in [0.0f32, 0.03, 0.1].into_iter().enumerate() {
            let chosen = net.argmax(&obs[2 * i..2 * i + 2], &mut ws);
            let other = (chosen + 1) % Action::COUNT;
            let mut v = [0.5f32; Action::COUNT];
            v[chosen] = 1.5 - below;
            let mut best = chosen;
            if below > 0.0 {
                v[other] = 1.5;
                best = other;
            }
            data.labels.push(best as u8);
            data.values.extend_from_slice(&v);
        }
        let a = agreement(&net, &data, 3, 0.05);
        assert_eq!(a.argmax, 1.0 / 3.0);
        assert_eq!(a.within_epsilon, Some(2.0 / 3.0));
        // Actions within 0.05 of the best: 1, 2 and 1 of the five.
        assert_eq!(a.chance_within_epsilon, Some(4.0 / 15.0));
        data.values.clear();
        assert_eq!(agreement(&net, &data, 3, 0.05).within_epsilon, None);
        // A value off the teacher's scale is refused by record.
        let mut bad = two_states();
        bad.values = [[1.0; 5], [1.0, 2.5, 0.0, 0.0, 0.0]].concat();
        assert_eq!(
            bad.check().unwrap_err().to_string(),
            "record 1: teacher value of action 1 is 2.5, values lie in [0, 2]"
        );
    }
}
