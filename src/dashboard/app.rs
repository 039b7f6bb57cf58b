//! The dashboard's state and what the keys do to it. Nothing here draws (that is `ui.rs`), and
//! nothing here blocks: a tick drains the channels with `try_recv` and advances the playback.

use super::history::Series;
use super::worker::{Control, RecordedEpisode, ReplayHandle, SaveResult, Snapshot, TrainerHandle};
use crate::agents::LearnerStats;
use crate::analysis::stats::RollingRate;
use crate::learn::train::schedule::PhaseSwitch;
use crate::learn::train::EpisodeRecord;
use crate::scenario::Phase;
use crate::scenario::{Regime, Scenario, StrategyKind};
use crate::sim::Outcome;
use crossterm::event::{Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};

mod saves;
pub use saves::DEFAULT_SAVE_DIR;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::mpsc::TryRecvError;
use std::sync::Arc;

/// Drawing speeds, in simulation steps per tick; `+` and `-` move along this list.
pub const SPEEDS: [f64; 9] = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0];
/// Index of the starting speed: 4 steps per tick, 120 steps per second at 30 fps, so a full
/// 400-step episode plays in a little over three seconds.
const DEFAULT_SPEED: usize = 4;
/// Ticks the final frame of an episode stays on screen before the next one starts.
pub const HOLD_TICKS: u32 = 45;
/// Episodes in the rolling success rate.
pub const SUCCESS_WINDOW: usize = 100;
/// Points per chart curve.
const CHART_POINTS: usize = 400;
/// Most finished replay episodes kept for the outcomes list.
const REPLAY_LIST_LEN: usize = 200;

/// The scenario facts the title bar and the arena need.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioInfo {
    pub name: String,
    pub regime: Regime,
    pub pursuers: usize,
    pub strategy: StrategyKind,
    /// L, metres.
    pub half_width: f64,
    /// c, metres.
    pub capture_radius: f64,
    /// T, seconds.
    pub horizon: f64,
    /// dt, seconds (what `--realtime` paces a step to).
    pub dt: f64,
    /// Robot scenarios: the agents are drawn with a heading tick.
    pub robots: bool,
}

impl From<&Scenario> for ScenarioInfo {
    fn from(s: &Scenario) -> Self {
        ScenarioInfo {
            name: s.name.clone(),
            regime: s.regime,
            pursuers: s.pursuers,
            strategy: s.strategy,
            half_width: s.arena.half_width,
            capture_radius: s.capture.radius,
            horizon: s.time.horizon,
            dt: s.time.dt,
            robots: s.robot.is_some(),
        }
    }
}

/// The latest numbers a training thread reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiveNumbers {
    pub env_steps: u64,
    pub episodes: u64,
    pub steps_per_sec: f64,
    pub stats: LearnerStats,
    pub phase: Phase,
    /// The thread confirmed it is paused.
    pub paused: bool,
}

/// Everything the dashboard knows about one learner.
#[derive(Debug, Clone)]
pub struct LearnerView {
    pub name: String,
    pub live: Option<LiveNumbers>,
    /// Episode return over episodes.
    pub returns: Series,
    /// Rolling success rate over episodes.
    pub success: Series,
    pub rolling: RollingRate,
    pub last_episode: Option<EpisodeRecord>,
    /// TD loss of the most recent episode that had updates.
    pub td_loss: Option<f64>,
    /// The newest recorded episode received, drawn or not.
    pub latest_recording: Option<Arc<RecordedEpisode>>,
    pub phase_switch: Option<PhaseSwitch>,
}

impl LearnerView {
    pub fn new(name: impl Into<String>) -> Self {
        LearnerView {
            name: name.into(),
            live: None,
            returns: Series::new(CHART_POINTS),
            success: Series::new(CHART_POINTS),
            rolling: RollingRate::new(SUCCESS_WINDOW),
            last_episode: None,
            td_loss: None,
            latest_recording: None,
            phase_switch: None,
        }
    }
}

/// One finished replay episode, as listed.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayLine {
    pub index: u64,
    pub outcome: Outcome,
    pub survival_s: f64,
    pub closest_m: f64,
    pub episode_return: f64,
}

/// What a policy replay has shown so far.
#[derive(Debug, Clone, Default)]
pub struct ReplayView {
    /// The policy file or baseline name.
    pub label: String,
    /// Newest first.
    pub lines: VecDeque<ReplayLine>,
    pub episodes: u64,
    pub escaped: u64,
    pub captured: u64,
    pub timeout: u64,
    queue: VecDeque<Arc<RecordedEpisode>>,
}

impl ReplayView {
    fn record(&mut self, episode: &RecordedEpisode) {
        self.episodes += 1;
        match episode.outcome {
            Outcome::Escaped => self.escaped += 1,
            Outcome::Captured => self.captured += 1,
            Outcome::Timeout => self.timeout += 1,
        }
        self.lines.push_front(ReplayLine {
            index: episode.index,
            outcome: episode.outcome,
            survival_s: episode.last_frame().map_or(0.0, |w| w.time),
            closest_m: episode.closest_m,
            episode_return: episode.episode_return,
        });
        self.lines.truncate(REPLAY_LIST_LEN);
    }
}

/// The episode being drawn and how far the drawing has got.
#[derive(Debug, Clone)]
pub struct Playback {
    pub episode: Arc<RecordedEpisode>,
    /// Which learner it came from (training mode).
    pub learner: Option<usize>,
    /// Fractional frame index: slow speeds advance less than a frame per tick.
    cursor: f64,
    /// Ticks left on the final frame.
    hold: u32,
    /// Whether the end has been reached (and, in a replay, counted).
    ended: bool,
}

impl Playback {
    fn new(episode: Arc<RecordedEpisode>, learner: Option<usize>) -> Self {
        Playback {
            episode,
            learner,
            cursor: 0.0,
            hold: HOLD_TICKS,
            ended: false,
        }
    }

    /// The frame on screen.
    pub fn frame_index(&self) -> usize {
        (self.cursor as usize).min(self.last_index())
    }

    fn last_index(&self) -> usize {
        self.episode.frames.len().saturating_sub(1)
    }

    /// Whether the final frame is on screen.
    pub fn at_end(&self) -> bool {
        self.frame_index() == self.last_index()
    }
}

/// How a status message should look.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatusKind {
    Info,
    Success,
    Error,
}

/// A one-line message under the panels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Status {
    pub text: String,
    pub kind: StatusKind,
}

/// What the dashboard is showing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Learners train live.
    Training,
    /// A saved policy or baseline plays greedily.
    Replay,
}

/// The dashboard: all state, no drawing.
pub struct App {
    pub info: ScenarioInfo,
    pub mode: Mode,
    pub learners: Vec<LearnerView>,
    pub replay: ReplayView,
    /// Index of the learner whose episodes are drawn.
    pub drawn: usize,
    pub playback: Option<Playback>,
    /// Pause freezes the drawing *and* the training threads (see the module docs of `dashboard`).
    pub paused: bool,
    speed: usize,
    /// `--realtime`: one simulated second per wall-clock second, until `+`/`-` pick a speed.
    realtime: bool,
    /// Ticks per second of the run loop, to show the drawing speed in steps per second.
    pub tick_rate: f64,
    pub status: Option<Status>,
    /// Where `s` writes the policies and `m` the episode on screen.
    pub save_dir: PathBuf,
    /// The number in the names of the last `s` (0 before the first): each save takes a number no
    /// file in `save_dir` has, so it never replaces an earlier one.
    save_number: u64,
    /// The game, for `m`'s recordings (absent in tests that draw without one).
    scenario: Option<crate::scenario::Scenario>,
    saves_outstanding: Vec<SaveResult>,
    saves_expected: usize,
    trainers: Vec<TrainerHandle>,
    replay_source: Option<ReplayHandle>,
    quit: bool,
    /// Why the dashboard stopped on its own (a training thread died).
    pub failure: Option<String>,
}

impl App {
    /// A training dashboard for learners with these names, not yet connected to any thread.
    pub fn training(info: ScenarioInfo, names: &[&str]) -> Self {
        let mut app = App::empty(info, Mode::Training);
        app.learners = names.iter().map(|n| LearnerView::new(*n)).collect();
        app
    }

    /// A replay of `label`, not yet connected to its thread.
    pub fn replay(info: ScenarioInfo, label: impl Into<String>) -> Self {
        let mut app = App::empty(info, Mode::Replay);
        app.replay.label = label.into();
        app
    }

    fn empty(info: ScenarioInfo, mode: Mode) -> Self {
        App {
            info,
            mode,
            learners: Vec::new(),
            replay: ReplayView::default(),
            drawn: 0,
            playback: None,
            paused: false,
            speed: DEFAULT_SPEED,
            realtime: false,
            tick_rate: 30.0,
            status: None,
            save_dir: PathBuf::from(DEFAULT_SAVE_DIR),
            save_number: 0,
            scenario: None,
            saves_outstanding: Vec::new(),
            saves_expected: 0,
            trainers: Vec::new(),
            replay_source: None,
            quit: false,
            failure: None,
        }
    }

    /// Connects training threads; their names must be among the learners', in any order.
    pub fn attach_trainers(&mut self, handles: Vec<TrainerHandle>) {
        for h in &handles {
            if !self.learners.iter().any(|l| l.name == h.name) {
                self.learners.push(LearnerView::new(h.name.clone()));
            }
        }
        self.trainers = handles;
    }

    /// Connects the replay thread.
    pub fn attach_replay(&mut self, handle: ReplayHandle) {
        self.replay_source = Some(handle);
    }

    pub fn should_quit(&self) -> bool {
        self.quit
    }

    /// Drawing speed in simulation steps per tick: in real time, one step of dt seconds per
    /// dt x tick rate ticks.
    pub fn speed(&self) -> f64 {
        if self.realtime {
            1.0 / (self.info.dt * self.tick_rate)
        } else {
            SPEEDS[self.speed]
        }
    }

    /// Paces the drawing at wall-clock speed (`watch --realtime`), as the paper's validation ran.
    pub fn with_realtime(mut self, realtime: bool) -> Self {
        self.realtime = realtime;
        self
    }

    /// Whether the drawing runs in real time.
    pub fn is_realtime(&self) -> bool {
        self.realtime
    }

    /// The learner whose episodes are drawn, if any.
    pub fn drawn_learner(&self) -> Option<&LearnerView> {
        self.learners.get(self.drawn)
    }

    // ---- events ----

    pub fn on_event(&mut self, event: Event) {
        match event {
            Event::Key(key) => self.on_key(key),
            // The next tick redraws at the new size; nothing to remember.
            Event::Resize(..) => {}
            _ => {}
        }
    }

    pub fn on_key(&mut self, key: KeyEvent) {
        // Some terminals report releases and repeats too; act once per press.
        if key.kind != KeyEventKind::Press {
            return;
        }
        match key.code {
            // Raw mode delivers Ctrl-C as a key, not a signal.
            KeyCode::Char('c') if key.modifiers.contains(KeyModifiers::CONTROL) => self.quit(),
            KeyCode::Char('q') | KeyCode::Esc => self.quit(),
            KeyCode::Char('p') | KeyCode::Char(' ') => self.toggle_pause(),
            KeyCode::Char('+') | KeyCode::Char('=') => self.faster(),
            KeyCode::Char('-') | KeyCode::Char('_') => self.slower(),
            KeyCode::Tab => self.cycle_drawn(1),
            KeyCode::BackTab => self.cycle_drawn(self.learners.len().saturating_sub(1)),
            KeyCode::Char('s') => self.save(),
            KeyCode::Char('m') => self.save_episode_mcap(),
            _ => {}
        }
    }

    pub fn quit(&mut self) {
        self.quit = true;
    }

    pub fn toggle_pause(&mut self) {
        self.paused = !self.paused;
        for t in &self.trainers {
            t.send(Control::SetPaused(self.paused));
        }
    }

    pub fn faster(&mut self) {
        self.realtime = false;
        self.speed = (self.speed + 1).min(SPEEDS.len() - 1);
    }

    pub fn slower(&mut self) {
        self.realtime = false;
        self.speed = self.speed.saturating_sub(1);
    }

    /// Moves the drawn learner by `step` (mod the count) and starts its newest recording.
    fn cycle_drawn(&mut self, step: usize) {
        if self.mode != Mode::Training || self.learners.is_empty() {
            return;
        }
        self.drawn = (self.drawn + step) % self.learners.len();
        self.playback = self.learners[self.drawn]
            .latest_recording
            .clone()
            .map(|e| Playback::new(e, Some(self.drawn)));
    }

    /// Asks every training thread to write its policy; the answers arrive with later snapshots.
    pub fn save(&mut self) {
        if self.mode == Mode::Replay {
            self.set_status(StatusKind::Info, "a replay has nothing to save");
            return;
        }
        if self.trainers.is_empty() {
            self.set_status(StatusKind::Error, "no training threads to save from");
            return;
        }
        self.saves_outstanding.clear();
        self.saves_expected = self.trainers.len();
        self.save_number = self.next_save_number();
        for t in &self.trainers {
            let path = self.save_path(&t.name);
            t.send(Control::Save(path));
        }
        let text = format!(
            "saving {} policies to {} ...",
            self.saves_expected,
            self.save_dir.display()
        );
        self.set_status(StatusKind::Info, text);
    }

    fn set_status(&mut self, kind: StatusKind, text: impl Into<String>) {
        self.status = Some(Status {
            text: text.into(),
            kind,
        });
    }

    // ---- ticks ----

    /// One tick: take in what the threads sent, then (unless paused) move the drawing on.
    pub fn on_tick(&mut self) {
        self.drain_trainers();
        self.drain_replay();
        if !self.paused {
            self.advance_playback();
        }
    }

    fn drain_trainers(&mut self) {
        let mut received = Vec::new();
        let mut stopped = None;
        for t in &self.trainers {
            loop {
                match t.snapshots.try_recv() {
                    Ok(s) => received.push((t.name.clone(), s)),
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => {
                        stopped.get_or_insert_with(|| t.name.clone());
                        break;
                    }
                }
            }
        }
        for (name, snapshot) in received {
            if let Some(i) = self.learners.iter().position(|l| l.name == name) {
                self.apply_snapshot(i, snapshot);
            }
        }
        if let Some(name) = stopped {
            // Training threads only end when told to; one that ended on its own has panicked.
            self.failure = Some(format!("the {name} training thread stopped unexpectedly"));
            self.quit();
        }
    }

    fn drain_replay(&mut self) {
        let Some(source) = &self.replay_source else {
            return;
        };
        // The thread computes one episode ahead; take it only when the queue runs low so that it
        // waits instead of racing ahead.
        while self.replay.queue.len() < 2 {
            match source.episodes.try_recv() {
                Ok(e) => self.replay.queue.push_back(Arc::new(e)),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    self.failure = Some("the replay thread stopped unexpectedly".into());
                    self.quit();
                    break;
                }
            }
        }
    }

    /// Takes in one snapshot of learner `index` (the channels call this; tests call it directly).
    pub fn apply_snapshot(&mut self, index: usize, snapshot: Snapshot) {
        let view = &mut self.learners[index];
        for record in &snapshot.finished {
            // Env steps, not episodes: the learners' episodes differ in length and count, and
            // only a shared x says which learner got where with the same experience.
            let x = record.env_steps as f64;
            view.returns.push(x, record.episode_return);
            let rate = view.rolling.push(record.is_success());
            view.success.push(x, rate);
            if record.td_loss.is_some() {
                view.td_loss = record.td_loss;
            }
        }
        if let Some(last) = snapshot.finished.last() {
            view.last_episode = Some(last.clone());
        }
        view.live = Some(LiveNumbers {
            env_steps: snapshot.env_steps,
            episodes: snapshot.episodes,
            steps_per_sec: snapshot.steps_per_sec,
            stats: snapshot.stats,
            phase: snapshot.phase,
            paused: snapshot.paused,
        });
        if let Some(rec) = snapshot.recording {
            view.latest_recording = Some(Arc::new(*rec));
        }
        let name = view.name.clone();
        if let Some(switch) = snapshot.switches.last() {
            view.phase_switch = Some(switch.clone());
            let text = format!(
                "{name}: reward schedule switched to sparse after {} episodes ({})",
                switch.episode, switch.reason
            );
            self.set_status(StatusKind::Info, text);
        }
        if !snapshot.saves.is_empty() {
            self.saves_outstanding.extend(snapshot.saves);
            self.report_saves();
        }
    }

    /// Once every thread answered, one status line with all paths or the first error.
    fn report_saves(&mut self) {
        if self.saves_outstanding.len() < self.saves_expected {
            return;
        }
        let mut results = std::mem::take(&mut self.saves_outstanding);
        // Threads answer in any order; report in the order the learners are shown.
        let order: Vec<PathBuf> = self
            .learners
            .iter()
            .map(|l| self.save_path(&l.name))
            .collect();
        results.sort_by_key(|r| order.iter().position(|p| *p == r.path));
        if let Some(error) = results.iter().find_map(|r| r.error.clone()) {
            self.set_status(StatusKind::Error, format!("save failed: {error}"));
        } else {
            let paths: Vec<String> = results
                .iter()
                .map(|r| r.path.display().to_string())
                .collect();
            self.set_status(StatusKind::Success, format!("saved {}", paths.join(", ")));
        }
    }

    fn advance_playback(&mut self) {
        let speed = self.speed();
        let Some(p) = &mut self.playback else {
            self.playback = self.next_playback();
            return;
        };
        if !p.at_end() {
            p.cursor = (p.cursor + speed).min(p.last_index() as f64);
            return;
        }
        if !p.ended {
            p.ended = true;
            if self.mode == Mode::Replay {
                let episode = Arc::clone(&p.episode);
                self.replay.record(&episode);
            }
            return;
        }
        if p.hold > 0 {
            p.hold -= 1;
            return;
        }
        if let Some(next) = self.next_playback() {
            self.playback = Some(next);
        }
    }

    /// The episode to draw next, if there is one newer than the one on screen.
    fn next_playback(&mut self) -> Option<Playback> {
        match self.mode {
            Mode::Replay => self
                .replay
                .queue
                .pop_front()
                .map(|e| Playback::new(e, None)),
            Mode::Training => {
                let latest = self.learners.get(self.drawn)?.latest_recording.clone()?;
                let same = self
                    .playback
                    .as_ref()
                    .is_some_and(|p| Arc::ptr_eq(&p.episode, &latest));
                (!same).then(|| Playback::new(latest, Some(self.drawn)))
            }
        }
    }

    /// Stops every thread and waits for them; returns why the run failed, if it did. A thread's
    /// own panic message says more than "it stopped", so it wins.
    pub fn shutdown(&mut self) -> Option<String> {
        let mut panics = Vec::new();
        for mut t in self.trainers.drain(..) {
            if let Some(panic) = t.shutdown() {
                panics.push(format!("the {} training thread panicked: {panic}", t.name));
            }
        }
        if let Some(r) = self.replay_source.take() {
            if let Some(panic) = r.shutdown() {
                panics.push(format!("the replay thread panicked: {panic}"));
            }
        }
        let failure = self.failure.take();
        panics.into_iter().next().or(failure)
    }

    /// The folder saves go to.
    pub fn with_save_dir(mut self, dir: &Path) -> Self {
        self.save_dir = dir.to_path_buf();
        self
    }

    /// The game being shown, which `m` needs to write its recordings.
    pub fn with_scenario(mut self, scenario: &crate::scenario::Scenario) -> Self {
        self.scenario = Some(scenario.clone());
        self
    }

    /// Writes the episode being drawn, whole, as a ROS 2 bag (MCAP) beside the saved policies.
    pub fn save_episode_mcap(&mut self) {
        let (Some(playback), Some(scenario)) = (&self.playback, &self.scenario) else {
            self.set_status(StatusKind::Info, "no episode on screen to record yet");
            return;
        };
        let e = &playback.episode;
        let path = self.episode_mcap_path(&e.source, e.index);
        let written = std::fs::create_dir_all(&self.save_dir)
            .map_err(|err| format!("cannot create {}: {err}", self.save_dir.display()))
            .and_then(|()| {
                crate::record::write_frames(
                    &path, scenario, &e.source, e.seed, &e.frames, e.outcome,
                )
                .map_err(|err| err.to_string())
            });
        match written {
            Ok(summary) => self.set_status(
                StatusKind::Success,
                format!(
                    "wrote {} ({} messages)",
                    summary.path.display(),
                    summary.messages
                ),
            ),
            Err(err) => self.set_status(StatusKind::Error, err),
        }
    }
}
