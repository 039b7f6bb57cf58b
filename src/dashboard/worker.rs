//! The dashboard's background threads: one per learner that trains, or one that replays a policy.
//!
//! Channel design. Each training thread owns its [`Trainer`] and talks to the UI over two channels:
//!
//! - worker -> UI: a *bounded* channel of [`Snapshot`]s, sent with `try_send`. Training never waits
//!   for the UI: when the channel is full the snapshot is taken back and its contents (finished
//!   episodes, save results) stay pending for the next attempt, so nothing that matters is lost,
//!   only superseded numbers and recordings are. A recording waiting to be sent is replaced by a
//!   newer one.
//! - UI -> worker: an unbounded channel of [`Control`] messages (pause, save, quit); they are rare
//!   and tiny, and the worker reads them between batches of env steps.
//!
//! The replay thread is different on purpose: a greedy replay is produced for the eyes only, so it
//! computes one episode ahead and then blocks until the UI takes it (a bounded channel of one).

use crate::agents::episode::play_episode;
use crate::agents::policy::{Provenance, ScenarioFacts};
use crate::agents::{ActMode, Agent, Learner, LearnerStats};
use crate::learn::train::schedule::PhaseSwitch;
use crate::learn::train::{EpisodeRecord, Trainer};
use crate::scenario::Phase;
use crate::scenario::Scenario;
use crate::sim::seeds::{agent_seed, eval_episode_seed};
use crate::sim::{Env, Outcome, World};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::sync::mpsc::{
    self, Receiver, RecvTimeoutError, Sender, SyncSender, TryRecvError, TrySendError,
};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// One episode's world trajectory, to be played back in the arena.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedEpisode {
    /// Who played it: a learner's name, or the replayed policy's.
    pub source: String,
    /// Training episode index, or replay episode index.
    pub index: u64,
    /// The episode's start-state seed.
    pub seed: u64,
    /// The start state, then the world after every step; the last frame is the final state.
    pub frames: Vec<World>,
    pub outcome: Outcome,
    /// Undiscounted return, under the reward weights of the phase it was played in.
    pub episode_return: f64,
    /// Smallest evader-pursuer distance, metres (swept in a replay, at the frames in training).
    pub closest_m: f64,
}

impl RecordedEpisode {
    /// The final state (the start state of an empty recording).
    pub fn last_frame(&self) -> Option<&World> {
        self.frames.last()
    }
}

/// What a save request produced, to be shown in the status line.
#[derive(Debug, Clone, PartialEq)]
pub struct SaveResult {
    pub path: PathBuf,
    /// The one-line error, if saving failed.
    pub error: Option<String>,
}

/// A learner's state as of one send, plus everything that happened since the last accepted one.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    pub env_steps: u64,
    pub episodes: u64,
    /// Env steps per second of wall time while training (paused time excluded).
    pub steps_per_sec: f64,
    pub stats: LearnerStats,
    pub phase: Phase,
    pub paused: bool,
    /// Episodes finished since the last accepted snapshot, oldest first.
    pub finished: Vec<EpisodeRecord>,
    /// Reward-phase switches since the last accepted snapshot.
    pub switches: Vec<PhaseSwitch>,
    /// The newest recorded episode not yet delivered.
    pub recording: Option<Box<RecordedEpisode>>,
    /// Answers to save requests since the last accepted snapshot.
    pub saves: Vec<SaveResult>,
}

/// UI -> training thread.
#[derive(Debug, Clone, PartialEq)]
pub enum Control {
    /// Stop (true) or resume (false) stepping the environment.
    SetPaused(bool),
    /// Write the learner's greedy policy to this path.
    Save(PathBuf),
    /// Finish the current batch and exit.
    Quit,
}

/// How a training thread batches its work.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkerSettings {
    /// Env steps between looks at the control channel and send attempts.
    pub batch_steps: u32,
    /// Record every k-th training episode's trajectory for the arena...
    pub record_every: u64,
    /// ...but start at most one recording per this much wall time: the arena shows one episode
    /// every few seconds, and a fast learner finishes thousands in that time.
    pub record_interval: Duration,
    /// Shortest wall time between two snapshot sends; sends in between would only be dropped.
    pub send_interval: Duration,
    /// Capacity of the snapshot channel.
    pub channel_capacity: usize,
}

impl Default for WorkerSettings {
    fn default() -> Self {
        WorkerSettings {
            batch_steps: 256,
            record_every: 10,
            record_interval: Duration::from_millis(250),
            send_interval: Duration::from_millis(30),
            channel_capacity: 4,
        }
    }
}

/// Everything a training thread needs; the learner is built elsewhere so tests can inject fakes.
pub struct TrainerSpec {
    /// Shown in the dashboard and used in saved file names (`qtable`, `dqn`).
    pub name: String,
    pub scenario: Scenario,
    pub learner: Box<dyn Learner>,
    pub seed: u64,
    /// The command line recorded in saved policies' provenance.
    pub command: String,
    pub settings: WorkerSettings,
}

/// The UI's end of one training thread.
pub struct TrainerHandle {
    pub name: String,
    pub snapshots: Receiver<Snapshot>,
    control: Sender<Control>,
    join: Option<JoinHandle<()>>,
}

impl TrainerHandle {
    /// Sends a control message; a thread that has already stopped is not an error here (the UI
    /// notices it through the closed snapshot channel).
    pub fn send(&self, message: Control) {
        let _ = self.control.send(message);
    }

    /// Asks the thread to stop and waits for it; returns its panic message if it panicked.
    pub fn shutdown(&mut self) -> Option<String> {
        self.send(Control::Quit);
        let join = self.join.take()?;
        join.join().err().map(|payload| panic_message(&payload))
    }
}

impl Drop for TrainerHandle {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn panic_message(payload: &Box<dyn std::any::Any + Send>) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "panicked".to_string())
}

/// Starts a training thread.
pub fn spawn_trainer(spec: TrainerSpec) -> std::io::Result<TrainerHandle> {
    let (snapshot_tx, snapshot_rx) = mpsc::sync_channel(spec.settings.channel_capacity.max(1));
    let (control_tx, control_rx) = mpsc::channel();
    let name = spec.name.clone();
    let join = std::thread::Builder::new()
        .name(format!("train-{name}"))
        .spawn(move || TrainLoop::new(spec, snapshot_tx, control_rx).run())?;
    Ok(TrainerHandle {
        name,
        snapshots: snapshot_rx,
        control: control_tx,
        join: Some(join),
    })
}

/// What has happened since the last accepted snapshot.
#[derive(Default)]
struct Pending {
    finished: Vec<EpisodeRecord>,
    switches: Vec<PhaseSwitch>,
    recording: Option<Box<RecordedEpisode>>,
    saves: Vec<SaveResult>,
}

/// An episode being recorded.
struct Recording {
    /// The environment whose episode it is (a learner may train on several at once).
    env: usize,
    seed: u64,
    frames: Vec<World>,
}

/// Env steps per second over a window of about half a second.
struct Rate {
    since: Instant,
    steps_at: u64,
    value: f64,
}

impl Rate {
    fn new(steps: u64) -> Self {
        Rate {
            since: Instant::now(),
            steps_at: steps,
            value: 0.0,
        }
    }

    fn update(&mut self, steps: u64) {
        let elapsed = self.since.elapsed().as_secs_f64();
        if elapsed >= 0.5 {
            self.value = (steps - self.steps_at) as f64 / elapsed;
            self.since = Instant::now();
            self.steps_at = steps;
        }
    }

    /// Starts a fresh window, so paused time never counts as slow training.
    fn restart(&mut self, steps: u64) {
        self.since = Instant::now();
        self.steps_at = steps;
    }
}

struct TrainLoop {
    name: String,
    scenario: Scenario,
    seed: u64,
    command: String,
    settings: WorkerSettings,
    trainer: Trainer,
    tx: SyncSender<Snapshot>,
    rx: Receiver<Control>,
    pending: Pending,
    recording: Option<Recording>,
    last_recording: Option<Instant>,
    paused: bool,
    rate: Rate,
    last_send: Option<Instant>,
}

/// Whether the loop goes on.
enum Flow {
    Continue,
    Stop,
}

impl TrainLoop {
    fn new(spec: TrainerSpec, tx: SyncSender<Snapshot>, rx: Receiver<Control>) -> Self {
        let trainer = Trainer::new(&spec.scenario, spec.learner, spec.seed);
        let mut this = TrainLoop {
            name: spec.name,
            scenario: spec.scenario,
            seed: spec.seed,
            command: spec.command,
            settings: spec.settings,
            trainer,
            tx,
            rx,
            pending: Pending::default(),
            recording: None,
            last_recording: None,
            paused: false,
            rate: Rate::new(0),
            last_send: None,
        };
        this.maybe_start_recording(0);
        this
    }

    fn run(mut self) {
        loop {
            if let Flow::Stop = self.handle_controls() {
                return;
            }
            if !self.paused {
                self.train_batch();
            }
            if let Flow::Stop = self.flush() {
                return;
            }
        }
    }

    /// Applies every waiting control message. While paused it waits (briefly) for one instead of
    /// spinning, and returns so that pending save results still get flushed.
    fn handle_controls(&mut self) -> Flow {
        let mut first = true;
        loop {
            let message = if self.paused && first {
                match self.rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(m) => m,
                    Err(RecvTimeoutError::Timeout) => return Flow::Continue,
                    Err(RecvTimeoutError::Disconnected) => return Flow::Stop,
                }
            } else {
                match self.rx.try_recv() {
                    Ok(m) => m,
                    Err(TryRecvError::Empty) => return Flow::Continue,
                    Err(TryRecvError::Disconnected) => return Flow::Stop,
                }
            };
            first = false;
            match message {
                Control::Quit => return Flow::Stop,
                Control::SetPaused(paused) => {
                    if self.paused && !paused {
                        self.rate.restart(self.trainer.state.env_steps);
                    }
                    self.paused = paused;
                    // Say so at once, so the UI shows the state the worker is really in.
                    self.last_send = None;
                }
                Control::Save(path) => {
                    let result = self.save(&path);
                    self.pending.saves.push(SaveResult {
                        path,
                        error: result.err(),
                    });
                }
            }
        }
    }

    fn save(&self, path: &std::path::Path) -> Result<(), String> {
        let provenance = Provenance::new(&self.command, self.seed, self.trainer.state.env_steps);
        self.trainer
            .learner
            .policy(ScenarioFacts::of(&self.scenario), provenance)
            .save(path)
            .map_err(|e| e.to_string())
    }

    fn train_batch(&mut self) {
        for _ in 0..self.settings.batch_steps {
            let event = self.trainer.step();
            let recorded = self.recording.as_ref().is_some_and(|r| r.env == event.env);
            let Some(record) = event.episode_end else {
                if let (true, Some(rec)) = (recorded, &mut self.recording) {
                    rec.frames.push(self.trainer.world(event.env));
                }
                continue;
            };
            if let Some(rec) = self.recording.take_if(|_| recorded) {
                let mut frames = rec.frames;
                frames.extend(event.final_world);
                let outcome = record
                    .outcome
                    .outcome()
                    .expect("an episode end reported by a step is the game's");
                let closest_m = frames
                    .iter()
                    .map(World::nearest_distance)
                    .fold(f64::INFINITY, f64::min);
                self.pending.recording = Some(Box::new(RecordedEpisode {
                    source: self.name.clone(),
                    index: record.episode,
                    seed: rec.seed,
                    frames,
                    outcome,
                    episode_return: record.episode_return,
                    closest_m,
                }));
            }
            self.pending.finished.push(record);
            #[cfg(debug_assertions)]
            fault::maybe_panic(&self.name, self.trainer.state.episodes);
            self.pending.switches.extend(event.phase_switch);
            if self.recording.is_none() {
                self.maybe_start_recording(event.env);
            }
        }
        self.rate.update(self.trainer.state.env_steps);
    }

    /// Starts recording the episode that environment `env` is about to play, if it is a k-th one
    /// and the last recording is old enough.
    fn maybe_start_recording(&mut self, env: usize) {
        let state = &self.trainer.state;
        let due = self
            .last_recording
            .is_none_or(|t| t.elapsed() >= self.settings.record_interval);
        if due
            && state
                .episodes
                .is_multiple_of(self.settings.record_every.max(1))
        {
            self.last_recording = Some(Instant::now());
            let mut frames = Vec::with_capacity(self.scenario.horizon_steps() as usize + 1);
            frames.push(self.trainer.world(env));
            self.recording = Some(Recording {
                env,
                seed: state.in_progress[env].episode_seed,
                frames,
            });
        }
    }

    /// Tries to hand the UI a snapshot, without ever waiting for it.
    fn flush(&mut self) -> Flow {
        let due = self
            .last_send
            .is_none_or(|t| t.elapsed() >= self.settings.send_interval);
        if !due && self.pending.saves.is_empty() {
            return Flow::Continue;
        }
        if self.paused && self.last_send.is_some() && self.pending.saves.is_empty() {
            // Nothing changes while paused, and the last snapshot said it is paused.
            return Flow::Continue;
        }
        let pending = std::mem::take(&mut self.pending);
        let snapshot = Snapshot {
            env_steps: self.trainer.state.env_steps,
            episodes: self.trainer.state.episodes,
            steps_per_sec: self.rate.value,
            stats: self.trainer.learner.stats(),
            phase: self.trainer.state.schedule.phase(),
            paused: self.paused,
            finished: pending.finished,
            switches: pending.switches,
            recording: pending.recording,
            saves: pending.saves,
        };
        match self.tx.try_send(snapshot) {
            Ok(()) => {
                self.last_send = Some(Instant::now());
                Flow::Continue
            }
            Err(TrySendError::Full(back)) => {
                // Keep what the UI has not seen for the next attempt.
                self.pending = Pending {
                    finished: back.finished,
                    switches: back.switches,
                    recording: back.recording,
                    saves: back.saves,
                };
                Flow::Continue
            }
            Err(TrySendError::Disconnected(_)) => Flow::Stop,
        }
    }
}

/// The UI's end of a replay thread.
pub struct ReplayHandle {
    pub episodes: Receiver<RecordedEpisode>,
    join: Option<JoinHandle<()>>,
}

impl ReplayHandle {
    /// Waits for the thread, which ends once `episodes` is dropped; returns a panic message.
    pub fn shutdown(self) -> Option<String> {
        let ReplayHandle { episodes, join } = self;
        drop(episodes);
        join?.join().err().map(|payload| panic_message(&payload))
    }
}

/// Starts a thread that plays `agent` greedily on held-out evaluation seeds, `seed_base` onwards,
/// one episode after another, handing each to the UI when it is ready for it.
pub fn spawn_replay(
    source: String,
    scenario: &Scenario,
    mut agent: Box<dyn Agent>,
    seed_base: u64,
) -> std::io::Result<ReplayHandle> {
    let (tx, rx) = mpsc::sync_channel(1);
    let mut env = Env::new(scenario);
    let join = std::thread::Builder::new()
        .name("replay".into())
        .spawn(move || {
            // Greedy agents do not draw, but the random baseline does; seed it like `rollout`.
            let mut rng = ChaCha8Rng::seed_from_u64(agent_seed(seed_base));
            for index in 0.. {
                let seed = eval_episode_seed(seed_base, index);
                let mut frames = Vec::new();
                let summary = play_episode(
                    &mut env,
                    agent.as_mut(),
                    seed,
                    ActMode::Greedy,
                    &mut rng,
                    |world, _| frames.push(*world),
                );
                let episode = RecordedEpisode {
                    source: source.clone(),
                    index,
                    seed,
                    frames,
                    outcome: summary.outcome,
                    episode_return: summary.episode_return,
                    closest_m: summary.closest_m,
                };
                if tx.send(episode).is_err() {
                    return; // the UI is gone
                }
            }
        })?;
    Ok(ReplayHandle {
        episodes: rx,
        join: Some(join),
    })
}

/// A fault for the terminal tests (`tests/tty.rs`), in debug builds only: with
/// `EVASION_FAULT_PANIC=<learner>:<episodes>` that learner's training thread panics once it has
/// finished that many episodes, so the test can check that the terminal is restored and the
/// error printed.
#[cfg(debug_assertions)]
mod fault {
    /// The environment variable read.
    pub const VAR: &str = "EVASION_FAULT_PANIC";

    /// Read once: the check runs at every episode end.
    static SPEC: std::sync::OnceLock<Option<(String, u64)>> = std::sync::OnceLock::new();

    pub fn maybe_panic(learner: &str, episodes: u64) {
        let spec = SPEC.get_or_init(|| {
            let spec = std::env::var(VAR).ok()?;
            let (name, after) = spec.split_once(':')?;
            Some((name.to_string(), after.parse().ok()?))
        });
        if let Some((name, after)) = spec {
            if name == learner && episodes >= *after {
                panic!("injected fault ({VAR}) in the {learner} thread after {episodes} episodes");
            }
        }
    }
}
