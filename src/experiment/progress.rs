//! How a run shows its progress: an indicatif bar on a terminal, plain periodic lines otherwise
//! (`--quiet`, or stderr redirected to a file or a pipe, where a bar's redraws would be noise).

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A snapshot of a run in progress.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// Env steps done, checkpointed ones included.
    pub env_steps: u64,
    /// The run's budget in env steps.
    pub total_steps: u64,
    /// Finished episodes.
    pub episodes: u64,
    /// Share of the last [`crate::experiment::run::ROLLING_WINDOW`] finished episodes that were
    /// successes (`None` before the first).
    pub rolling_success: Option<f64>,
    /// Env steps done in this process (excludes steps restored from a checkpoint), for steps/s.
    pub session_steps: u64,
    /// Seconds since this process started the run.
    pub session_s: f64,
}

impl Progress {
    /// Steps per second in this session.
    pub fn steps_per_s(&self) -> f64 {
        if self.session_s > 0.0 {
            self.session_steps as f64 / self.session_s
        } else {
            0.0
        }
    }

    /// Seconds left at the current speed, if known.
    pub fn eta_s(&self) -> Option<f64> {
        let rate = self.steps_per_s();
        (rate > 0.0).then(|| self.total_steps.saturating_sub(self.env_steps) as f64 / rate)
    }

    fn summary(&self) -> String {
        let success = self
            .rolling_success
            .map_or_else(|| "-".to_string(), |s| format!("{s:.2}"));
        format!("{} episodes, rolling success {success}", self.episodes)
    }
}

/// Receives a run's progress. Training calls it every few hundred steps and at events.
pub trait RunObserver: Send {
    /// The run starts (or resumes at `progress.env_steps`).
    fn started(&mut self, _progress: &Progress) {}
    /// Periodic update.
    fn progress(&mut self, _progress: &Progress) {}
    /// A line worth showing now (the reward-schedule switch, a checkpoint on interrupt).
    fn message(&mut self, _line: &str) {}
    /// The run reached its budget, or stopped on request.
    fn finished(&mut self, _progress: &Progress) {}
}

/// Shows nothing.
#[derive(Debug, Default, Clone, Copy)]
pub struct Silent;

impl RunObserver for Silent {}

/// Whether stderr can show a live bar: a terminal, and not asked to be quiet.
pub fn use_bar(quiet: bool) -> bool {
    !quiet && std::io::stderr().is_terminal()
}

fn bar_style() -> ProgressStyle {
    ProgressStyle::with_template(
        "{prefix} [{bar:30.cyan/blue}] {human_pos}/{human_len} steps, {rate}, {msg}, ETA {eta}",
    )
    .expect("a valid template")
    .with_key(
        "rate",
        |state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = write!(w, "{:.0} steps/s", state.per_sec());
        },
    )
    .progress_chars("=> ")
}

/// A live indicatif bar for one run.
pub struct Bar {
    bar: ProgressBar,
}

impl Bar {
    /// A bar on stderr labelled `label`.
    pub fn new(label: &str) -> Self {
        let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
        bar.set_style(bar_style());
        bar.set_prefix(label.to_string());
        Bar { bar }
    }
}

impl RunObserver for Bar {
    fn started(&mut self, p: &Progress) {
        self.bar.set_length(p.total_steps);
        // Start the rate estimate from the restored step, so a resumed run's steps/s and ETA count
        // only the steps this process does.
        self.bar.set_position(p.env_steps);
        self.bar.reset_eta();
        self.bar.set_message(p.summary());
    }
    fn progress(&mut self, p: &Progress) {
        self.bar.set_position(p.env_steps);
        self.bar.set_message(p.summary());
    }
    fn message(&mut self, line: &str) {
        self.bar.println(line);
    }
    fn finished(&mut self, p: &Progress) {
        self.bar.set_position(p.env_steps);
        self.bar.set_message(p.summary());
        if p.env_steps < p.total_steps {
            // Stopped early (Ctrl-C): indicatif's `finish` would draw the bar full.
            self.bar.abandon();
        } else {
            self.bar.finish();
        }
    }
}

/// Plain lines on stderr, one every `every` and at the start and end.
pub struct Lines {
    label: String,
    every: Duration,
    last: Option<Instant>,
}

impl Lines {
    /// Lines labelled `label`, at most one per `every` between start and end.
    pub fn new(label: &str, every: Duration) -> Self {
        Lines {
            label: label.to_string(),
            every,
            last: None,
        }
    }

    fn line(&self, p: &Progress) -> String {
        let pct = 100.0 * p.env_steps as f64 / p.total_steps.max(1) as f64;
        let eta = p
            .eta_s()
            .map_or_else(|| "-".to_string(), |s| format!("{s:.0}s"));
        format!(
            "{}: {}/{} steps ({pct:.0}%), {:.0} steps/s, {}, ETA {eta}",
            self.label,
            p.env_steps,
            p.total_steps,
            p.steps_per_s(),
            p.summary()
        )
    }
}

impl RunObserver for Lines {
    fn started(&mut self, p: &Progress) {
        self.last = Some(Instant::now());
        if p.env_steps > 0 {
            eprintln!("{}: resuming at step {}", self.label, p.env_steps);
        } else {
            eprintln!("{}: starting, {} steps", self.label, p.total_steps);
        }
    }
    fn progress(&mut self, p: &Progress) {
        if self.last.is_none_or(|t| t.elapsed() >= self.every) {
            self.last = Some(Instant::now());
            eprintln!("{}", self.line(p));
        }
    }
    fn message(&mut self, line: &str) {
        eprintln!("{}: {line}", self.label);
    }
    fn finished(&mut self, p: &Progress) {
        eprintln!("{}", self.line(p));
    }
}

/// The observer for a single `evasion train`: a bar on a terminal, lines otherwise.
pub fn for_single_run(label: &str, quiet: bool) -> Box<dyn RunObserver> {
    if use_bar(quiet) {
        Box::new(Bar::new(label))
    } else {
        Box::new(Lines::new(label, Duration::from_secs(5)))
    }
}

/// A bar over `total` rounds of a long command whose steps the library reports only per round
/// (`evasion distill`'s DAgger iterations): on a terminal it shows the rounds done, the time so
/// far (ticking between rounds) and an ETA; elsewhere it is hidden, and [`ProgressBar::println`]
/// on a hidden bar prints nothing, so callers print their lines with [`round_line`].
pub fn rounds_bar(label: &str, total: u64) -> ProgressBar {
    count_bar(label, total, "iterations")
}

/// [`rounds_bar`] counting `total` of `unit` (`evasion draw`'s episodes).
pub fn count_bar(label: &str, total: u64, unit: &str) -> ProgressBar {
    if !use_bar(false) {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{spinner}} {{prefix}} [{{bar:30.cyan/blue}}] {{pos}}/{{len}} {unit}, {{elapsed}} so far, ETA {{eta}}"
        ))
        .expect("a valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    bar.enable_steady_tick(Duration::from_millis(200));
    bar
}

/// A line above `bar` on a terminal, on stderr otherwise.
pub fn round_line(bar: &ProgressBar, line: &str) {
    if bar.is_hidden() {
        eprintln!("{line}");
    } else {
        bar.println(line);
    }
}

/// Progress of a whole comparison: one overall bar (or periodic line) over the env steps of all
/// runs still to do, and one line per finished run. Cloned into each run's observer.
#[derive(Clone)]
pub struct GridProgress {
    inner: Arc<GridInner>,
}

struct GridInner {
    multi: Option<MultiProgress>,
    overall: ProgressBar,
    state: Mutex<GridState>,
}

struct GridState {
    done_runs: usize,
    total_runs: usize,
    last_line: Instant,
    started: Instant,
}

impl GridProgress {
    /// `total_steps` env steps over `total_runs` runs; a bar if `bar`, else lines.
    pub fn new(total_runs: usize, total_steps: u64, bar: bool) -> Self {
        let (multi, overall) = if bar {
            let multi = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
            let overall = multi.add(ProgressBar::new(total_steps));
            overall.set_style(bar_style());
            overall.set_prefix("compare");
            (Some(multi), overall)
        } else {
            (None, ProgressBar::hidden())
        };
        overall.set_length(total_steps);
        overall.set_message(format!("0/{total_runs} runs done"));
        GridProgress {
            inner: Arc::new(GridInner {
                multi,
                overall,
                state: Mutex::new(GridState {
                    done_runs: 0,
                    total_runs,
                    last_line: Instant::now(),
                    started: Instant::now(),
                }),
            }),
        }
    }

    /// A line above the bar (or on stderr).
    pub fn println(&self, line: &str) {
        match &self.inner.multi {
            Some(m) => {
                let _ = m.println(line);
            }
            None => eprintln!("{line}"),
        }
    }

    /// Marks one run (training and evaluation) as done.
    pub fn run_done(&self, line: &str) {
        let mut s = self.inner.state.lock().expect("progress lock");
        s.done_runs += 1;
        self.inner
            .overall
            .set_message(format!("{}/{} runs done", s.done_runs, s.total_runs));
        drop(s);
        self.println(line);
    }

    /// An observer for the run labelled `label`.
    pub fn observer(&self, label: &str) -> GridRunObserver {
        GridRunObserver {
            grid: self.clone(),
            label: label.to_string(),
            reported: 0,
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        self.inner.overall.finish_and_clear();
    }

    fn advance(&self, steps: u64) {
        let o = &self.inner.overall;
        o.inc(steps);
        if self.inner.multi.is_none() {
            let mut s = self.inner.state.lock().expect("progress lock");
            if s.last_line.elapsed() >= Duration::from_secs(10) {
                s.last_line = Instant::now();
                let elapsed = s.started.elapsed().as_secs_f64();
                let (pos, len) = (o.position(), o.length().unwrap_or(0));
                let rate = pos as f64 / elapsed.max(1e-9);
                let eta = (rate > 0.0).then(|| len.saturating_sub(pos) as f64 / rate);
                eprintln!(
                    "compare: {pos}/{len} env steps, {rate:.0} steps/s, {}/{} runs done, ETA {}",
                    s.done_runs,
                    s.total_runs,
                    eta.map_or_else(|| "-".into(), |e| format!("{e:.0}s"))
                );
            }
        }
    }
}

/// One run's view of a [`GridProgress`].
pub struct GridRunObserver {
    grid: GridProgress,
    label: String,
    /// Env steps of this run already added to the overall count.
    reported: u64,
}

impl RunObserver for GridRunObserver {
    fn started(&mut self, p: &Progress) {
        // Steps restored from a checkpoint count as done at once.
        self.reported = p.env_steps;
        self.grid.advance(p.env_steps);
    }
    fn progress(&mut self, p: &Progress) {
        let delta = p.env_steps.saturating_sub(self.reported);
        self.reported = p.env_steps;
        self.grid.advance(delta);
    }
    fn message(&mut self, line: &str) {
        self.grid.println(&format!("{}: {line}", self.label));
    }
    fn finished(&mut self, p: &Progress) {
        self.progress(p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(env_steps: u64) -> Progress {
        Progress {
            env_steps,
            total_steps: 2_000_000,
            episodes: 3,
            rolling_success: None,
            session_steps: env_steps,
            session_s: 1.0,
        }
    }

    #[test]
    fn a_run_stopped_early_leaves_its_bar_where_it_stopped() {
        let mut bar = Bar {
            bar: ProgressBar::hidden(),
        };
        bar.started(&at(0));
        bar.progress(&at(640_320));
        bar.finished(&at(640_320));
        assert_eq!(bar.bar.position(), 640_320);
        assert!(bar.bar.is_finished());
        let mut done = Bar {
            bar: ProgressBar::hidden(),
        };
        done.started(&at(0));
        done.finished(&at(2_000_000));
        assert_eq!(done.bar.position(), 2_000_000);
    }
}
