//! What the runs say: time to the success threshold, rolling success at a step, and the report's
//! cells (IQM with stratified bootstrap intervals for learners, Wilson intervals for baselines).

use super::execute::RunResult;
use super::spec::CompareSpec;
use super::{BOOTSTRAP_REPS, CURVE_POINTS};
use crate::analysis::stats::{iqm, mean, median, stratified_bootstrap_ci, RollingRate};
use crate::experiment::run::ROLLING_WINDOW;
use crate::learn::train::EpisodeRecord;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::BTreeSet;

/// A cell of the report: one scenario and one agent, over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellSummary {
    pub scenario: String,
    pub regime: String,
    pub pursuers: usize,
    pub agent: String,
    /// Runs in the cell (seeds; 1 for a baseline).
    pub runs: usize,
    /// IQM across seeds of the held-out success rate (a baseline: its success rate).
    pub success: f64,
    /// 95% CI: stratified bootstrap of the IQM (learners), Wilson over episodes (baselines).
    pub ci_low: f64,
    pub ci_high: f64,
    pub mean_survival_s: f64,
    /// The first of the learning-curve figure's points ([`curve_points`]) at which the curve it
    /// draws (the mean over seeds of the rolling training success) is at or above the
    /// threshold, so that the table and the figure say the same; `None` if the curve never is.
    pub steps_to_threshold: Option<u64>,
    /// Runs whose own rolling success is at or above the threshold at that point.
    pub runs_at_threshold: usize,
    /// Median over the runs of the training wall seconds at that point.
    pub median_wall_s_to_threshold: Option<f64>,
    /// Median training wall time of the cell's runs.
    pub median_train_wall_s: Option<f64>,
}

/// The first episode at which the rolling success rate over the last [`ROLLING_WINDOW`] completed
/// training episodes (a full window) reaches `threshold`: its env steps and wall seconds.
pub fn time_to_threshold(rows: &[EpisodeRecord], threshold: f64) -> Option<(u64, f64)> {
    let mut rate = RollingRate::new(ROLLING_WINDOW);
    for r in rows.iter().filter(|r| r.is_complete()) {
        rate.push(r.is_success());
        if rate.full_and_reaches(threshold) {
            return Some((r.env_steps, r.wall_s));
        }
    }
    None
}

/// The rolling training success rate at env step `x`: over the last [`ROLLING_WINDOW`] completed
/// episodes that ended by then (fewer early on), `None` before the first.
pub fn success_at(rows: &[EpisodeRecord], x: u64) -> Option<f64> {
    let mut rate = RollingRate::new(ROLLING_WINDOW);
    for r in rows.iter().filter(|r| r.is_complete() && r.env_steps <= x) {
        rate.push(r.is_success());
    }
    rate.rate()
}

/// The env steps at which the learning-curve figure samples every run: `CURVE_POINTS` evenly
/// spaced points up to the budget.
pub fn curve_points(steps: u64) -> Vec<u64> {
    (1..=CURVE_POINTS)
        .map(|k| steps * k / CURVE_POINTS)
        .collect()
}

/// The training wall seconds at env step `x`: those of the last episode that ended by then (0
/// before the first).
fn wall_at(rows: &[EpisodeRecord], x: u64) -> f64 {
    let i = rows.partition_point(|r| r.env_steps <= x);
    i.checked_sub(1).map_or(0.0, |i| rows[i].wall_s)
}

/// Where the mean over `runs` of the rolling training success first reaches `threshold` at one
/// of the figure's points: that point, how many runs are at or above it there, and the median
/// of their wall seconds at it.
pub fn mean_curve_reaches(
    runs: &[&[EpisodeRecord]],
    steps: u64,
    threshold: f64,
) -> Option<(u64, usize, f64)> {
    curve_points(steps).into_iter().find_map(|x| {
        let rates: Option<Vec<f64>> = runs.iter().map(|r| success_at(r, x)).collect();
        let rates = rates?;
        (mean(&rates) >= threshold).then(|| {
            let mut walls: Vec<f64> = runs.iter().map(|r| wall_at(r, x)).collect();
            let at = rates.iter().filter(|&&v| v >= threshold).count();
            (x, at, median(&mut walls).unwrap_or(0.0))
        })
    })
}

/// The report's cells, in grid order.
pub(super) fn summarize(spec: &CompareSpec, results: &[RunResult]) -> Vec<CellSummary> {
    let mut cells: Vec<CellSummary> = Vec::new();
    let mut seen = BTreeSet::new();
    for r in results {
        let key = (r.task.scenario.name.clone(), r.task.agent.clone());
        if !seen.insert(key.clone()) {
            continue;
        }
        let runs: Vec<&RunResult> = results
            .iter()
            .filter(|o| o.task.scenario.name == key.0 && o.task.agent == key.1)
            .collect();
        let rates: Vec<f64> = runs.iter().map(|o| o.eval.success_rate).collect();
        let (success, ci_low, ci_high) = if r.task.config.is_some() {
            let mut rng = ChaCha8Rng::seed_from_u64(0);
            stratified_bootstrap_ci(
                std::slice::from_ref(&rates),
                iqm,
                BOOTSTRAP_REPS,
                0.95,
                &mut rng,
            )
        } else {
            let e = &r.eval;
            (e.success_rate, e.wilson_low, e.wilson_high)
        };
        let trained = r.task.config.is_some();
        let curves: Vec<&[EpisodeRecord]> = runs.iter().map(|o| o.metrics.as_slice()).collect();
        let reached = trained
            .then(|| mean_curve_reaches(&curves, spec.steps, spec.threshold))
            .flatten();
        let mut train_walls: Vec<f64> = runs
            .iter()
            .filter_map(|o| o.metrics.last().map(|m| m.wall_s))
            .collect();
        cells.push(CellSummary {
            scenario: key.0.clone(),
            regime: r.task.scenario.regime.as_str().to_string(),
            pursuers: r.task.scenario.pursuers,
            agent: key.1.clone(),
            runs: runs.len(),
            success,
            ci_low,
            ci_high,
            mean_survival_s: mean(
                &runs
                    .iter()
                    .map(|o| o.eval.mean_survival_s)
                    .collect::<Vec<_>>(),
            ),
            steps_to_threshold: reached.map(|x| x.0),
            runs_at_threshold: reached.map_or(0, |x| x.1),
            median_wall_s_to_threshold: reached.map(|x| x.2),
            median_train_wall_s: median(&mut train_walls),
        });
    }
    cells
}
