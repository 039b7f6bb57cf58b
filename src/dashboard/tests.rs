//! Headless tests of the dashboard: widgets rendered into buffers, whole screens on `TestBackend`,
//! the key handlers, and the training threads with a fake learner.

use super::app::{App, LiveNumbers, ScenarioInfo, StatusKind, HOLD_TICKS};
use super::ui::{render_stats, render_too_small, STAT_ROWS};
use super::worker::{
    spawn_replay, spawn_trainer, Control, RecordedEpisode, Snapshot, TrainerSpec, WorkerSettings,
};
use super::{run_app, EventSource};
use crate::agents::policy::{PolicyFile, Provenance, ScenarioFacts};
use crate::agents::{
    ActMode, Agent, LearnReport, Learner, LearnerStats, Percept, RestoreError, Transition,
};
use crate::learn::train::schedule::PhaseSwitch;
use crate::learn::train::EpisodeRecord;
use crate::scenario::Phase;
use crate::scenario::Scenario;
use crate::sim::{Action, AgentState, Outcome, Vec2, World};
use crossterm::event::{Event, KeyCode, KeyEvent, KeyModifiers};
use rand::RngCore;
use ratatui::backend::TestBackend;
use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::widgets::Widget;
use ratatui::Terminal;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// A learner that learns nothing but behaves like one: it counts updates, decays epsilon per
/// episode, reports a fixed TD loss, and saves a policy whose payload is its update count.
struct FakeLearner {
    name: &'static str,
    updates: u64,
    epsilon: f64,
}

impl FakeLearner {
    fn boxed(name: &'static str) -> Box<dyn Learner> {
        Box::new(FakeLearner {
            name,
            updates: 0,
            epsilon: 0.5,
        })
    }
}

impl Agent for FakeLearner {
    fn name(&self) -> &str {
        self.name
    }

    fn act(&mut self, _: &Percept<'_>, _: ActMode, rng: &mut dyn RngCore) -> Action {
        assert!(
            self.name != "broken" || self.updates < 1000,
            "broken learner gave up"
        );
        Action::from_index(rng.next_u32() as usize % Action::COUNT)
    }

    fn learn(&mut self, _: &Transition<'_>, _: &mut dyn RngCore) -> LearnReport {
        self.updates += 1;
        LearnReport {
            td_loss: Some(0.25),
            q_mean: Some(1.0),
        }
    }

    fn end_episode(&mut self) {
        self.epsilon *= 0.99;
    }

    fn epsilon(&self) -> f64 {
        self.epsilon
    }
}

impl Learner for FakeLearner {
    fn policy(&self, facts: ScenarioFacts, provenance: Provenance) -> PolicyFile {
        PolicyFile {
            learner: crate::agents::policy::LearnerKind::try_from(self.name.to_string())
                .expect("fake learners are named after a real one"),
            settings: "fake = true\n".into(),
            facts,
            provenance,
            payload: self.updates.to_le_bytes().to_vec(),
        }
    }

    fn checkpoint(&self) -> Vec<u8> {
        Vec::new()
    }

    fn restore(&mut self, _: &[u8]) -> Result<(), RestoreError> {
        Ok(())
    }

    fn stats(&self) -> LearnerStats {
        LearnerStats {
            epsilon: self.epsilon,
            updates: self.updates,
            coverage: (self.name == "qtable").then_some(0.25),
        }
    }
}

fn scenario() -> Scenario {
    Scenario::load("slow-3").unwrap()
}

fn info() -> ScenarioInfo {
    ScenarioInfo::from(&scenario())
}

fn key(code: KeyCode) -> KeyEvent {
    KeyEvent::new(code, KeyModifiers::NONE)
}

/// The buffer's rows as strings (symbols only).
fn lines(buf: &Buffer) -> Vec<String> {
    let area = buf.area;
    (area.top()..area.bottom())
        .map(|y| {
            (area.left()..area.right())
                .map(|x| buf[(x, y)].symbol())
                .collect()
        })
        .collect()
}

fn screen_text(buf: &Buffer) -> String {
    lines(buf).join("\n")
}

fn record(episode: u64, ret: f64, outcome: &str, td_loss: Option<f64>) -> EpisodeRecord {
    EpisodeRecord {
        episode,
        env_steps: (episode + 1) * 100,
        episode_return: ret,
        length: 100,
        outcome: serde_json::from_str(&format!("\"{outcome}\"")).expect("an episode end"),
        epsilon: 0.5,
        td_loss,
        q_mean: td_loss,
        phase: Phase::Dense,
        wall_s: 0.0,
    }
}

fn snapshot(finished: Vec<EpisodeRecord>, coverage: Option<f64>) -> Snapshot {
    Snapshot {
        env_steps: 123_456,
        episodes: finished.len() as u64,
        steps_per_sec: 4321.4,
        stats: LearnerStats {
            epsilon: 0.4125,
            updates: 98_765,
            coverage,
        },
        phase: Phase::Dense,
        paused: false,
        finished,
        switches: Vec::new(),
        recording: None,
        saves: Vec::new(),
    }
}

/// A straight-line episode of `steps` steps for the arena.
fn recording(source: &str, index: u64, steps: usize, outcome: Outcome) -> Box<RecordedEpisode> {
    let frames = (0..=steps)
        .map(|i| {
            let x = -1000.0 + 10.0 * i as f64;
            let mut w = World::new(
                AgentState::new(Vec2::new(x, 0.0), Vec2::ZERO),
                &[
                    AgentState::new(Vec2::new(x, 500.0), Vec2::ZERO),
                    AgentState::new(Vec2::new(-x, -500.0), Vec2::ZERO),
                    AgentState::new(Vec2::new(0.0, 1200.0), Vec2::ZERO),
                ],
            );
            w.step = i as u32;
            w.time = i as f64;
            w
        })
        .collect();
    Box::new(RecordedEpisode {
        source: source.into(),
        index,
        seed: 7,
        frames,
        outcome,
        episode_return: -3.5,
        closest_m: 500.0,
    })
}

fn with_recording(rec: Box<RecordedEpisode>) -> Snapshot {
    let mut s = snapshot(Vec::new(), None);
    s.recording = Some(rec);
    s
}

#[test]
fn stats_panel_shows_known_numbers() {
    let mut app = App::training(info(), &["qtable", "dqn"]);
    app.apply_snapshot(
        0,
        snapshot(
            vec![
                record(0, -12.0, "captured", Some(0.5)),
                record(1, 3.25, "escaped", Some(0.125)),
            ],
            Some(0.0412),
        ),
    );
    app.apply_snapshot(1, snapshot(vec![record(0, 1.5, "captured", None)], None));
    let area = Rect::new(0, 0, 40, STAT_ROWS.len() as u16 + 3);
    let mut buf = Buffer::empty(area);
    render_stats(&app.learners, 0, area, &mut buf);
    assert_eq!(
        lines(&buf),
        vec![
            "╭ Learners ────────────────────────────╮",
            "│                    qtable         dqn│",
            "│episodes                 2           1│",
            "│env steps           123.5k      123.5k│",
            "│steps/s               4321        4321│",
            "│epsilon              0.412       0.412│",
            "│reward phase         dense       dense│",
            "│success (100)        50.0%        0.0%│",
            "│last return           3.25        1.50│",
            "│TD loss             0.1250           —│",
            "│table coverage        4.1%           —│",
            "│updates              98.8k       98.8k│",
            "╰──────────────────────────────────────╯",
        ]
    );
}

#[test]
fn stats_panel_dashes_before_any_report() {
    let app = App::training(info(), &["qtable", "dqn"]);
    let area = Rect::new(0, 0, 40, STAT_ROWS.len() as u16 + 3);
    let mut buf = Buffer::empty(area);
    render_stats(&app.learners, 1, area, &mut buf);
    assert_eq!(lines(&buf)[2], "│episodes                 —           —│");
}

#[test]
fn too_small_terminal_gets_a_centred_message() {
    let area = Rect::new(0, 0, 40, 7);
    let mut buf = Buffer::empty(area);
    render_too_small(area, &mut buf);
    assert_eq!(
        lines(&buf),
        vec![
            "                                        ",
            "                                        ",
            "           Terminal too small           ",
            "          need 80x24, have 40x7         ",
            "     enlarge it, or press q to quit     ",
            "                                        ",
            "                                        ",
        ]
    );
    // The whole app draws the same message below the minimum, in either dimension.
    let app = App::training(info(), &["qtable", "dqn"]);
    for (w, h) in [(79, 40), (120, 23)] {
        let area = Rect::new(0, 0, w, h);
        let mut buf = Buffer::empty(area);
        (&app).render(area, &mut buf);
        assert!(screen_text(&buf).contains("Terminal too small"), "{w}x{h}");
        assert!(!screen_text(&buf).contains("Arena"), "{w}x{h}");
    }
}

fn fed_app() -> App {
    let mut app = App::training(info(), &["qtable", "dqn"]);
    let q: Vec<_> = (0..50)
        .map(|e| {
            record(
                e,
                e as f64 * 0.1 - 2.0,
                if e % 5 == 4 { "escaped" } else { "captured" },
                Some(0.01),
            )
        })
        .collect();
    let d: Vec<_> = (0..20)
        .map(|e| record(e, 1.0 - e as f64 * 0.05, "captured", Some(0.75)))
        .collect();
    let mut sq = snapshot(q, Some(0.125));
    sq.recording = Some(recording("qtable", 40, 120, Outcome::Captured));
    app.apply_snapshot(0, sq);
    app.apply_snapshot(1, snapshot(d, None));
    app
}

#[test]
fn whole_screen_after_training_updates() {
    let mut app = fed_app();
    app.on_tick();
    let mut terminal = Terminal::new(TestBackend::new(120, 40)).unwrap();
    terminal.draw(|f| f.render_widget(&app, f.area())).unwrap();
    let text = screen_text(terminal.backend().buffer());
    for expected in [
        "evasion",
        "scenario slow-3",
        "slow regime",
        "n = 3 pursuers",
        "voronoi strategy",
        "running",
        "Arena · qtable · training episode 40",
        "t =   0 / 400 s",
        "in play",
        "capture 20 m",
        // Told apart by shape as well as colour.
        "● evader",
        "▲ pursuers",
        "Learners",
        "qtable return",
        "dqn return",
        "qtable success/100",
        "dqn success/100",
        "12.5%",
        "20.0%",
        "0.7500",
        "drawn: qtable",
        "speed 120 steps/s",
    ] {
        assert!(text.contains(expected), "missing {expected:?} in\n{text}");
    }
    // The first row is the title bar, the last the key footer.
    let rows = lines(terminal.backend().buffer());
    // Both learners' charts run over the same env steps: qtable's 50 episodes reach 5000, dqn's
    // 20 reach 2000, and both axes end at 5000.
    let axis_row = rows
        .iter()
        .find(|r| r.contains("5000"))
        .unwrap_or_else(|| panic!("no x-axis row in env steps in\n{text}"));
    assert_eq!(axis_row.matches("5000").count(), 2, "{axis_row}");
    assert!(!axis_row.contains("2000"), "{axis_row}");
    // The success axis tops out at the best rate rounded up to a tenth: 20% here, not 100%.
    assert!(text.contains("20%") && !text.contains("100%"), "{text}");
    assert!(rows[0].starts_with(" evasion"), "{}", rows[0]);
    assert!(rows[39].contains("q quit"), "{}", rows[39]);
}

#[test]
fn screen_redraws_at_a_new_size() {
    let app = fed_app();
    let mut terminal = Terminal::new(TestBackend::new(120, 40)).unwrap();
    terminal.draw(|f| f.render_widget(&app, f.area())).unwrap();
    terminal.backend_mut().resize(60, 20);
    terminal.draw(|f| f.render_widget(&app, f.area())).unwrap();
    assert!(screen_text(terminal.backend().buffer()).contains("Terminal too small"));
    terminal.backend_mut().resize(90, 30);
    terminal.draw(|f| f.render_widget(&app, f.area())).unwrap();
    let text = screen_text(terminal.backend().buffer());
    assert!(
        text.contains("Arena") && text.contains("Learners"),
        "{text}"
    );
}

#[test]
fn pause_stops_the_drawing_and_resume_continues() {
    let mut app = App::training(info(), &["qtable", "dqn"]);
    app.apply_snapshot(
        0,
        with_recording(recording("qtable", 0, 200, Outcome::Captured)),
    );
    app.on_tick(); // starts the playback at frame 0
    app.on_tick();
    let before = app.playback.as_ref().unwrap().frame_index();
    assert_eq!(before, 4, "one tick at the default 4 steps per tick");
    app.on_key(key(KeyCode::Char('p')));
    assert!(app.paused);
    // A newer episode arriving while paused is not swapped in either.
    app.apply_snapshot(
        0,
        with_recording(recording("qtable", 10, 200, Outcome::Escaped)),
    );
    for _ in 0..20 {
        app.on_tick();
    }
    let p = app.playback.as_ref().unwrap();
    assert_eq!((p.frame_index(), p.episode.index), (before, 0));
    let mut terminal = Terminal::new(TestBackend::new(120, 40)).unwrap();
    terminal.draw(|f| f.render_widget(&app, f.area())).unwrap();
    let text = screen_text(terminal.backend().buffer());
    assert!(
        text.contains("PAUSED") && text.contains("p resume"),
        "{text}"
    );
    app.on_key(key(KeyCode::Char(' ')));
    assert!(!app.paused);
    app.on_tick();
    assert_eq!(app.playback.as_ref().unwrap().frame_index(), before + 4);
}

#[test]
fn speed_keys_change_frames_per_tick() {
    let mut app = App::training(info(), &["qtable"]);
    app.apply_snapshot(
        0,
        with_recording(recording("qtable", 0, 300, Outcome::Captured)),
    );
    app.on_tick();
    app.on_key(key(KeyCode::Char('+')));
    app.on_tick();
    assert_eq!(app.playback.as_ref().unwrap().frame_index(), 8);
    for _ in 0..3 {
        app.on_key(key(KeyCode::Char('-')));
    }
    assert_eq!(app.speed(), 1.0);
    app.on_tick();
    assert_eq!(app.playback.as_ref().unwrap().frame_index(), 9);
    for _ in 0..20 {
        app.on_key(key(KeyCode::Char('-')));
    }
    assert_eq!(app.speed(), 0.25, "the slowest speed is a floor");
}

/// `--realtime`: one simulated second per wall-clock second, i.e. at 30 ticks per second and
/// dt = 1 s, one frame every 30 ticks; `+` leaves it for the speed list.
#[test]
fn realtime_draws_one_simulated_second_per_second() {
    let mut app = App::training(info(), &["qtable"]).with_realtime(true);
    assert_eq!(app.tick_rate, 30.0);
    app.apply_snapshot(
        0,
        with_recording(recording("qtable", 0, 300, Outcome::Captured)),
    );
    app.on_tick();
    for _ in 0..3 * 30 {
        app.on_tick();
    }
    // Three seconds of ticks: three frames (up to the rounding of 90 x 1/30).
    let frame = app.playback.as_ref().unwrap().frame_index();
    assert!((2..=3).contains(&frame), "frame {frame} after 3 s");
    let mut terminal = Terminal::new(TestBackend::new(120, 40)).unwrap();
    terminal.draw(|f| f.render_widget(&app, f.area())).unwrap();
    assert!(screen_text(terminal.backend().buffer()).contains("speed: real time"));
    app.on_key(key(KeyCode::Char('+')));
    assert!(!app.is_realtime());
    assert_eq!(app.speed(), 8.0);
}

#[test]
fn tab_switches_the_drawn_learner() {
    let mut app = App::training(info(), &["qtable", "dqn"]);
    app.apply_snapshot(
        0,
        with_recording(recording("qtable", 30, 100, Outcome::Captured)),
    );
    app.apply_snapshot(
        1,
        with_recording(recording("dqn", 20, 100, Outcome::Escaped)),
    );
    app.on_tick();
    assert_eq!(app.playback.as_ref().unwrap().episode.source, "qtable");
    app.on_key(key(KeyCode::Tab));
    assert_eq!(app.drawn, 1);
    let p = app.playback.as_ref().unwrap();
    assert_eq!(
        (p.episode.source.as_str(), p.learner, p.frame_index()),
        ("dqn", Some(1), 0)
    );
    let mut terminal = Terminal::new(TestBackend::new(120, 40)).unwrap();
    terminal.draw(|f| f.render_widget(&app, f.area())).unwrap();
    let text = screen_text(terminal.backend().buffer());
    assert!(text.contains("drawn: dqn") && text.contains("Arena · dqn · training episode 20"));
    app.on_key(key(KeyCode::Tab));
    assert_eq!(app.drawn, 0, "tab wraps around");
    app.on_key(key(KeyCode::BackTab));
    assert_eq!(app.drawn, 1);
}

#[test]
fn playback_holds_the_final_frame_then_takes_the_newest_episode() {
    let mut app = App::training(info(), &["qtable"]);
    app.apply_snapshot(
        0,
        with_recording(recording("qtable", 0, 8, Outcome::Captured)),
    );
    app.on_tick();
    app.apply_snapshot(
        0,
        with_recording(recording("qtable", 10, 8, Outcome::Escaped)),
    );
    app.apply_snapshot(
        0,
        with_recording(recording("qtable", 20, 8, Outcome::Escaped)),
    );
    for _ in 0..2 {
        app.on_tick();
    }
    assert!(app.playback.as_ref().unwrap().at_end());
    for _ in 0..=HOLD_TICKS {
        app.on_tick();
        assert_eq!(app.playback.as_ref().unwrap().episode.index, 0);
    }
    app.on_tick();
    // The newest one wins; episode 10 was superseded before it was ever drawn.
    assert_eq!(app.playback.as_ref().unwrap().episode.index, 20);
}

#[test]
fn quit_keys() {
    for k in [
        key(KeyCode::Char('q')),
        key(KeyCode::Esc),
        KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL),
    ] {
        let mut app = App::training(info(), &["qtable"]);
        app.on_event(Event::Key(k));
        assert!(app.should_quit(), "{k:?}");
    }
    let mut app = App::training(info(), &["qtable"]);
    app.on_key(key(KeyCode::Char('c')));
    assert!(!app.should_quit(), "plain c is not Ctrl-C");
}

/// Events from a list: `None` is a tick without input.
struct Script(VecDeque<Option<Event>>);

impl EventSource for Script {
    fn next_event(&mut self, _: Duration) -> std::io::Result<Option<Event>> {
        // Running out of script quits, so a broken test cannot hang.
        Ok(self
            .0
            .pop_front()
            .unwrap_or(Some(Event::Key(key(KeyCode::Char('q'))))))
    }
}

#[test]
fn run_loop_draws_on_test_backend_and_quits_on_q() {
    let mut app = fed_app();
    let mut terminal = Terminal::new(TestBackend::new(100, 30)).unwrap();
    let mut script = Script(VecDeque::from([
        None,
        Some(Event::Key(key(KeyCode::Char('+')))),
        None,
        None,
        Some(Event::Key(key(KeyCode::Char('q')))),
        None,
    ]));
    run_app(&mut terminal, &mut app, &mut script, Duration::ZERO).unwrap();
    assert!(app.should_quit());
    assert_eq!(script.0.len(), 1, "stopped at the q");
    // Ticks: the first starts the playback, then 4 steps, then 8 and 8 after the `+`.
    assert_eq!(app.playback.as_ref().unwrap().frame_index(), 4 + 8 + 8);
    assert!(screen_text(terminal.backend().buffer()).contains("slow-3 │ slow regime"));
}

fn trainer(name: &'static str, settings: WorkerSettings) -> super::worker::TrainerHandle {
    spawn_trainer(TrainerSpec {
        name: name.into(),
        scenario: scenario(),
        learner: FakeLearner::boxed(name),
        seed: 3,
        command: "test".into(),
        settings,
    })
    .unwrap()
}

/// Ticks `app` until `done` or the deadline; fails the test on the deadline.
fn tick_until(app: &mut App, what: &str, mut done: impl FnMut(&App) -> bool) {
    let deadline = Instant::now() + Duration::from_secs(60);
    while !done(app) {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        app.on_tick();
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn save_key_writes_both_policies_that_load_back() {
    let dir = tempfile::tempdir().unwrap();
    let mut app = App::training(info(), &["qtable", "dqn"]).with_save_dir(dir.path());
    app.attach_trainers(vec![
        trainer("qtable", WorkerSettings::default()),
        trainer("dqn", WorkerSettings::default()),
    ]);
    tick_until(&mut app, "first episodes", |a| {
        a.learners
            .iter()
            .all(|l| l.live.is_some_and(|n| n.episodes > 0))
    });
    app.on_key(key(KeyCode::Char('s')));
    tick_until(&mut app, "the save report", |a| {
        a.status
            .as_ref()
            .is_some_and(|s| s.kind != StatusKind::Info)
    });
    let status = app.status.clone().unwrap();
    assert_eq!(status.kind, StatusKind::Success, "{}", status.text);
    for name in ["qtable", "dqn"] {
        let path = dir.path().join(format!("dashboard-slow-3-{name}-1.bin"));
        assert!(
            status.text.contains(&path.display().to_string()),
            "{}",
            status.text
        );
        let file = PolicyFile::load(&path).unwrap();
        assert_eq!(file.learner.as_str(), name);
        assert_eq!(file.facts, ScenarioFacts::of(&scenario()));
        assert_eq!(file.provenance.seed, 3);
        assert!(file.provenance.env_steps > 0);
        file.facts.check(&scenario(), "x").unwrap();
    }
    // A second save takes new names and leaves the first one's files as they were.
    let first = std::fs::read(dir.path().join("dashboard-slow-3-dqn-1.bin")).unwrap();
    app.on_key(key(KeyCode::Char('s')));
    tick_until(&mut app, "the second save report", |a| {
        a.status
            .as_ref()
            .is_some_and(|s| s.kind != StatusKind::Info)
    });
    let second = app.status.clone().unwrap().text;
    assert!(second.contains("dashboard-slow-3-dqn-2.bin"), "{second}");
    assert!(dir.path().join("dashboard-slow-3-qtable-2.bin").is_file());
    assert_eq!(
        std::fs::read(dir.path().join("dashboard-slow-3-dqn-1.bin")).unwrap(),
        first
    );
    assert_eq!(app.shutdown(), None);
}

#[test]
fn saves_go_beside_the_runs_never_into_the_shipped_policies() {
    let app = App::training(info(), &["qtable"]);
    assert_eq!(app.save_dir, std::path::Path::new("data/runs/dashboard"));
    // A recording whose name is taken gets the next free one.
    let dir = tempfile::tempdir().unwrap();
    let app = app.with_save_dir(dir.path());
    let first = app.episode_mcap_path("dqn", 4);
    assert_eq!(first, dir.path().join("dashboard-slow-3-dqn-ep4.mcap"));
    std::fs::write(&first, b"taken").unwrap();
    assert_eq!(
        app.episode_mcap_path("dqn", 4),
        dir.path().join("dashboard-slow-3-dqn-ep4-2.mcap")
    );
}

#[test]
fn save_failure_is_reported_in_the_status_line() {
    let dir = tempfile::tempdir().unwrap();
    // A file where the folder should be: creating the folder fails.
    let blocked = dir.path().join("not-a-dir");
    std::fs::write(&blocked, b"x").unwrap();
    let mut app = App::training(info(), &["qtable"]).with_save_dir(&blocked);
    app.attach_trainers(vec![trainer("qtable", WorkerSettings::default())]);
    app.on_key(key(KeyCode::Char('s')));
    tick_until(&mut app, "the save report", |a| {
        a.status
            .as_ref()
            .is_some_and(|s| s.kind != StatusKind::Info)
    });
    let status = app.status.clone().unwrap();
    assert_eq!(status.kind, StatusKind::Error);
    assert!(
        status.text.starts_with("save failed: cannot write policy"),
        "{}",
        status.text
    );
    app.shutdown();
}

#[test]
fn paused_workers_stop_training_and_resume() {
    let mut app = App::training(info(), &["qtable"]);
    app.attach_trainers(vec![trainer("qtable", WorkerSettings::default())]);
    tick_until(&mut app, "training", |a| {
        a.learners[0].live.is_some_and(|n| n.env_steps > 0)
    });
    app.on_key(key(KeyCode::Char('p')));
    // Let in-flight snapshots arrive, then nothing may move.
    std::thread::sleep(Duration::from_millis(200));
    app.on_tick();
    let frozen = app.learners[0].live.unwrap().env_steps;
    std::thread::sleep(Duration::from_millis(300));
    app.on_tick();
    assert_eq!(app.learners[0].live.unwrap().env_steps, frozen);
    assert!(
        app.learners[0].live.unwrap().paused,
        "the thread confirmed the pause"
    );
    app.on_key(key(KeyCode::Char('p')));
    tick_until(&mut app, "training to resume", |a| {
        a.learners[0].live.is_some_and(|n| n.env_steps > frozen)
    });
    app.shutdown();
}

#[test]
fn worker_never_waits_for_a_slow_ui_and_loses_no_episodes() {
    let settings = WorkerSettings {
        batch_steps: 64,
        record_every: 1,
        record_interval: Duration::ZERO,
        send_interval: Duration::ZERO,
        channel_capacity: 1,
    };
    let handle = trainer("qtable", settings);
    // The UI looks away: the channel fills at once, and training must go on regardless.
    std::thread::sleep(Duration::from_millis(300));
    let first = handle.snapshots.recv().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let mut episodes: Vec<u64> = first.finished.iter().map(|r| r.episode).collect();
    let mut last = first;
    while let Ok(s) = handle.snapshots.recv_timeout(Duration::from_millis(200)) {
        episodes.extend(s.finished.iter().map(|r| r.episode));
        last = s;
        if episodes.len() > 5 {
            break;
        }
    }
    assert!(
        last.env_steps > 64 * 4,
        "training advanced while nobody read: {} steps",
        last.env_steps
    );
    let expected: Vec<u64> = (0..episodes.len() as u64).collect();
    assert_eq!(
        episodes, expected,
        "every finished episode arrives, in order"
    );
    handle.send(Control::Quit);
}

#[test]
fn recorded_training_episode_ends_in_its_final_state() {
    let settings = WorkerSettings {
        record_every: 1,
        record_interval: Duration::ZERO,
        ..WorkerSettings::default()
    };
    let handle = trainer("qtable", settings);
    let deadline = Instant::now() + Duration::from_secs(60);
    let rec = loop {
        assert!(Instant::now() < deadline);
        let s = handle.snapshots.recv().unwrap();
        if let Some(r) = s.recording {
            let first = s.finished.iter().find(|f| f.episode == r.index).cloned();
            break (r, first);
        }
    };
    let (rec, record) = rec;
    assert_eq!(rec.frames[0].step, 0);
    let last = rec.last_frame().unwrap();
    assert_eq!(
        rec.frames.len(),
        last.step as usize + 1,
        "one frame per step, and the start"
    );
    if let Some(r) = record {
        assert_eq!(r.length, last.step);
        if rec.outcome == Outcome::Captured {
            // The final frame is the capture itself, not the next episode's start.
            assert!(
                last.nearest_distance() < 300.0,
                "{}",
                last.nearest_distance()
            );
        }
    }
}

#[test]
fn phase_switch_shows_in_the_status_line() {
    let mut app = App::training(info(), &["qtable", "dqn"]);
    let mut s = snapshot(vec![record(0, 1.0, "escaped", None)], None);
    s.switches.push(PhaseSwitch {
        episode: 57,
        completion_rate: 0.52,
        reason: "rolling completion 0.52 >= 0.50".into(),
    });
    app.apply_snapshot(1, s);
    assert_eq!(
        app.status.as_ref().unwrap().text,
        "dqn: reward schedule switched to sparse after 57 episodes (rolling completion 0.52 >= 0.50)"
    );
}

#[test]
fn replay_of_a_baseline_counts_outcomes_as_they_are_drawn() {
    let s = scenario();
    let agent = crate::agents::baseline("flee", &s).unwrap();
    let mut app = App::replay(ScenarioInfo::from(&s), "flee");
    app.attach_replay(spawn_replay("flee".into(), &s, agent, 0).unwrap());
    for _ in 0..20 {
        app.on_key(key(KeyCode::Char('+')));
    }
    tick_until(&mut app, "two replayed episodes", |a| {
        a.replay.episodes >= 2
    });
    let r = &app.replay;
    assert_eq!(r.escaped + r.captured + r.timeout, r.episodes);
    assert_eq!(r.lines[0].index, 1, "newest first");
    assert_eq!(r.lines[1].index, 0);
    let mut terminal = Terminal::new(TestBackend::new(120, 40)).unwrap();
    terminal.draw(|f| f.render_widget(&app, f.area())).unwrap();
    let text = screen_text(terminal.backend().buffer());
    for expected in [
        "replay flee",
        "Replay · flee",
        "episodes      2",
        "Episodes, newest first",
        "outcome",
    ] {
        assert!(text.contains(expected), "missing {expected:?} in\n{text}");
    }
    assert!(!text.contains("tab"), "no learner to switch in a replay");
    app.on_key(key(KeyCode::Char('s')));
    assert_eq!(
        app.status.as_ref().unwrap().text,
        "a replay has nothing to save"
    );
    assert_eq!(app.shutdown(), None);
}

#[test]
fn live_numbers_come_from_the_latest_snapshot() {
    let mut app = App::training(info(), &["qtable"]);
    app.apply_snapshot(
        0,
        snapshot(vec![record(0, 1.0, "captured", None)], Some(0.5)),
    );
    let mut later = snapshot(Vec::new(), Some(0.75));
    later.env_steps = 200_000;
    app.apply_snapshot(0, later);
    let live: LiveNumbers = app.learners[0].live.unwrap();
    assert_eq!(live.env_steps, 200_000);
    assert_eq!(live.stats.coverage, Some(0.75));
    // Charts keep the earlier episode, at the env step it ended on.
    assert_eq!(app.learners[0].returns.points(), vec![(100.0, 1.0)]);
}

#[test]
fn a_panicking_training_thread_stops_the_dashboard_with_its_message() {
    let mut app = App::training(info(), &["broken"]);
    app.attach_trainers(vec![trainer("broken", WorkerSettings::default())]);
    tick_until(&mut app, "the dashboard to stop", App::should_quit);
    let failure = app.shutdown().expect("a failure");
    assert!(
        failure.starts_with("the broken training thread panicked: broken learner gave up"),
        "{failure}"
    );
}

#[test]
fn m_writes_the_episode_on_screen_as_a_ros2_bag() {
    let dir = tempfile::tempdir().unwrap();
    let mut app = App::training(info(), &["qtable", "dqn"])
        .with_save_dir(dir.path())
        .with_scenario(&scenario());
    app.on_event(Event::Key(KeyEvent::from(KeyCode::Char('m'))));
    assert!(app.status.as_ref().unwrap().text.contains("no episode"));
    app.apply_snapshot(
        0,
        with_recording(recording("qtable", 12, 30, Outcome::Captured)),
    );
    app.on_tick();
    // The free name before `m` takes it.
    let path = app.episode_mcap_path("qtable", 12);
    app.on_event(Event::Key(KeyEvent::from(KeyCode::Char('m'))));
    let status = app.status.clone().unwrap();
    assert_eq!(status.kind, StatusKind::Success, "{}", status.text);
    let buf = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&buf).unwrap().unwrap();
    let stats = summary.stats.unwrap();
    let odom = summary
        .channels
        .values()
        .find(|c| c.topic == "/evader/odom")
        .unwrap()
        .id;
    // One odometry message per frame: the start state and 30 steps.
    assert_eq!(stats.channel_message_counts[&odom], 31);
    assert!(!summary.channels.values().any(|c| c.topic == "/reward"
        && stats
            .channel_message_counts
            .get(&c.id)
            .copied()
            .unwrap_or(0)
            > 0));
}
