//! A k-means codebook: the table's states are k centroids fitted (linfa) on observations the
//! baseline evaders meet; an observation's state is its nearest centroid.
//!
//! The fit runs once, at build time, seeded from the run seed, so a run stays a pure function of its
//! seed. Lookups never touch linfa: they scan a flat centroid array, allocation-free.

use super::{Discretizer, QTableError};
use crate::agents::episode::play_episode;
use crate::agents::ActMode;
use crate::agents::{baseline, BaselineKind};
use crate::scenario::Scenario;
use crate::sim::seeds::{mix64, train_episode_seed};
use crate::sim::Env;
use linfa::traits::Fit;
use linfa::DatasetBase;
use linfa_clustering::{KMeans, KMeansInit};
use ndarray::Array2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_xoshiro::rand_core::SeedableRng as _;
use rand_xoshiro::Xoshiro256Plus;
use serde::{Deserialize, Serialize};

/// How the centroids are seeded before Lloyd's iterations (linfa's `KMeansInit`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum CentroidInit {
    /// k distinct sampled observations. The default: linfa's k-means++ recomputes every point's
    /// distance to every chosen centroid at each pick, O(n k^2 d), which at k = 256 and 20,000
    /// samples costs tens of seconds, while from random seeds 50 iterations reach the same
    /// inertia within about 0.5% on slow-3.
    #[default]
    #[serde(rename = "random")]
    Random,
    /// k-means++ (Arthur and Vassilvitskii 2007).
    #[serde(rename = "kmeans++")]
    KMeansPlusPlus,
    /// k-means|| (Bahmani et al. 2012), linfa's parallel k-means++.
    #[serde(rename = "kmeans-par")]
    KMeansParallel,
}

/// Settings of the k-means codebook.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KMeansConfig {
    /// k: number of centroids, which is the number of table states.
    pub k: usize,
    /// Observations gathered to fit on.
    pub samples: usize,
    /// Keep one observation in this many steps: consecutive ones are near duplicates.
    pub sample_stride: usize,
    /// Baseline evaders whose episodes supply the observations, taking turns episode by episode.
    pub sample_evaders: Vec<String>,
    /// How the centroids are seeded: `random`, `kmeans++` or `kmeans-par`.
    pub init: CentroidInit,
    /// Most Lloyd iterations per run.
    pub max_iterations: u64,
    /// A run stops once the centroids move less than this in total (linfa's tolerance).
    pub tolerance: f64,
    /// Independent k-means++ starts; the one with the lowest inertia is kept.
    pub runs: usize,
}

impl Default for KMeansConfig {
    fn default() -> Self {
        KMeansConfig {
            k: 256,
            samples: 20_000,
            sample_stride: 4,
            sample_evaders: vec!["random".into(), "flee".into()],
            init: CentroidInit::Random,
            max_iterations: 50,
            tolerance: 1e-4,
            runs: 1,
        }
    }
}

/// Most centroids a codebook may have.
pub const MAX_K: usize = 1 << 16;

impl KMeansConfig {
    /// Checks every value (part of [`super::QTableConfig::check`]); errors name the key (under
    /// `prefix`) and the value.
    pub fn check(&self, prefix: &str) -> Result<(), QTableError> {
        let key = |k: &str| format!("{prefix}.{k}");
        let invalid = |key, message| QTableError::Invalid { key, message };
        if !(1..=MAX_K).contains(&self.k) {
            return Err(invalid(
                key("k"),
                format!("must be in 1..={MAX_K}, got {}", self.k),
            ));
        }
        if self.samples < self.k {
            return Err(invalid(
                key("samples"),
                format!("must be at least k = {}, got {}", self.k, self.samples),
            ));
        }
        if self.sample_stride == 0 {
            return Err(invalid(key("sample_stride"), "must be >= 1, got 0".into()));
        }
        if self.sample_evaders.is_empty() {
            return Err(invalid(
                key("sample_evaders"),
                "must name at least one evader".into(),
            ));
        }
        if let Some(bad) = self
            .sample_evaders
            .iter()
            .find(|e| BaselineKind::from_name(e).is_none())
        {
            return Err(invalid(
                key("sample_evaders"),
                format!(
                    "has unknown evader `{bad}` (known: {})",
                    BaselineKind::names()
                ),
            ));
        }
        if self.max_iterations == 0 {
            return Err(invalid(key("max_iterations"), "must be >= 1, got 0".into()));
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(invalid(
                key("tolerance"),
                format!("must be > 0, got {}", self.tolerance),
            ));
        }
        if self.runs == 0 {
            return Err(invalid(key("runs"), "must be >= 1, got 0".into()));
        }
        Ok(())
    }
}

/// The fitted codebook: k centroids of dimension `dim`. Serialized as the row-major centroids
/// alone; the lookup layout is rebuilt on load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "CodebookSnapshot", into = "CodebookSnapshot")]
pub struct KMeansCodebook {
    dim: usize,
    /// Row-major: centroid i is `centroids[i * dim..(i + 1) * dim]`.
    centroids: Vec<f32>,
    /// The same numbers in blocks of [`LANES`] centroids, dimension-major within a block
    /// (`blocked[block * dim + j][lane]`): one pass over a block computes LANES
    /// distances side by side, which the compiler turns into SIMD arithmetic. Padded with
    /// centroids at infinity.
    blocked: Vec<[f32; LANES]>,
}

/// Centroids per block of the lookup layout.
const LANES: usize = 8;

/// What a codebook stores in a policy: its centroids.
#[derive(Serialize, Deserialize)]
struct CodebookSnapshot {
    dim: usize,
    centroids: Vec<f32>,
}

impl From<KMeansCodebook> for CodebookSnapshot {
    fn from(book: KMeansCodebook) -> Self {
        CodebookSnapshot {
            dim: book.dim,
            centroids: book.centroids,
        }
    }
}

impl TryFrom<CodebookSnapshot> for KMeansCodebook {
    type Error = String;

    fn try_from(s: CodebookSnapshot) -> Result<Self, String> {
        let len = s.centroids.len();
        KMeansCodebook::from_centroids(s.dim, s.centroids)
            .ok_or_else(|| format!("{len} centroid values do not make rows of length {}", s.dim))
    }
}

impl KMeansCodebook {
    /// A codebook from a flat row-major centroid array; `None` if it is empty or ragged.
    pub fn from_centroids(dim: usize, centroids: Vec<f32>) -> Option<Self> {
        if dim == 0 || centroids.is_empty() || !centroids.len().is_multiple_of(dim) {
            return None;
        }
        let k = centroids.len() / dim;
        let blocks = k.div_ceil(LANES);
        // Padding centroids sit at infinity: never nearer than a real one.
        let mut blocked = vec![[f32::INFINITY; LANES]; blocks * dim];
        for (i, centroid) in centroids.chunks_exact(dim).enumerate() {
            let (block, lane) = (i / LANES, i % LANES);
            for (j, &c) in centroid.iter().enumerate() {
                blocked[block * dim + j][lane] = c;
            }
        }
        Some(KMeansCodebook {
            dim,
            centroids,
            blocked,
        })
    }

    /// Length of the observation vectors it reads.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// k.
    pub fn k(&self) -> usize {
        self.centroids.len() / self.dim
    }

    /// The centroids, row-major (`k * dim` values).
    pub fn centroids(&self) -> &[f32] {
        &self.centroids
    }

    /// Index of the centroid nearest to `obs` in Euclidean distance; ties go to the lower index.
    /// Each squared distance is summed over dimensions in order, as a plain loop would.
    #[inline]
    pub fn nearest(&self, obs: &[f32]) -> usize {
        let obs = &obs[..self.dim];
        // Lane l sees centroids l, l + LANES, l + 2 LANES, ...: keep each lane's best, branch-free,
        // and pick among the lanes at the end.
        let mut lane_d2 = [f32::INFINITY; LANES];
        let mut lane_block = [0u32; LANES];
        for (block, columns) in self.blocked.chunks_exact(self.dim).enumerate() {
            let mut d2 = [0.0f32; LANES];
            for (column, &o) in columns.iter().zip(obs) {
                for lane in 0..LANES {
                    let d = column[lane] - o;
                    d2[lane] += d * d;
                }
            }
            for lane in 0..LANES {
                // Strict: within a lane the earlier block, so the lower index, wins a tie.
                let closer = d2[lane] < lane_d2[lane];
                lane_d2[lane] = if closer { d2[lane] } else { lane_d2[lane] };
                lane_block[lane] = if closer {
                    block as u32
                } else {
                    lane_block[lane]
                };
            }
        }
        let mut best = (0, f32::INFINITY);
        for lane in 0..LANES {
            let i = lane_block[lane] as usize * LANES + lane;
            let d = lane_d2[lane];
            if d < best.1 || (d == best.1 && i < best.0) {
                best = (i, d);
            }
        }
        best.0
    }
}

impl Discretizer for KMeansCodebook {
    fn state_count(&self) -> usize {
        self.k()
    }

    fn state(&self, obs: &[f32]) -> usize {
        self.nearest(obs)
    }
}

/// Observations met by the baseline evaders on `scenario`, from the training episode seeds of
/// `seed`: `config.samples` rows of the observation's length, flattened. Terminal observations
/// (never acted in) are skipped.
pub fn gather_observations(config: &KMeansConfig, scenario: &Scenario, seed: u64) -> Vec<f32> {
    let mut env = Env::new(scenario);
    let spec = *env.observation_spec();
    let dim = env.observation_size();
    let mut rows = Vec::with_capacity(config.samples * dim);
    let mut obs = vec![0.0f32; dim];
    let mut rng = ChaCha8Rng::seed_from_u64(mix64(seed ^ 0x6B6D_6561_6E73));
    let mut step = 0usize;
    let mut episode = 0u64;
    while rows.len() < config.samples * dim {
        let name = &config.sample_evaders[episode as usize % config.sample_evaders.len()];
        let mut evader = baseline(name, scenario).expect("validated evader name");
        let episode_seed = train_episode_seed(seed, episode);
        play_episode(
            &mut env,
            evader.as_mut(),
            episode_seed,
            ActMode::Explore,
            &mut rng,
            |world, result| {
                let terminal = result.is_some_and(|(_, r)| r.outcome.is_some());
                if terminal || rows.len() >= config.samples * dim {
                    return;
                }
                if step.is_multiple_of(config.sample_stride) {
                    spec.encode(world, &mut obs);
                    rows.extend_from_slice(&obs);
                }
                step += 1;
            },
        );
        episode += 1;
    }
    rows
}

/// Why a codebook could not be fitted.
#[derive(Debug, thiserror::Error)]
#[error("k-means fit failed: {0}")]
pub struct FitError(pub String);

/// Fits the codebook for `scenario`: gathers observations, then runs linfa's k-means with an RNG
/// seeded from `seed`. Deterministic: same seed, same centroids.
pub fn fit(
    config: &KMeansConfig,
    scenario: &Scenario,
    seed: u64,
) -> Result<KMeansCodebook, FitError> {
    let rows = gather_observations(config, scenario, seed);
    let dim = scenario.observation_size();
    fit_rows(config, dim, &rows, seed)
}

/// Fits k centroids to flat rows of length `dim` (the fitting half of [`fit`]).
pub fn fit_rows(
    config: &KMeansConfig,
    dim: usize,
    rows: &[f32],
    seed: u64,
) -> Result<KMeansCodebook, FitError> {
    let n = rows.len() / dim;
    let records = Array2::from_shape_vec((n, dim), rows[..n * dim].to_vec())
        .map_err(|e| FitError(e.to_string()))?;
    // linfa is of the rand 0.8 generation: its RNG must be too.
    let rng = Xoshiro256Plus::seed_from_u64(mix64(seed ^ 0x0C0D_E0B0_0C00_0001));
    let init = match config.init {
        CentroidInit::Random => KMeansInit::Random,
        CentroidInit::KMeansPlusPlus => KMeansInit::KMeansPlusPlus,
        CentroidInit::KMeansParallel => KMeansInit::KMeansPara,
    };
    let model = KMeans::params_with_rng(config.k, rng)
        .init_method(init)
        .n_runs(config.runs)
        .max_n_iterations(config.max_iterations)
        .tolerance(config.tolerance as f32)
        .fit(&DatasetBase::from(records))
        .map_err(|e| FitError(e.to_string()))?;
    let centroids = model.centroids().iter().copied().collect();
    KMeansCodebook::from_centroids(dim, centroids).ok_or_else(|| FitError("no centroids".into()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    fn small() -> KMeansConfig {
        KMeansConfig {
            k: 16,
            samples: 2_000,
            ..KMeansConfig::default()
        }
    }

    #[test]
    fn fit_is_deterministic_for_a_seed_and_differs_across_seeds() {
        let s = Scenario::load("slow-3").unwrap();
        let a = fit(&small(), &s, 11).unwrap();
        let b = fit(&small(), &s, 11).unwrap();
        let c = fit(&small(), &s, 12).unwrap();
        assert_eq!(a.k(), 16);
        assert_eq!(a.dim(), s.observation_size());
        assert_eq!(a.centroids(), b.centroids());
        assert_ne!(a.centroids(), c.centroids());
        assert!(a
            .centroids()
            .iter()
            .all(|c| c.is_finite() && c.abs() <= 1.0));
    }

    #[test]
    fn gathering_yields_the_asked_count_of_in_range_rows() {
        let s = Scenario::load("slow-3").unwrap();
        let rows = gather_observations(&small(), &s, 3);
        let dim = s.observation_size();
        assert_eq!(rows.len(), 2_000 * dim);
        assert!(rows.iter().all(|v| (-1.0..=1.0).contains(v)));
        // Sampled rows are spread out: not all from one episode's start.
        assert_ne!(rows[..dim], rows[rows.len() - dim..]);
    }

    #[test]
    fn lookup_is_the_true_nearest_centroid() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let dim = 16;
        let k = 256;
        let centroids: Vec<f32> = (0..k * dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        let book = KMeansCodebook::from_centroids(dim, centroids.clone()).unwrap();
        for _ in 0..2_000 {
            let p: Vec<f32> = (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect();
            // Brute force in f64.
            let dist = |i: usize| -> f64 {
                (0..dim)
                    .map(|j| f64::from(centroids[i * dim + j]) - f64::from(p[j]))
                    .map(|d| d * d)
                    .sum()
            };
            let best = (0..k).min_by(|&a, &b| dist(a).total_cmp(&dist(b))).unwrap();
            let got = book.nearest(&p);
            // Summed in the same order, f32 brute force agrees exactly.
            let dist32 = |i: usize| -> f32 {
                let mut d2 = 0.0f32;
                for j in 0..dim {
                    d2 += (centroids[i * dim + j] - p[j]) * (centroids[i * dim + j] - p[j]);
                }
                d2
            };
            let best32 = (0..k).fold(0, |b, i| if dist32(i) < dist32(b) { i } else { b });
            assert_eq!(got, best32);
            assert!(
                got == best || (dist(got) - dist(best)).abs() < 1e-5,
                "got {got} at {}, nearest {best} at {}",
                dist(got),
                dist(best)
            );
            assert_eq!(book.state(&p), got);
        }
    }

    #[test]
    fn codebooks_of_any_k_and_dim_round_trip_through_bincode() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for (k, dim) in [(1, 1), (7, 3), (9, 16), (17, 21)] {
            let centroids: Vec<f32> = (0..k * dim).map(|_| rng.random_range(-1.0..1.0)).collect();
            let book = KMeansCodebook::from_centroids(dim, centroids.clone()).unwrap();
            for i in 0..k {
                assert_eq!(book.nearest(&centroids[i * dim..(i + 1) * dim]), i);
            }
            let bytes = bincode::serialize(&book).unwrap();
            let back: KMeansCodebook = bincode::deserialize(&bytes).unwrap();
            assert_eq!(back, book);
        }
        let ragged = bincode::serialize(&(3usize, vec![1.0f32; 4])).unwrap();
        let err = bincode::deserialize::<KMeansCodebook>(&ragged).unwrap_err();
        assert!(err.to_string().contains("rows of length 3"), "{err}");
    }

    #[test]
    fn ties_go_to_the_lowest_index_and_ragged_codebooks_are_refused() {
        let book = KMeansCodebook::from_centroids(2, vec![1.0, 0.0, -1.0, 0.0, 0.0, 5.0]).unwrap();
        assert_eq!(book.nearest(&[0.0, 0.0]), 0);
        assert_eq!(book.nearest(&[-0.9, 0.1]), 1);
        assert_eq!(book.nearest(&[0.0, 4.0]), 2);
        // Duplicates in the same lane (0 and 8) and in different lanes (3 and 11).
        let mut centroids: Vec<f32> = (0..12).flat_map(|i| [i as f32, 10.0]).collect();
        centroids[16..18].copy_from_slice(&[0.0, 10.0]);
        centroids[22..24].copy_from_slice(&[3.0, 10.0]);
        let book = KMeansCodebook::from_centroids(2, centroids).unwrap();
        assert_eq!(book.nearest(&[0.0, 10.0]), 0);
        assert_eq!(book.nearest(&[3.1, 10.0]), 3);
        assert_eq!(book.nearest(&[9.0, 10.0]), 9);
        assert!(KMeansCodebook::from_centroids(2, vec![1.0, 0.0, 3.0]).is_none());
        assert!(KMeansCodebook::from_centroids(0, vec![]).is_none());
    }

    /// The key and the message of a refusal.
    fn parts(e: QTableError) -> (String, String) {
        match e {
            QTableError::Invalid { key, message } => (key, message),
            other => panic!("not a refused value: {other}"),
        }
    }

    #[test]
    fn validation_names_the_key_and_value() {
        let bad = KMeansConfig {
            k: 300,
            samples: 100,
            ..KMeansConfig::default()
        };
        let (key, msg) = parts(bad.check("qtable.discretizer").unwrap_err());
        assert_eq!(key, "qtable.discretizer.samples");
        assert!(msg.contains("got 100"), "{msg}");
        let bad = KMeansConfig {
            sample_evaders: vec!["dqn".into()],
            ..KMeansConfig::default()
        };
        assert!(parts(bad.check("q").unwrap_err()).1.contains("`dqn`"));
        let bad = KMeansConfig {
            k: 0,
            ..KMeansConfig::default()
        };
        assert_eq!(parts(bad.check("q").unwrap_err()).0, "q.k");
        assert!(KMeansConfig::default().check("q").is_ok());
    }
}
