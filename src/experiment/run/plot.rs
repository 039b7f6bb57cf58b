//! One run's own learning curves (`evasion plot DIR`): its validation checks with their 95% Wilson
//! intervals and its training episodes' rolling success, against env steps and against training
//! wall time, each as SVG and PNG (`analysis::report`).

use super::{read_metrics, RunConfig, METRICS_FILE};
use crate::analysis::report::{learning_curves_against, CurveSeries, XAxis};
use crate::analysis::stats::{wilson_interval, Z_95};
use crate::experiment::selection::{read_validation, VALIDATION_FILE};
use crate::experiment::ExperimentError;
use crate::learn::train::{EpisodeEnd, EpisodeRecord};
use std::path::{Path, PathBuf};

/// Training episodes in the rolling success rate: enough that one episode moves it by 0.01.
pub const PLOT_WINDOW: usize = 100;

/// Writes `STEM-steps.{svg,png}` (against env steps) and `STEM-wall.{svg,png}` (against training
/// seconds) for the run in `dir`; returns the four paths. A run without episodes yet is refused.
pub fn plot_run(dir: &Path, stem: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    let config = RunConfig::load(dir)?;
    let records = read_metrics(&dir.join(METRICS_FILE))?;
    // An episode cut by the budget (or a stop) was not played out: it is neither success nor
    // failure.
    let played: Vec<&EpisodeRecord> = records.iter().filter(|r| r.outcome.is_complete()).collect();
    if played.is_empty() {
        return Err(ExperimentError::BadRunFile {
            path: dir.join(METRICS_FILE).display().to_string(),
            message: "no finished episode to plot yet".into(),
        });
    }
    let validation = if dir.join(VALIDATION_FILE).is_file() {
        read_validation(dir)?
    } else {
        Vec::new()
    };
    let episodes = config.learner().selection.episodes;
    // The training seconds at an env step: those of the first episode that ended at or after it.
    let wall_at = |steps: u64| {
        let i = records.partition_point(|r| r.env_steps < steps);
        records.get(i).or(records.last()).map_or(0.0, |r| r.wall_s)
    };
    let rolling = |x: &dyn Fn(&EpisodeRecord) -> f64| -> CurveSeries {
        let mut wins = 0usize;
        let (mut xs, mut mean) = (Vec::new(), Vec::new());
        for (i, r) in played.iter().enumerate() {
            wins += usize::from(r.outcome == EpisodeEnd::Escaped);
            if i >= PLOT_WINDOW {
                wins -= usize::from(played[i - PLOT_WINDOW].outcome == EpisodeEnd::Escaped);
            }
            xs.push(x(r));
            mean.push(wins as f64 / (i + 1).min(PLOT_WINDOW) as f64);
        }
        let n = xs.len();
        CurveSeries {
            label: format!("training episodes (last {PLOT_WINDOW})"),
            x: xs,
            mean,
            low: vec![f64::NAN; n],
            high: vec![f64::NAN; n],
        }
    };
    let checks = |x: &dyn Fn(u64) -> f64| -> Option<CurveSeries> {
        (!validation.is_empty()).then(|| {
            let bounds: Vec<(f64, f64)> = validation
                .iter()
                .map(|v| {
                    let escaped = (v.success_rate * episodes as f64).round() as u64;
                    wilson_interval(escaped, episodes, Z_95)
                })
                .collect();
            CurveSeries {
                label: format!("validation ({episodes} episodes, 95% interval)"),
                x: validation.iter().map(|v| x(v.env_steps)).collect(),
                mean: validation.iter().map(|v| v.success_rate).collect(),
                low: bounds.iter().map(|b| b.0).collect(),
                high: bounds.iter().map(|b| b.1).collect(),
            }
        })
    };
    let title = format!(
        "{} on {}, seed {}",
        config.label(),
        config.scenario().name,
        config.run().seed
    );
    let mut written = Vec::new();
    let figures: [(&str, XAxis, CurveSeries, Option<CurveSeries>); 2] = [
        (
            "steps",
            XAxis::EnvSteps,
            rolling(&|r| r.env_steps as f64),
            checks(&|s| s as f64),
        ),
        (
            "wall",
            XAxis::WallSeconds,
            rolling(&|r| r.wall_s),
            checks(&|s| wall_at(s)),
        ),
    ];
    for (suffix, axis, train, valid) in figures {
        let path = PathBuf::from(format!("{}-{suffix}", stem.display()));
        let series: Vec<CurveSeries> = valid.into_iter().chain([train]).collect();
        learning_curves_against(&path, &title, axis, &series)?;
        written.extend(["svg", "png"].map(|e| PathBuf::from(format!("{}.{e}", path.display()))));
    }
    Ok(written)
}
