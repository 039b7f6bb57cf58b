//! `report.md` and the table `compare` prints: the cells in words and numbers.

use super::analysis::CellSummary;
use super::spec::CompareSpec;
use super::{BOOTSTRAP_REPS, CURVE_POINTS};
use crate::experiment::run::ROLLING_WINDOW;
use std::fmt::Write as _;

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_string(), |x| format!("{x:.digits$}"))
}

/// The report's markdown table of cells.
pub fn cells_table(cells: &[CellSummary], threshold: f64) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| scenario | n | agent | runs | held-out success (IQM) | 95% CI | mean survival (s) | curve reaches {threshold} at (env steps) | runs at {threshold} there | wall s to {threshold} | train wall s |"
    );
    t.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for c in cells {
        let baseline = c.median_train_wall_s.is_none();
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {:.3} | [{:.3}, {:.3}]{} | {:.1} | {} | {} | {} | {} |",
            c.scenario,
            c.pursuers,
            c.agent,
            c.runs,
            c.success,
            c.ci_low,
            c.ci_high,
            if baseline { " †" } else { "" },
            c.mean_survival_s,
            match (baseline, c.steps_to_threshold) {
                (true, _) => "-".to_string(),
                (false, None) => "never".to_string(),
                (false, Some(x)) => x.to_string(),
            },
            if baseline || c.steps_to_threshold.is_none() {
                "-".to_string()
            } else {
                format!("{}/{}", c.runs_at_threshold, c.runs)
            },
            fmt_opt(c.median_wall_s_to_threshold, 1),
            fmt_opt(c.median_train_wall_s, 1),
        );
    }
    t
}

pub(super) fn report_markdown(
    spec: &CompareSpec,
    cells: &[CellSummary],
    figures: &[(String, String)],
    wall_s: f64,
) -> String {
    let mut r = String::new();
    let _ = writeln!(r, "# evasion compare\n");
    let _ = writeln!(r, "Command: `{}`\n", spec.grid_command());
    let _ = writeln!(
        r,
        "evasion {}, written {}; this invocation took {wall_s:.1} s on {} worker thread(s).\n",
        env!("CARGO_PKG_VERSION"),
        crate::experiment::utc_stamp(std::time::SystemTime::now()),
        spec.jobs
    );
    let _ = writeln!(
        r,
        "Every learner run trains for {} env steps, seeds 0..{}. Each final (greedy) policy is \
         evaluated on the same {} held-out episodes (episode seeds `eval_episode_seed({}, i)`, \
         disjoint from every training seed). Baselines are not trained and are evaluated once on \
         the same episodes.\n",
        spec.steps,
        spec.seeds - 1,
        spec.eval_episodes,
        spec.eval_seed_base
    );
    let _ = writeln!(r, "## Results\n");
    r.push_str(&cells_table(cells, spec.threshold));
    let _ = writeln!(
        r,
        "\n- held-out success: interquartile mean (IQM) across seeds of each run's held-out \
         success rate; 95% CI: stratified-bootstrap percentile interval of the IQM with {BOOTSTRAP_REPS} \
         replicates (rliable's method). † baselines: one evaluation, 95% Wilson interval over episodes.\n\
         - mean survival: mean across runs of the mean held-out episode length.\n\
         - curve reaches {t} at: the first of the learning-curve figure's {CURVE_POINTS} points at \
         which its curve (the mean over seeds of the rolling training success over the last \
         {ROLLING_WINDOW} completed episodes) is at or above {t} (never: it is at none); runs at {t} \
         there: the seeds whose own rate is at or above {t} at that point; wall s to {t}: the \
         median over seeds of the training wall seconds at that point.\n\
         - train wall s: median training wall time per run.\n",
        t = spec.threshold
    );
    if !figures.is_empty() {
        let _ = writeln!(r, "## Figures\n");
        for (caption, png) in figures {
            let svg = png.trim_end_matches(".png").to_string() + ".svg";
            let _ = writeln!(
                r,
                "### {caption}\n\n![{caption}]({png})\n\n([SVG]({svg}))\n"
            );
        }
        let _ = writeln!(
            r,
            "Learning curves: mean over seeds of the rolling training success rate (last \
             {ROLLING_WINDOW} completed episodes) at {CURVE_POINTS} aligned env-step points, band: \
             95% Student-t interval over seeds, clipped to [0, 1]. Success vs pursuers: IQM across seeds with \
             stratified-bootstrap 95% CI (scenarios with the same regime and n are the strata).\n"
        );
    }
    let _ = writeln!(
        r,
        "## Files\n\n- `results.csv`: one row per run.\n- `runs/`: the run folders (config, \
         metrics, checkpoints, policy, log, eval.json).\n- `plots/`: the figures as SVG and PNG."
    );
    r
}
