//! `evasion calibrate`: every baseline evader on every shipped scenario, to check that each
//! calibrated scenario leaves room for learning (SPEC §2).

use crate::evaders::BASELINES;
use crate::experiment::eval::{evaluate_baseline, EvalSettings};
use crate::scenario::Scenario;
use crate::stats::{wilson_interval, Z_95};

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
    evader: &str,
    episodes: u64,
    seed_base: u64,
) -> CalibrationRow {
    let settings = EvalSettings {
        episodes,
        seed_base,
        record: None,
    };
    let summary = evaluate_baseline(evader, scenario, &settings)
        .expect("a baseline name and at least one episode");
    let (lo, hi) = wilson_interval(summary.captured, episodes, Z_95);
    CalibrationRow {
        scenario: scenario.name.clone(),
        evader: evader.to_string(),
        episodes,
        captured: summary.captured,
        escaped: summary.escaped,
        capture_low: lo,
        capture_high: hi,
        mean_survival_s: summary.mean_survival_s,
    }
}

/// Every baseline on every scenario.
pub fn calibrate(scenarios: &[Scenario], episodes: u64, seed_base: u64) -> Vec<CalibrationRow> {
    let mut rows = Vec::new();
    for s in scenarios {
        for e in BASELINES {
            rows.push(calibrate_one(s, e, episodes, seed_base));
        }
    }
    rows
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

/// The calibration rule for one scenario (SPEC §2): random caught in at least 90% of episodes, and
/// `flee` neither always succeeds nor always fails. `None` when the rows lack either evader.
pub fn meets_rule(rows: &[CalibrationRow], scenario: &str) -> Option<bool> {
    let find = |e: &str| {
        rows.iter()
            .find(|r| r.scenario == scenario && r.evader == e)
    };
    let (random, flee) = (find("random")?, find("flee")?);
    Some(random.capture_rate() >= 0.9 && flee.escaped > 0 && flee.escaped < flee.episodes)
}
