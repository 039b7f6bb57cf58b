//! The Python package (python/) from Python: builds the extension with cargo beside the package's
//! Python files, and in the light pinned virtualenv of `scripts/py-binding-env.sh`
//! (python/requirements-test.txt, cached outside the checkout; created from PyPI on first use)
//! runs `python/tests` with pytest, which checks
//! the Gymnasium env (`check_env` on every scenario and render mode), the vector env, the
//! PettingZoo env (`parallel_api_test`, `parallel_seed_test`), episodes against `evasion
//! rollout`, and `Policy.act` against `evasion eval`.
//!
//! Two more runs need large venvs of their own and are optional: the Stable-Baselines3 smoke run
//! (`-m sb3`, python/requirements-sb3.txt: torch, several GB) and the benchmark's peer
//! (`-m peers`, python/requirements-peers.txt: MPE2). They run in CI (`CI=true`) and with
//! `EVASION_FULL_TESTS=1`, and fail there if they cannot; otherwise each prints how to opt in.
//!
//! Without python3 every test is skipped with a message, except in CI, where it fails.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn in_ci() -> bool {
    std::env::var("CI").as_deref() == Ok("true")
}

/// The optional runs are asked for: CI, or a developer's `EVASION_FULL_TESTS=1`.
fn full_tests() -> bool {
    in_ci() || std::env::var("EVASION_FULL_TESTS").as_deref() == Ok("1")
}

/// A line on the terminal even when the test passes: the test harness captures `println!` of a
/// passing test, not a direct write to stderr.
fn say(line: &str) {
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// True when python3 with venv is there; otherwise skips (with `what` in the message), or fails
/// in CI.
fn python_available(what: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import venv, ensurepip"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        let msg = format!("{what} needs python3 with venv");
        assert!(!in_ci(), "{msg} (CI must install it)");
        say(&format!("SKIPPED: {msg}"));
    }
    ok
}

/// The venv of `scripts/py-binding-env.sh SET`, made on first use.
fn venv(set: &str) -> PathBuf {
    let made = Command::new("bash")
        .arg(root().join("scripts/py-binding-env.sh"))
        .arg(set)
        .output()
        .expect("run scripts/py-binding-env.sh");
    assert!(
        made.status.success(),
        "scripts/py-binding-env.sh {set} could not create the venv (PyPI access needed):\n{}",
        String::from_utf8_lossy(&made.stderr)
    );
    PathBuf::from(String::from_utf8(made.stdout).unwrap().trim())
}

fn path_with(venv: &Path) -> String {
    format!(
        "{}:{}",
        venv.join("bin").display(),
        std::env::var("PATH").unwrap_or_default()
    )
}

/// The light venv, with the extension built once per test binary into python/evasion/, where
/// every venv imports it from (PYTHONPATH). The extension is built by cargo in this workspace's
/// target directory in one invocation with the engine's own tests, so the dependencies are
/// resolved with the features `cargo test` compiled them with (the root's dev-dependencies on
/// pyo3 and numpy put the binding's into that build) and nothing is compiled twice; the file
/// goes where pyproject.toml's `module-name` says, named as maturin names an abi3 module.
fn light_venv_with_extension() -> &'static Path {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT.get_or_init(|| {
        let venv = venv("test");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let built = Command::new(cargo)
            .args([
                "build",
                "--quiet",
                "--message-format=json-render-diagnostics",
            ])
            .args(["-p", "evasion", "--lib", "--tests", "-p", "evasion-python"])
            .current_dir(root())
            .output()
            .expect("run cargo build");
        assert!(
            built.status.success(),
            "cargo build of the Python extension failed:\n{}",
            String::from_utf8_lossy(&built.stderr)
        );
        let library = extension_artifact(&String::from_utf8_lossy(&built.stdout));
        let target = root().join("python").join(extension_file_name());
        // Copied beside and renamed over: a reader never sees half a module.
        let part = target.with_extension("so.part");
        std::fs::copy(&library, &part).expect("copy the extension into python/evasion");
        std::fs::rename(&part, &target).expect("put the extension in place");
        venv
    })
}

/// The cdylib of `evasion-python` among cargo's JSON messages.
fn extension_artifact(messages: &str) -> PathBuf {
    messages
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|m| {
            m["reason"] == "compiler-artifact"
                && m["target"]["kind"]
                    .as_array()
                    .is_some_and(|k| k.iter().any(|k| k == "cdylib"))
        })
        .find_map(|m| m["filenames"][0].as_str().map(PathBuf::from))
        .expect("cargo reported the extension's cdylib")
}

/// `evasion/_core.abi3.so` from pyproject.toml's `module-name = "evasion._core"`: the file maturin
/// writes for an abi3 module on Linux.
fn extension_file_name() -> PathBuf {
    let pyproject = std::fs::read_to_string(root().join("python/pyproject.toml")).unwrap();
    let module = pyproject
        .lines()
        .find_map(|l| l.strip_prefix("module-name = "))
        .expect("pyproject.toml names the module")
        .trim()
        .trim_matches('"');
    let mut path: PathBuf = module.split('.').collect();
    path.set_extension("abi3.so");
    path
}

/// Runs pytest on python/tests with the tests `marker` selects, in `venv`; every selected test
/// must run and pass.
fn pytest(venv: &Path, marker: &str) {
    let out = Command::new(venv.join("bin/python"))
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", marker])
        .arg("python/tests")
        .current_dir(root())
        .env("EVASION_BIN", env!("CARGO_BIN_EXE_evasion"))
        .env("PATH", path_with(venv))
        .env("PYTHONPATH", root().join("python"))
        .output()
        .expect("run pytest");
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}");
    assert!(
        out.status.success(),
        "pytest -m '{marker}' failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = stdout.lines().last().unwrap_or_default();
    assert!(
        summary.contains(" passed") && !summary.contains("skipped") && !summary.contains("failed"),
        "every selected Python test ran and passed: {summary}"
    );
}

#[test]
fn python_package_passes_its_pytest_suite() {
    if !python_available("python_package_passes_its_pytest_suite") {
        return;
    }
    pytest(light_venv_with_extension(), "not sb3 and not peers");
}

/// An optional run: `marker`'s tests in the venv of `set`, or a line saying how to opt in.
fn optional_run(name: &str, set: &str, marker: &str, what: &str) {
    if !full_tests() {
        say(&format!(
            "SKIPPED {name}: {what}; run it with EVASION_FULL_TESTS=1 cargo test --test it python_binding::"
        ));
        return;
    }
    if !python_available(name) {
        return;
    }
    light_venv_with_extension();
    pytest(&venv(set), marker);
}

#[test]
fn stable_baselines3_trains_on_the_env() {
    optional_run(
        "stable_baselines3_trains_on_the_env",
        "sb3",
        "sb3",
        "the Stable-Baselines3 smoke run needs torch (a venv of several GB)",
    );
}

#[test]
fn benchmark_peer_runs() {
    optional_run(
        "benchmark_peer_runs",
        "peers",
        "peers",
        "the benchmark's peer MPE2 needs a venv of its own",
    );
}

/// The root's dev-dependencies on pyo3 and numpy are the extension's own, line for line: with
/// another version or feature the two builds would resolve differently and the extension's would
/// compile the shared dependencies again (see [`light_venv_with_extension`]).
#[test]
fn the_test_build_asks_for_the_extensions_dependencies_as_the_extension_does() {
    let line_of = |manifest: &str, name: &str| {
        let text = std::fs::read_to_string(root().join(manifest)).unwrap();
        text.lines()
            .find(|l| l.starts_with(&format!("{name} = ")))
            .unwrap_or_else(|| panic!("{manifest} has no `{name} = ` line"))
            .to_string()
    };
    for name in ["pyo3", "numpy"] {
        assert_eq!(
            line_of("Cargo.toml", name),
            line_of("python/Cargo.toml", name),
            "{name} in Cargo.toml's dev-dependencies and python/Cargo.toml"
        );
    }
}
