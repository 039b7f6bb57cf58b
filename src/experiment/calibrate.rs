//! `evasion calibrate`: every baseline evader on every shipped scenario, to check that each
//! calibrated scenario leaves room for learning (the calibration rule of `docs/game.md`'s scenario
//! table).

use crate::agents::BaselineKind;
use crate::analysis::stats::{wilson_interval, Z_95};
use crate::experiment::eval::{evaluate_baseline, EvalSettings};
use crate::experiment::ExperimentError;
use crate::scenario::{builtin_names, Scenario};

/// One evader on one scenario over many episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationRow {
    pub scenario: String,
    pub evader: String,
    pub episodes: u64,
    pub captured: u64,
    pub escaped: u64,
    pub capture_low: f64,
    pub capture_high: f64,
    pub mean_survival_s: f64,
}

impl CalibrationRow {
    pub fn capture_rate(&self) -> f64 {
        self.captured as f64 / self.episodes as f64
    }
    pub fn success_rate(&self) -> f64 {
        self.escaped as f64 / self.episodes as f64
    }
}

/// Plays `episodes` held-out episodes of `evader` on `scenario`, with the same evaluation as
/// `evasion eval --policy <evader>` (parallel, independent of the thread count).
pub fn calibrate_one(
    scenario: &Scenario,
    evader: BaselineKind,
    episodes: u64,
    seed_base: u64,
) -> Result<CalibrationRow, ExperimentError> {
    calibrate_with(scenario, evader, &EvalSettings::new(episodes, seed_base))
}

/// [`calibrate_one`] with these evaluation settings (a progress bar, say).
fn calibrate_with(
    scenario: &Scenario,
    evader: BaselineKind,
    settings: &EvalSettings,
) -> Result<CalibrationRow, ExperimentError> {
    let episodes = settings.episodes;
    let summary = evaluate_baseline(evader, scenario, settings)?;
    let (lo, hi) = wilson_interval(summary.captured, episodes, Z_95);
    Ok(CalibrationRow {
        scenario: scenario.name.clone(),
        evader: evader.as_str().to_string(),
        episodes,
        captured: summary.captured,
        escaped: summary.escaped,
        capture_low: lo,
        capture_high: hi,
        mean_survival_s: summary.mean_survival_s,
    })
}

/// Each of `evaders` on every scenario; `progress` shows each evaluation's bar on a terminal.
pub fn calibrate(
    scenarios: &[Scenario],
    evaders: &[BaselineKind],
    episodes: u64,
    seed_base: u64,
    progress: bool,
) -> Result<Vec<CalibrationRow>, ExperimentError> {
    let settings = EvalSettings {
        progress,
        ..EvalSettings::new(episodes, seed_base)
    };
    let mut rows = Vec::new();
    for s in scenarios {
        for &e in evaders {
            rows.push(calibrate_with(s, e, &settings)?);
        }
    }
    Ok(rows)
}

/// `evasion calibrate`: the named baselines (all if none) on the named scenarios (all built-in
/// ones if none), with an optional pursuer count; returns the report it prints (the table, then
/// the verdict of each scenario whose rule's evaders were played).
pub fn report(
    scenarios: &[String],
    evaders: &[BaselineKind],
    pursuers: Option<usize>,
    episodes: u64,
    progress: bool,
) -> Result<String, ExperimentError> {
    let names: Vec<String> = if scenarios.is_empty() {
        builtin_names().into_iter().map(String::from).collect()
    } else {
        scenarios.to_vec()
    };
    let list = names
        .iter()
        .map(|n| Scenario::load_with_pursuers(n, pursuers))
        .collect::<Result<Vec<_>, _>>()?;
    let evaders = if evaders.is_empty() {
        &BaselineKind::ALL[..]
    } else {
        evaders
    };
    let rows = calibrate(&list, evaders, episodes, 0, progress)?;
    let mut out = markdown(&rows);
    out.push('\n');
    for s in &list {
        if let Some(ok) = meets_rule(&rows, &s.name) {
            out.push_str(&format!(
                "{}: calibration rule {}\n",
                s.name,
                if ok { "met" } else { "NOT met" }
            ));
        }
    }
    Ok(out)
}

/// The table as markdown, with a verdict per calibrated scenario.
pub fn markdown(rows: &[CalibrationRow]) -> String {
    let mut out = String::from(
        "| scenario | evader | episodes | capture rate [95% CI] | success rate | mean survival (s) |\n|---|---|---:|---|---:|---:|\n",
    );
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {} | {:.3} [{:.3}, {:.3}] | {:.3} | {:.1} |\n",
            r.scenario,
            r.evader,
            r.episodes,
            r.capture_rate(),
            r.capture_low,
            r.capture_high,
            r.success_rate(),
            r.mean_survival_s
        ));
    }
    out
}

/// The calibration rule for one scenario: random caught in at least 90% of episodes, and
/// `flee` neither always succeeds nor always fails. `None` when the rows lack either evader.
pub fn meets_rule(rows: &[CalibrationRow], scenario: &str) -> Option<bool> {
    let find = |e: &str| {
        rows.iter()
            .find(|r| r.scenario == scenario && r.evader == e)
    };
    let (random, flee) = (find("random")?, find("flee")?);
    Some(random.capture_rate() >= 0.9 && flee.escaped > 0 && flee.escaped < flee.episodes)
}
