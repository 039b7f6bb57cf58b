//! `plots/`: the learning curves and success-vs-pursuers figures of a comparison.

use super::super::run::ROLLING_WINDOW;
use super::super::ExperimentError;
use super::analysis::{curve_points, success_at};
use super::execute::RunResult;
use super::spec::CompareSpec;
use super::BOOTSTRAP_REPS;
use crate::analysis::report::{learning_curves, success_vs_pursuers, CurveSeries, PointSeries};
use crate::analysis::stats::{iqm, mean_ci95, stratified_bootstrap_ci, wilson_interval, Z_95};
use crate::scenario::Scenario;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeSet;

/// File-name-safe form of a scenario name (`slow-3@n5` -> `slow-3_n5`).
fn file_stem(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Writes the figures; returns (caption, relative path of the PNG) per figure.
pub(super) fn write_plots(
    spec: &CompareSpec,
    results: &[RunResult],
) -> Result<Vec<(String, String)>, ExperimentError> {
    let dir = spec.out.join("plots");
    let mut figures = Vec::new();
    let mut scenarios: Vec<&Scenario> = Vec::new();
    for r in results {
        if !scenarios.iter().any(|s| s.name == r.task.scenario.name) {
            scenarios.push(&r.task.scenario);
        }
    }
    let mut agents: Vec<&str> = Vec::new();
    for r in results {
        if !agents.contains(&r.task.agent.as_str()) {
            agents.push(&r.task.agent);
        }
    }
    let edges = curve_points(spec.steps);

    // Learning curves: per scenario, one series per learner, mean and 95% t-interval over seeds
    // of the rolling training success rate at each aligned env-step bin edge.
    for s in &scenarios {
        let mut series = Vec::new();
        for agent in &agents {
            let runs: Vec<&RunResult> = results
                .iter()
                .filter(|r| {
                    r.task.config.is_some()
                        && r.task.scenario.name == s.name
                        && r.task.agent == *agent
                })
                .collect();
            if runs.is_empty() {
                continue;
            }
            let mut c = CurveSeries {
                label: format!("{agent} ({} seeds)", runs.len()),
                x: vec![],
                mean: vec![],
                low: vec![],
                high: vec![],
            };
            for &x in &edges {
                let values: Option<Vec<f64>> =
                    runs.iter().map(|r| success_at(&r.metrics, x)).collect();
                if let Some(values) = values {
                    let (m, lo, hi) = mean_ci95(&values);
                    c.x.push(x as f64);
                    c.mean.push(m);
                    // A rate lies in [0, 1]; the t-interval can reach past it with few seeds.
                    // (`clamp` keeps the NaN bounds of a single seed: no band there.)
                    c.low.push(lo.clamp(0.0, 1.0));
                    c.high.push(hi.clamp(0.0, 1.0));
                }
            }
            if !c.x.is_empty() {
                series.push(c);
            }
        }
        if series.is_empty() {
            continue;
        }
        let stem = dir.join(format!("learning_{}", file_stem(&s.name)));
        learning_curves(
            &stem,
            &format!(
                "{}: rolling success ({ROLLING_WINDOW} episodes), mean and 95% CI over seeds",
                s.name
            ),
            &series,
        )?;
        figures.push((
            format!("Learning curves, {}", s.name),
            format!("plots/learning_{}.png", file_stem(&s.name)),
        ));
    }

    // Success vs number of pursuers, per regime with at least two pursuer counts.
    let regimes: BTreeSet<&str> = scenarios.iter().map(|s| s.regime.as_str()).collect();
    for regime in regimes {
        let counts: BTreeSet<usize> = scenarios
            .iter()
            .filter(|s| s.regime.as_str() == regime)
            .map(|s| s.pursuers)
            .collect();
        if counts.len() < 2 {
            continue;
        }
        let mut series = Vec::new();
        for agent in &agents {
            let mut p = PointSeries {
                label: agent.to_string(),
                n: vec![],
                value: vec![],
                low: vec![],
                high: vec![],
            };
            for &n in &counts {
                let runs: Vec<&RunResult> = results
                    .iter()
                    .filter(|r| {
                        r.task.agent == *agent
                            && r.task.scenario.pursuers == n
                            && r.task.scenario.regime.as_str() == regime
                    })
                    .collect();
                if runs.is_empty() {
                    continue;
                }
                let (v, lo, hi) = if runs[0].task.config.is_some() {
                    // Scenarios sharing (regime, n) are the strata of the bootstrap.
                    let mut strata: Vec<Vec<f64>> = Vec::new();
                    let mut names: Vec<&str> = Vec::new();
                    for r in &runs {
                        match names.iter().position(|n| *n == r.task.scenario.name) {
                            Some(i) => strata[i].push(r.eval.success_rate),
                            None => {
                                names.push(&r.task.scenario.name);
                                strata.push(vec![r.eval.success_rate]);
                            }
                        }
                    }
                    let mut rng = ChaCha8Rng::seed_from_u64(0);
                    stratified_bootstrap_ci(&strata, iqm, BOOTSTRAP_REPS, 0.95, &mut rng)
                } else {
                    let escaped: u64 = runs.iter().map(|r| r.eval.escaped).sum();
                    let total: u64 = runs.iter().map(|r| r.eval.episodes).sum();
                    let (lo, hi) = wilson_interval(escaped, total, Z_95);
                    (escaped as f64 / total as f64, lo, hi)
                };
                p.n.push(n as u32);
                p.value.push(v);
                p.low.push(lo);
                p.high.push(hi);
            }
            if !p.n.is_empty() {
                series.push(p);
            }
        }
        if series.is_empty() {
            continue;
        }
        let stem = dir.join(format!("success_vs_pursuers_{regime}"));
        success_vs_pursuers(
            &stem,
            // Short enough to fit the figure's width at the caption's size; the interval methods
            // are in the report's caption of the figure.
            &format!("{regime} regime: held-out success vs pursuers, 95% CI"),
            &series,
        )?;
        figures.push((
            format!(
                "Held-out success vs number of pursuers, {regime} regime (95% CI: bootstrap of the IQM for learners, Wilson for baselines)"
            ),
            format!("plots/success_vs_pursuers_{regime}.png"),
        ));
    }
    Ok(figures)
}
