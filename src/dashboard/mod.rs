//! The terminal dashboard (`evasion`, `evasion watch`): the learners training live, side by side,
//! or a saved policy replayed greedily.
//!
//! Pieces: [`app::App`] owns the state and the key handlers change it; `ui.rs` draws it
//! (`impl Widget for &App`); [`arena`] is the canvas of the game; [`worker`] holds the background
//! threads and their channels; [`run_app`] is the fixed-rate tick loop, generic over the ratatui
//! backend so tests drive it headless with `TestBackend`.
//!
//! Pause semantics: `p`/space freezes the drawing *and* pauses the training threads. A paused
//! dashboard is for inspection: the numbers, the curves and the arena stay consistent with each
//! other, and `s` while paused saves exactly the learners being looked at. Resuming restarts the
//! steps/s measurement, so paused time never shows as slow training.
//!
//! The terminal is restored on quit (`q`, Esc, Ctrl-C — in raw mode Ctrl-C is a key, not a
//! signal), on SIGTERM and SIGHUP (they quit like `q`, then the exit code is 1), on error, and on
//! panic, in the UI thread or a worker (the hook `ratatui::init` installs is process-wide). Without a terminal on
//! stdout the dashboard refuses to start with [`NotATerminal`]; the binary exits with code 2.

pub mod app;
mod arena;
mod history;
mod ui;
pub mod worker;

#[cfg(test)]
mod tests;

use crate::agents::{Agent, Learner};
use crate::scenario::Scenario;
use app::{App, ScenarioInfo};
use crossterm::event::{Event, KeyCode, KeyEvent, KeyModifiers};
use ratatui::backend::Backend;
use ratatui::Terminal;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use worker::{spawn_replay, spawn_trainer, TrainerSpec, WorkerSettings};

/// Ticks per second of the run loop: how often channels are drained and the screen redrawn.
pub const TICKS_PER_SECOND: u32 = 30;

/// Refusal to start without a terminal; the binary maps it to exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("the dashboard needs an interactive terminal (stdout is not a TTY); for headless training run `evasion train`")]
pub struct NotATerminal;

/// The exit code for [`NotATerminal`]: 2, the conventional "wrong usage" code, distinct from 1
/// (an error during a run).
pub const NOT_A_TERMINAL_EXIT_CODE: i32 = 2;

/// Fails with [`NotATerminal`] unless stdout is a terminal.
pub fn ensure_terminal() -> Result<(), NotATerminal> {
    if std::io::stdout().is_terminal() {
        Ok(())
    } else {
        Err(NotATerminal)
    }
}

/// Where the loop gets its input events from: the terminal, or a script in tests.
pub trait EventSource {
    /// The next event, waiting at most `timeout`; `None` when none came.
    fn next_event(&mut self, timeout: Duration) -> std::io::Result<Option<Event>>;
}

/// Events from the real terminal, through crossterm; a termination signal (SIGTERM, SIGHUP, or a
/// SIGINT sent from outside) arrives as the quit key, so the dashboard quits the way `q` does and
/// the terminal is restored.
pub struct TerminalEvents {
    /// Set by the signal handler.
    pub signalled: &'static AtomicBool,
}

impl TerminalEvents {
    fn quit_key() -> Event {
        Event::Key(KeyEvent::new(KeyCode::Char('q'), KeyModifiers::NONE))
    }
}

impl EventSource for TerminalEvents {
    fn next_event(&mut self, timeout: Duration) -> std::io::Result<Option<Event>> {
        if self.signalled.load(Ordering::SeqCst) {
            return Ok(Some(TerminalEvents::quit_key()));
        }
        match crossterm::event::poll(timeout) {
            Ok(true) => crossterm::event::read().map(Some),
            Ok(false) => Ok(None),
            // A signal can interrupt the wait.
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Ok(None),
            Err(e) => Err(e),
        }
    }
}

/// Set by SIGINT, SIGTERM or SIGHUP while the dashboard runs.
static SIGNALLED: AtomicBool = AtomicBool::new(false);

/// The message a dashboard stopped by a signal ends with (exit code 1, like `train`).
pub const SIGNAL_MESSAGE: &str =
    "the dashboard was stopped by a signal (SIGTERM, SIGHUP or SIGINT); the terminal is restored";

/// The fixed-rate loop: each tick drains the channels, advances the drawing and redraws; input
/// is handled between ticks as it arrives. Returns when the app wants to quit.
pub fn run_app<B: Backend>(
    terminal: &mut Terminal<B>,
    app: &mut App,
    events: &mut impl EventSource,
    tick: Duration,
) -> std::io::Result<()> {
    let mut deadline = Instant::now();
    loop {
        app.on_tick();
        // A tick can decide to quit (a thread died; its panic hook has already restored the
        // terminal), and then nothing more may be drawn.
        if app.should_quit() {
            return Ok(());
        }
        terminal.draw(|frame| frame.render_widget(&*app, frame.area()))?;
        deadline += tick;
        let now = Instant::now();
        if deadline < now {
            // After a stall (a suspended terminal, a slow draw) do not race to catch up.
            deadline = now;
        }
        loop {
            let timeout = deadline.saturating_duration_since(Instant::now());
            match events.next_event(timeout)? {
                Some(event) => {
                    app.on_event(event);
                    if app.should_quit() {
                        return Ok(());
                    }
                }
                None => break,
            }
        }
    }
}

/// From now on only the calling (UI) thread's panics go to the panic hook. A worker that panics
/// before the terminal is taken, as a fast one can, would otherwise print its message under the
/// screen about to be drawn; its message comes back through the join instead (`App::shutdown`).
/// Called before any worker is spawned.
fn leave_worker_panics_to_the_ui() {
    let ui = std::thread::current().id();
    let report = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if std::thread::current().id() == ui {
            report(info);
        }
    }));
}

/// Owns the real terminal for the duration of `body` and restores it afterwards, whatever
/// happened.
fn with_terminal<T>(body: impl FnOnce(&mut ratatui::DefaultTerminal) -> T) -> T {
    // `ratatui::init` would install a hook that restores the terminal from whichever thread
    // panics, and until a filter were set over it a worker's panic (the fault hook's fires within
    // milliseconds of the start) would restore the screen under the UI thread, which then draws
    // on the main screen. So the hook that restores and reports is installed first and only ever
    // acts for the UI thread; a worker's panic is seen by the UI thread as the thread's end, which
    // quits and restores, and its message comes back through the join (`App::shutdown`).
    let ui = std::thread::current().id();
    let report = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if std::thread::current().id() == ui {
            ratatui::restore();
            report(info);
        }
    }));
    let mut terminal = open_terminal().expect("failed to initialize terminal");
    let result = body(&mut terminal);
    ratatui::restore();
    result
}

/// Raw mode, the alternate screen and a terminal on stdout: `ratatui::try_init` without its
/// panic hook.
fn open_terminal() -> std::io::Result<ratatui::DefaultTerminal> {
    crossterm::terminal::enable_raw_mode()?;
    crossterm::execute!(std::io::stdout(), crossterm::terminal::EnterAlternateScreen)?;
    Terminal::new(ratatui::backend::CrosstermBackend::new(std::io::stdout()))
}

/// Settings of a live training dashboard.
pub struct TrainingOptions {
    pub scenario: Scenario,
    /// Run seed of every learner: both see the same training episodes, in the same order.
    pub seed: u64,
    /// Where `s` writes the policies.
    pub save_dir: PathBuf,
    /// The command line, recorded in saved policies.
    pub command: String,
    pub worker: WorkerSettings,
    /// Draw at wall-clock speed (`--realtime`).
    pub realtime: bool,
}

/// Trains `learners` (name, learner) live and shows them until the user quits.
pub fn run_training(
    options: TrainingOptions,
    learners: Vec<(String, Box<dyn Learner>)>,
) -> anyhow::Result<()> {
    ensure_terminal()?;
    leave_worker_panics_to_the_ui();
    let names: Vec<&str> = learners.iter().map(|(n, _)| n.as_str()).collect();
    let mut app = App::training(ScenarioInfo::from(&options.scenario), &names)
        .with_save_dir(&options.save_dir)
        .with_scenario(&options.scenario)
        .with_realtime(options.realtime);
    let mut handles = Vec::new();
    for (name, learner) in learners {
        handles.push(spawn_trainer(TrainerSpec {
            name,
            scenario: options.scenario.clone(),
            learner,
            seed: options.seed,
            command: options.command.clone(),
            settings: options.worker,
        })?);
    }
    app.attach_trainers(handles);
    finish(&mut app)
}

/// Replays `agent` (labelled `label`) greedily on held-out seeds from `seed_base` until the user
/// quits; `realtime` draws one simulated second per second.
pub fn run_replay(
    scenario: &Scenario,
    label: &str,
    agent: Box<dyn Agent>,
    seed_base: u64,
    realtime: bool,
    save_dir: &Path,
) -> anyhow::Result<()> {
    ensure_terminal()?;
    leave_worker_panics_to_the_ui();
    let mut app = App::replay(ScenarioInfo::from(scenario), label)
        .with_save_dir(save_dir)
        .with_scenario(scenario)
        .with_realtime(realtime);
    app.attach_replay(spawn_replay(label.to_string(), scenario, agent, seed_base)?);
    finish(&mut app)
}

fn finish(app: &mut App) -> anyhow::Result<()> {
    let tick = Duration::from_secs(1) / TICKS_PER_SECOND;
    app.tick_rate = f64::from(TICKS_PER_SECOND);
    // In raw mode Ctrl-C is a key; these signals come from outside (a closed terminal, `kill`).
    ctrlc::set_handler(|| SIGNALLED.store(true, Ordering::SeqCst))
        .map_err(|e| anyhow::anyhow!("cannot install the SIGTERM / SIGHUP handler: {e}"))?;
    let mut events = TerminalEvents {
        signalled: &SIGNALLED,
    };
    let result = with_terminal(|terminal| run_app(terminal, app, &mut events, tick));
    // Threads stop after the terminal is back, so a slow join never holds the screen.
    let failure = app.shutdown();
    result?;
    match failure {
        Some(f) => anyhow::bail!(f),
        None if SIGNALLED.load(Ordering::SeqCst) => anyhow::bail!(SIGNAL_MESSAGE),
        None => Ok(()),
    }
}

/// What `evasion watch` (or `evasion` alone) was asked for.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct WatchRequest {
    /// Scenario name or path; default `slow-3`, or for a replayed policy file the scenario it was
    /// trained on.
    pub scenario: Option<String>,
    /// Pursuer-count override.
    pub pursuers: Option<usize>,
    /// Run seed of every learner; with `policy`, the base of the held-out episode seeds.
    pub seed: u64,
    /// A policy file or a baseline's name to replay instead of training.
    pub policy: Option<String>,
    /// Replay a policy on a scenario other than the one it learned.
    pub any_scenario: bool,
    /// Where `s` and `m` save (default [`app::DEFAULT_SAVE_DIR`]).
    pub save_dir: Option<PathBuf>,
    /// Draw at wall-clock speed: one simulated second per second.
    pub realtime: bool,
}

/// `evasion watch`: the live training dashboard, or a replay of a policy file or baseline.
///
/// Inputs (scenario, policy file) are checked first, so a bad one is reported as such even
/// without a terminal; the dashboard itself then refuses to start without one.
pub fn watch(request: &WatchRequest) -> anyhow::Result<()> {
    use crate::learn::presets::LearnerKind;
    use crate::learn::presets::{DiscretizerKind, LearnerConfig};
    use crate::learn::registry::build_learner;
    use crate::scenario::DEFAULT_SCENARIO;
    use anyhow::Context;

    let load = |name: &str| Scenario::load_with_pursuers(name, request.pursuers);
    let save_dir = request
        .save_dir
        .clone()
        .unwrap_or_else(|| PathBuf::from(app::DEFAULT_SAVE_DIR));
    let Some(policy) = &request.policy else {
        let name = request.scenario.as_deref().unwrap_or(DEFAULT_SCENARIO);
        let scenario = load(name)?;
        // The tuned learners (snapshot selection aside, which belongs to run folders), the Q-table
        // on the hand-made feature grid: no fitting pass before training can start.
        let config = LearnerConfig::preset(crate::learn::presets::Preset::Tuned, scenario.regime)
            .with_discretizer(DiscretizerKind::Grid);
        let learners = [LearnerKind::Qtable, LearnerKind::Dqn, LearnerKind::Pqn]
            .into_iter()
            .map(|kind| {
                let learner = build_learner(kind, &config, &scenario, request.seed)
                    .with_context(|| format!("cannot build the {} learner", kind.as_str()))?;
                Ok((kind.as_str().to_string(), learner))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let command = format!(
            "evasion watch --scenario {name} --seed {}{}",
            request.seed,
            request
                .pursuers
                .map_or(String::new(), |n| format!(" --pursuers {n}"))
        );
        let options = TrainingOptions {
            scenario,
            seed: request.seed,
            save_dir: save_dir.clone(),
            command,
            worker: WorkerSettings::default(),
            realtime: request.realtime,
        };
        return run_training(options, learners);
    };
    let (player, scenario) =
        crate::experiment::player::resolve(&crate::experiment::player::PlayRequest {
            player: policy.clone(),
            scenario: request.scenario.clone(),
            pursuers: request.pursuers,
            any_scenario: request.any_scenario,
        })?;
    let agent = player.agent(&scenario)?;
    let label = player.label();
    run_replay(
        &scenario,
        &label,
        agent,
        request.seed,
        request.realtime,
        &save_dir,
    )
}
