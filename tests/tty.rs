//! The dashboard as a user meets it: the real binary in a pseudo-terminal (tmux), and without one.
//!
//! The tmux tests run on a private tmux server (`-L`, no config file) so they never touch a
//! user's sessions; they are skipped, saying so, where tmux is not installed (`.ci/run` installs
//! it).
//!
//! Its own test binary, so these timing-sensitive checks run alone and not beside the CPU-heavy
//! integration tests of `tests/it/` (docs/reliability.md, Signals).

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_evasion");

#[test]
fn without_a_terminal_the_dashboard_exits_2_with_one_line() {
    for args in [&[][..], &["watch"][..], &["watch", "--policy", "flee"][..]] {
        // `output()` pipes stdout, so it is not a TTY.
        let out = Command::new(BIN).args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "evasion {args:?}");
        assert!(out.stdout.is_empty(), "nothing on stdout");
        let stderr = String::from_utf8(out.stderr).unwrap();
        assert_eq!(stderr.lines().count(), 1, "one line: {stderr:?}");
        assert!(stderr.contains("needs an interactive terminal"), "{stderr}");
        assert!(stderr.contains("evasion train"), "{stderr}");
    }
}

#[test]
fn bad_watch_input_is_named_before_the_terminal_check() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.bin");
    let out = Command::new(BIN)
        .args(["watch", "--policy", missing.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains(&format!("policy file {} does not exist", missing.display())),
        "{stderr}"
    );
    let out = Command::new(BIN)
        .args(["watch", "--scenario", "nope"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown scenario `nope`"));
}

/// A tmux server of its own, killed on drop.
struct Tmux {
    socket: String,
}

impl Tmux {
    /// `None` (and a note on stderr) where tmux is not installed.
    fn start(test: &str) -> Option<Tmux> {
        if Command::new("tmux").arg("-V").output().is_err() {
            // CI installs tmux, so there a missing one is a failure, not a skip.
            assert!(
                std::env::var("CI").as_deref() != Ok("true"),
                "{test}: tmux is not installed (CI=true)"
            );
            eprintln!("skipping {test}: tmux is not installed");
            return None;
        }
        Some(Tmux {
            socket: format!("evasion-test-{}-{test}", std::process::id()),
        })
    }

    fn run(&self, args: &[&str]) -> Output {
        Command::new("tmux")
            .args(["-L", &self.socket, "-f", "/dev/null"])
            .args(args)
            .output()
            .unwrap()
    }

    /// Starts `command` (run by sh) in a 120x40 window in `dir`. After it exits the shell prints
    /// its exit status and whether the terminal is back in canonical (cooked) mode, then waits,
    /// so the pane can still be read.
    fn launch(&self, dir: &Path, command: &str) {
        let script = format!(
            "{command}; echo EXIT=$?; stty -a | tr ' ;' '\\n\\n' | grep -x -e icanon -e -icanon; sleep 120"
        );
        let out = self.run(&[
            "new-session",
            "-d",
            "-s",
            "main",
            "-x",
            "120",
            "-y",
            "40",
            "-c",
            dir.to_str().unwrap(),
            &script,
        ]);
        assert!(
            out.status.success(),
            "tmux: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }

    fn screen(&self) -> String {
        String::from_utf8(self.run(&["capture-pane", "-p", "-t", "main"]).stdout).unwrap()
    }

    fn keys(&self, keys: &[&str]) {
        let mut args = vec!["send-keys", "-t", "main"];
        args.extend_from_slice(keys);
        assert!(self.run(&args).status.success());
    }

    fn alternate_screen_on(&self) -> bool {
        let out = self.run(&["display-message", "-p", "-t", "main", "#{alternate_on}"]);
        String::from_utf8_lossy(&out.stdout).trim() == "1"
    }

    /// Polls the screen until it contains every one of `texts`.
    fn wait_for(&self, texts: &[&str], timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let screen = self.screen();
            if texts.iter().all(|t| screen.contains(t)) {
                return screen;
            }
            assert!(
                Instant::now() < deadline,
                "timed out waiting for {texts:?}; screen:\n{screen}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.run(&["kill-server"]);
    }
}

/// After the dashboard quit: exit status 0, the alternate screen left, cooked mode back.
fn assert_clean_exit(tmux: &Tmux) -> String {
    assert_exit(tmux, 0)
}

/// After the dashboard stopped: exit status `code`, the alternate screen left, cooked mode back;
/// returns the screen.
fn assert_exit(tmux: &Tmux, code: i32) -> String {
    // The shell prints the mode last, so once it shows everything else has run.
    let screen = tmux.wait_for(&["EXIT=", "icanon"], Duration::from_secs(60));
    assert!(
        screen.contains(&format!("EXIT={code}")),
        "exit status; screen:\n{screen}"
    );
    let mode = screen
        .lines()
        .map(str::trim)
        .find(|l| l.ends_with("icanon"));
    assert_eq!(
        mode,
        Some("icanon"),
        "terminal left in raw mode; screen:\n{screen}"
    );
    assert!(!tmux.alternate_screen_on(), "still on the alternate screen");
    assert!(
        !screen.contains("Learners") && !screen.contains("Arena"),
        "dashboard left on screen:\n{screen}"
    );
    screen
}

#[test]
fn dashboard_opens_resizes_and_quits_cleanly_in_a_terminal() {
    let Some(tmux) = Tmux::start("dash") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    tmux.launch(dir.path(), BIN);
    // Startup builds both learners; a debug build is slow, hence the generous timeout.
    let screen = tmux.wait_for(
        &[
            "evasion",
            "scenario slow-3",
            "Learners",
            "qtable",
            "dqn",
            "q quit",
        ],
        Duration::from_secs(120),
    );
    assert!(
        tmux.alternate_screen_on(),
        "the dashboard draws on the alternate screen"
    );
    // Training runs: some episodes get done and drawn.
    tmux.wait_for(&["training episode"], Duration::from_secs(120));
    assert!(
        screen.lines().count() >= 39,
        "fills the 40-row window:\n{screen}"
    );

    assert!(tmux
        .run(&["resize-window", "-t", "main", "-x", "60", "-y", "20"])
        .status
        .success());
    tmux.wait_for(
        &["Terminal too small", "need 80x24, have 60x20"],
        Duration::from_secs(10),
    );
    assert!(tmux
        .run(&["resize-window", "-t", "main", "-x", "120", "-y", "40"])
        .status
        .success());
    tmux.wait_for(
        &["Learners", "qtable return", "dqn success"],
        Duration::from_secs(10),
    );

    tmux.keys(&["q"]);
    assert_clean_exit(&tmux);
}

#[test]
fn replay_quits_cleanly_on_ctrl_c() {
    let Some(tmux) = Tmux::start("replay") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    tmux.launch(
        dir.path(),
        &format!("{BIN} watch --policy flee --scenario slow-3"),
    );
    tmux.wait_for(
        &["replay flee", "Replay · flee", "Episodes, newest first"],
        Duration::from_secs(60),
    );
    // In raw mode Ctrl-C is a key press, which the dashboard treats as quit.
    tmux.keys(&["C-c"]);
    assert_clean_exit(&tmux);
}

/// Starts the training dashboard in `tmux` with `env` (`VAR=value ...`, may be empty), its PID
/// written to `dir/pid`, and waits until it trains.
fn launch_training(tmux: &Tmux, dir: &Path, env: &str) {
    tmux.launch(dir, &format!("sh -c 'echo $$ > pid; exec env {env} {BIN}'"));
    tmux.wait_for(&["Learners", "training episode"], Duration::from_secs(120));
}

fn signal_dashboard(tmux: &Tmux, signal: &str) {
    let dir = tempfile::tempdir().unwrap();
    launch_training(tmux, dir.path(), "");
    let pid = std::fs::read_to_string(dir.path().join("pid")).unwrap();
    let status = Command::new("kill")
        .args([format!("-{signal}"), pid.trim().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let screen = assert_exit(tmux, 1);
    assert!(
        screen.contains("error: the dashboard was stopped by a signal"),
        "SIG{signal}; screen:\n{screen}"
    );
}

#[test]
fn sigterm_restores_the_terminal() {
    let Some(tmux) = Tmux::start("sigterm") else {
        return;
    };
    signal_dashboard(&tmux, "TERM");
}

#[test]
fn sighup_restores_the_terminal() {
    let Some(tmux) = Tmux::start("sighup") else {
        return;
    };
    signal_dashboard(&tmux, "HUP");
}

#[test]
fn a_panicking_worker_thread_restores_the_terminal_and_prints_the_error() {
    let Some(tmux) = Tmux::start("panic") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    // The debug build's fault hook (src/dashboard/worker.rs): the DQN thread panics after its
    // third episode.
    tmux.launch(dir.path(), &format!("EVASION_FAULT_PANIC=dqn:3 {BIN}"));
    let screen = assert_exit(&tmux, 1);
    assert!(
        screen.contains("error: the dqn training thread panicked: injected fault"),
        "screen:\n{screen}"
    );
}

/// `s` from a folder that holds a `policies/` (as the repository root does) saves beside the
/// runs, says where on screen, and leaves `policies/` as it was.
#[test]
fn the_save_key_leaves_the_shipped_policies_alone() {
    let Some(tmux) = Tmux::start("save") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let policies = dir.path().join("policies");
    std::fs::create_dir(&policies).unwrap();
    std::fs::write(policies.join("slow-3-dqn.bin"), b"shipped").unwrap();
    launch_training(&tmux, dir.path(), "");
    tmux.keys(&["s"]);
    tmux.wait_for(
        &["saved data/runs/dashboard/dashboard-slow-3-qtable-1.bin"],
        Duration::from_secs(60),
    );
    tmux.keys(&["q"]);
    assert_clean_exit(&tmux);
    let entries: Vec<_> = std::fs::read_dir(&policies).unwrap().collect();
    assert_eq!(entries.len(), 1, "policies/ holds only what it held");
    assert_eq!(
        std::fs::read(policies.join("slow-3-dqn.bin")).unwrap(),
        b"shipped"
    );
    for name in ["qtable", "dqn", "pqn"] {
        let saved = dir
            .path()
            .join(format!("data/runs/dashboard/dashboard-slow-3-{name}-1.bin"));
        assert!(saved.is_file(), "{} is missing", saved.display());
    }
}

/// `eval` shows its episodes on a terminal (the planner's take seconds each) and nothing on a
/// pipe.
#[test]
fn eval_shows_a_bar_on_a_terminal_and_stays_quiet_on_a_pipe() {
    let piped = Command::new(BIN)
        .args(["eval", "--policy", "flee", "--episodes", "3"])
        .output()
        .unwrap();
    assert!(piped.status.success());
    assert!(
        piped.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&piped.stderr)
    );
    let Some(tmux) = Tmux::start("eval-bar") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    tmux.launch(
        dir.path(),
        &format!("{BIN} eval --policy planner --episodes 6"),
    );
    tmux.wait_for(
        &["planner on slow-3 [", "/6 episodes, ", "episodes/s, ETA"],
        Duration::from_secs(120),
    );
    let screen = tmux.wait_for(&["EXIT=0"], Duration::from_secs(600));
    assert!(
        screen.contains("planner on slow-3: 6 held-out episodes"),
        "{screen}"
    );
}
