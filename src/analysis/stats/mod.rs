//! Statistics for comparing reinforcement-learning runs.
//!
//! The aggregate metrics follow the conventions of *rliable* (Agarwal et al.,
//! "Deep Reinforcement Learning at the Edge of the Statistical Precipice",
//! NeurIPS 2021) so that numbers in a report can be compared with results
//! computed by that library:
//!
//! * [`iqm`] is `scipy.stats.trim_mean(x, 0.25)`, which is what
//!   `rliable.metrics.aggregate_iqm` calls.
//! * [`stratified_bootstrap_ci`] mirrors `rliable.library.StratifiedBootstrap`
//!   with the default `percentile` interval of `arch`'s `conf_int`.
//!
//! Success rates of evaluation episodes get a [`wilson_interval`]; learning-curve
//! bands use [`mean_ci95`], a Student-t interval of a mean over seeds.
//!
//! Conventions: functions that summarise a slice return `NaN` when the slice is
//! too short for the quantity to exist (for example the mean of nothing), rather
//! than panicking, because reports are often assembled from partial results.
//! Violated preconditions that are programming errors (a confidence level
//! outside `(0, 1)`, a zero-length rolling window) panic, as documented.

use rand::Rng;
use std::collections::VecDeque;

/// The two-sided 95% standard-normal critical value, `Φ⁻¹(0.975)`.
pub const Z_95: f64 = 1.959963984540054;

/// Wilson score interval for a binomial proportion.
///
/// With `p̂ = successes / n`:
///
/// ```text
/// centre    = (p̂ + z²/(2n)) / (1 + z²/n)
/// halfwidth = z / (1 + z²/n) · sqrt( p̂(1 − p̂)/n + z²/(4n²) )
/// interval  = [centre − halfwidth, centre + halfwidth]
/// ```
///
/// Unlike the normal ("Wald") interval it stays inside `[0, 1]` and does not
/// collapse to zero width at 0/n or n/n, which matters for evaluation success
/// rates that are often exactly 0 or 1. Use `z = `[`Z_95`] for a 95% interval.
///
/// With `n == 0` there is no information, so the interval is the whole range
/// `(0.0, 1.0)`. The bounds are clamped to `[0, 1]` to absorb rounding, and are
/// exactly 0 at `successes == 0` and exactly 1 at `successes == n`.
///
/// # Panics
/// If `successes > n`.
pub fn wilson_interval(successes: u64, n: u64, z: f64) -> (f64, f64) {
    assert!(
        successes <= n,
        "wilson_interval: successes ({successes}) exceed trials ({n})"
    );
    if n == 0 {
        return (0.0, 1.0);
    }
    let n_f = n as f64;
    let p = successes as f64 / n_f;
    let z2 = z * z;
    let denom = 1.0 + z2 / n_f;
    let centre = (p + z2 / (2.0 * n_f)) / denom;
    let half = z / denom * (p * (1.0 - p) / n_f + z2 / (4.0 * n_f * n_f)).sqrt();
    // At p̂ = 0 the lower bound is exactly 0 (centre and halfwidth both equal
    // z²/(2n)/(1 + z²/n)), and symmetrically the upper bound at p̂ = 1 is exactly
    // 1; set them directly so rounding cannot report 0.9999999999999999.
    let low = if successes == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let high = if successes == n {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    (low, high)
}

/// Interquartile mean: the 25% trimmed mean, with exactly the semantics of
/// `scipy.stats.trim_mean(values, proportiontocut=0.25)` (which is how rliable's
/// `aggregate_iqm` is defined).
///
/// After sorting the `n` values, `k = floor(0.25 · n)` values are dropped from
/// each end and the remaining `n − 2k` values are averaged:
///
/// ```text
/// IQM = 1/(n − 2k) · Σ_{i=k}^{n−k−1} x_(i)
/// ```
///
/// Whole observations are cut — there is no fractional weighting of boundary
/// values — so for `n` not divisible by 4 slightly more than half the data is
/// kept (e.g. `n = 10` drops 2 from each end and averages 6; `n < 4` drops
/// nothing and is the plain mean).
///
/// Returns `NaN` for an empty slice, as scipy does. NaNs sort after every number
/// (as `np.partition` places them), so a NaN in the input usually propagates.
pub fn iqm(values: &[f64]) -> f64 {
    let n = values.len();
    if n == 0 {
        return f64::NAN;
    }
    // scipy computes `int(0.25 * n)`; 0.25·n is exact in binary floating point,
    // so integer division by 4 gives the same floor.
    let cut = n / 4;
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    mean(&sorted[cut..n - cut])
}

/// Arithmetic mean, `x̄ = (1/n) Σ xᵢ`. `NaN` for an empty slice.
pub fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.iter().sum::<f64>() / values.len() as f64
}

/// Sample standard deviation with Bessel's correction,
/// `s = sqrt( Σ (xᵢ − x̄)² / (n − 1) )`.
///
/// `NaN` when `n < 2`: one observation carries no information about spread.
/// Uses the two-pass formula (subtract the mean first) to avoid the
/// cancellation of the `Σx² − n·x̄²` shortcut.
pub fn sample_std(values: &[f64]) -> f64 {
    let n = values.len();
    if n < 2 {
        return f64::NAN;
    }
    let m = mean(values);
    let ss: f64 = values.iter().map(|x| (x - m) * (x - m)).sum();
    (ss / (n - 1) as f64).sqrt()
}

/// Exact `t_{0.975, ν}` for ν = 1..=30 (index ν − 1), from `scipy.stats.t.ppf`.
const T_975: [f64; 30] = [
    12.706204736174694,
    4.302652729749462,
    3.1824463052837078,
    2.7764451051977934,
    2.5705818356363146,
    2.4469118511449786,
    2.364624251592784,
    2.306004135204166,
    2.262157162798205,
    2.228138851986274,
    2.200985160091639,
    2.1788128296672284,
    2.1603686564627913,
    2.144786687917804,
    2.131449545559776,
    2.1199052992212546,
    2.1098155778333156,
    2.1009220402410382,
    2.0930240544083087,
    2.085963447265864,
    2.0796138447276795,
    2.0738730679040254,
    2.0686576104190486,
    2.0638985616280245,
    2.0595385527532972,
    2.0555294386428735,
    2.0518305164802846,
    2.0484071417952454,
    2.045229642132703,
    2.0422724563012378,
];

/// The 97.5% quantile of Student's t distribution with `df` degrees of freedom
/// (the critical value of a two-sided 95% interval).
///
/// For `df ≤ 30` this is an exact table. Above 30 it uses the Cornish–Fisher
/// expansion of the t quantile around the normal one (Abramowitz & Stegun
/// 26.7.5), with `z = `[`Z_95`]:
///
/// ```text
/// t ≈ z + g₁/ν + g₂/ν² + g₃/ν³ + g₄/ν⁴
/// g₁ = (z³ + z)/4
/// g₂ = (5z⁵ + 16z³ + 3z)/96
/// g₃ = (3z⁷ + 19z⁵ + 17z³ − 15z)/384
/// g₄ = (79z⁹ + 776z⁷ + 1482z⁵ − 1920z³ − 945z)/92160
/// ```
///
/// whose error is below 3·10⁻⁸ for ν > 30, so there is no visible jump where
/// the table ends, and it tends to `z` as `ν → ∞`.
///
/// Returns `NaN` for `df == 0`.
pub fn t_critical_975(df: u64) -> f64 {
    match df {
        0 => f64::NAN,
        1..=30 => T_975[(df - 1) as usize],
        _ => {
            let z = Z_95;
            let v = df as f64;
            let z2 = z * z;
            let z3 = z2 * z;
            let z5 = z3 * z2;
            let z7 = z5 * z2;
            let z9 = z7 * z2;
            let g1 = (z3 + z) / 4.0;
            let g2 = (5.0 * z5 + 16.0 * z3 + 3.0 * z) / 96.0;
            let g3 = (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / 384.0;
            let g4 = (79.0 * z9 + 776.0 * z7 + 1482.0 * z5 - 1920.0 * z3 - 945.0 * z) / 92160.0;
            z + g1 / v + g2 / (v * v) + g3 / (v * v * v) + g4 / (v * v * v * v)
        }
    }
}

/// A two-sided 95% Student-t confidence interval for the mean, returned as
/// `(mean, low, high)`:
///
/// ```text
/// x̄ ± t_{0.975, n−1} · s / sqrt(n)
/// ```
///
/// Student-t rather than the normal `1.96` because learning curves are usually
/// averaged over a handful of seeds, where `1.96` gives intervals that are
/// noticeably too narrow (with 5 seeds the t multiplier is 2.78). For large
/// `n` the two agree. See [`t_critical_975`].
///
/// * `n == 0`: all three values are `NaN`.
/// * `n == 1`: the mean is the single value and both bounds are `NaN`, since
///   no spread can be estimated from one run. Plotting code in
///   [`crate::analysis::report`] draws no band where a bound is not finite.
pub fn mean_ci95(values: &[f64]) -> (f64, f64, f64) {
    let n = values.len();
    let m = mean(values);
    if n < 2 {
        return (m, f64::NAN, f64::NAN);
    }
    let half = t_critical_975((n - 1) as u64) * sample_std(values) / (n as f64).sqrt();
    (m, m - half, m + half)
}

/// Applies `statistic` over a trailing window: output `i` is
/// `statistic(values[i + 1 − w ..= i])` with `w = min(window, i + 1)`.
///
/// The output has the same length as the input so that it lines up with the
/// x values of a learning curve; the first `window − 1` entries use the shorter
/// prefix that is available instead of being dropped.
///
/// # Panics
/// If `window == 0`.
pub fn rolling_window(values: &[f64], window: usize, statistic: fn(&[f64]) -> f64) -> Vec<f64> {
    assert!(window > 0, "rolling_window: window must be at least 1");
    (0..values.len())
        .map(|i| {
            let start = (i + 1).saturating_sub(window);
            statistic(&values[start..=i])
        })
        .collect()
}

/// Trailing rolling mean; [`rolling_window`] with [`mean`].
///
/// # Panics
/// If `window == 0`.
pub fn rolling_mean(values: &[f64], window: usize) -> Vec<f64> {
    rolling_window(values, window, mean)
}

/// The `q`-quantile (`q ∈ [0, 1]`) of already **sorted** values with linear
/// interpolation between order statistics — numpy's default
/// `np.percentile(x, 100·q)` ("linear", Hyndman & Fan type 7):
///
/// ```text
/// h = (n − 1)·q,   Q(q) = x_(⌊h⌋) + (h − ⌊h⌋)·(x_(⌊h⌋+1) − x_(⌊h⌋))
/// ```
///
/// `NaN` for an empty slice.
///
/// # Panics
/// If `q` is outside `[0, 1]`.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    assert!(
        (0.0..=1.0).contains(&q),
        "quantile_sorted: q = {q} is outside [0, 1]"
    );
    let n = sorted.len();
    if n == 0 {
        return f64::NAN;
    }
    let h = (n - 1) as f64 * q;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    let frac = h - lo as f64;
    let (a, b) = (sorted[lo], sorted[hi]);
    // Equal neighbours return exactly that value (no `a + 0·(b − a)` rounding),
    // which keeps degenerate bootstrap distributions at zero width.
    if a == b {
        a
    } else {
        a + frac * (b - a)
    }
}

/// The median, `None` for no values: the middle value, or the mean of the two middle ones (sorts
/// `values` in place).
pub fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    Some(if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    })
}

/// The success rate over the last `window` episodes: the one rolling rate of the crate (training
/// progress, time to threshold, the dashboard, the reward schedule's adaptive switch).
#[derive(Debug, Clone, PartialEq)]
pub struct RollingRate {
    window: usize,
    recent: VecDeque<bool>,
    hits: usize,
}

impl RollingRate {
    /// An empty rate over `window` episodes (at least 1).
    pub fn new(window: usize) -> Self {
        RollingRate {
            window: window.max(1),
            recent: VecDeque::with_capacity(window.max(1)),
            hits: 0,
        }
    }

    /// Adds one episode and returns the rate including it.
    pub fn push(&mut self, success: bool) -> f64 {
        if self.recent.len() == self.window && self.recent.pop_front() == Some(true) {
            self.hits -= 1;
        }
        self.recent.push_back(success);
        self.hits += usize::from(success);
        self.rate().unwrap_or(0.0)
    }

    /// The rate, or `None` before any episode.
    pub fn rate(&self) -> Option<f64> {
        (!self.recent.is_empty()).then(|| self.hits as f64 / self.recent.len() as f64)
    }

    /// Successes in the window.
    pub fn hits(&self) -> usize {
        self.hits
    }

    /// Episodes in the window (at most [`RollingRate::window`]).
    pub fn len(&self) -> usize {
        self.recent.len()
    }

    pub fn is_empty(&self) -> bool {
        self.recent.is_empty()
    }

    /// The window holds `window` episodes.
    pub fn is_full(&self) -> bool {
        self.recent.len() == self.window
    }

    /// Whether the rate over a full window reaches `threshold` (counted in whole episodes, so a
    /// threshold of 0.5 over 20 episodes means 10 successes, free of rounding).
    pub fn full_and_reaches(&self, threshold: f64) -> bool {
        self.is_full() && self.hits as f64 >= threshold * self.window as f64 - 1e-9
    }

    pub fn window(&self) -> usize {
        self.window
    }

    /// The flags in the window, oldest first.
    pub fn flags(&self) -> impl Iterator<Item = bool> + '_ {
        self.recent.iter().copied()
    }
}

/// Draws `reps` stratified bootstrap replicates of `statistic`.
///
/// `scores[t]` holds the runs of task (stratum) `t`. Each replicate resamples,
/// independently for every task, as many runs as that task has, uniformly with
/// replacement from that task's own runs only; the resampled runs of all tasks
/// are pooled into one slice and `statistic` is applied to it. Tasks are never
/// resampled or mixed, matching rliable's `StratifiedBootstrap` with its default
/// `task_bootstrap=False`. Tasks with no runs contribute nothing.
///
/// The pooled slice lists task 0's resampled runs first, then task 1's, and so
/// on; statistics such as [`mean`] and [`iqm`] do not depend on that order.
///
/// Deterministic for a given `rng` state.
pub fn stratified_bootstrap_samples<R: Rng + ?Sized>(
    scores: &[Vec<f64>],
    statistic: fn(&[f64]) -> f64,
    reps: usize,
    rng: &mut R,
) -> Vec<f64> {
    let total: usize = scores.iter().map(Vec::len).sum();
    // One buffer reused across replicates: the pooled sample size never changes.
    let mut pooled = Vec::with_capacity(total);
    (0..reps)
        .map(|_| {
            pooled.clear();
            for task in scores.iter().filter(|t| !t.is_empty()) {
                for _ in 0..task.len() {
                    pooled.push(task[rng.random_range(0..task.len())]);
                }
            }
            statistic(&pooled)
        })
        .collect()
}

/// Stratified-bootstrap percentile confidence interval of an aggregate metric,
/// returned as `(point, low, high)`.
///
/// * `point` is `statistic` of all runs of all tasks pooled (the original data).
/// * The bootstrap distribution comes from [`stratified_bootstrap_samples`].
/// * The interval is the percentile interval, as in `arch`'s
///   `conf_int(method="percentile")` that rliable uses: with
///   `α = (1 − confidence)/2`, `low` and `high` are the `α` and `1 − α`
///   quantiles of the replicates, linearly interpolated ([`quantile_sorted`]).
///
/// rliable's defaults are `reps = 50_000`, `confidence = 0.95`. Pass [`iqm`] or
/// [`mean`] as the statistic. With equal run counts per task the pooled mean
/// equals rliable's `aggregate_mean` (the mean of per-task means); with unequal
/// counts it weights tasks by their run counts instead.
///
/// With `reps == 0`, or no runs at all, the bounds are `NaN`. NaN replicates
/// are ordered after all numbers (so they widen the upper end rather than
/// vanishing silently).
///
/// # Panics
/// If `confidence` is not strictly between 0 and 1.
pub fn stratified_bootstrap_ci<R: Rng + ?Sized>(
    scores: &[Vec<f64>],
    statistic: fn(&[f64]) -> f64,
    reps: usize,
    confidence: f64,
    rng: &mut R,
) -> (f64, f64, f64) {
    assert!(
        confidence > 0.0 && confidence < 1.0,
        "stratified_bootstrap_ci: confidence = {confidence} must be in (0, 1)"
    );
    let pooled: Vec<f64> = scores.iter().flatten().copied().collect();
    let point = statistic(&pooled);
    if pooled.is_empty() || reps == 0 {
        return (point, f64::NAN, f64::NAN);
    }
    let mut replicates = stratified_bootstrap_samples(scores, statistic, reps, rng);
    replicates.sort_by(f64::total_cmp);
    let alpha = (1.0 - confidence) / 2.0;
    (
        point,
        quantile_sorted(&replicates, alpha),
        quantile_sorted(&replicates, 1.0 - alpha),
    )
}

#[cfg(test)]
mod rolling_tests {
    use super::*;

    #[test]
    fn rolling_rate_forgets_old_episodes() {
        let mut r = RollingRate::new(2);
        assert_eq!(r.rate(), None);
        assert_eq!(r.push(true), 1.0);
        assert!(!r.is_full());
        assert_eq!(r.push(false), 0.5);
        assert!(r.full_and_reaches(0.5) && !r.full_and_reaches(0.6));
        assert_eq!(r.push(false), 0.0);
        assert_eq!(r.push(true), 0.5);
        assert_eq!(r.flags().collect::<Vec<_>>(), vec![false, true]);
    }

    #[test]
    fn median_of_odd_even_and_empty() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&mut []), None);
    }
}

#[cfg(test)]
mod tests;
