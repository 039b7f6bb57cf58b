//! The shipped policies (`policies/*.bin` of the repository) by name, from any directory.
//!
//! The folder is the repository's `policies/` as this build saw it at compile time
//! (`CARGO_MANIFEST_DIR`), unless the environment variable [`POLICIES_ENV`] names another: an
//! installed binary whose source tree moved, or a copy of the policies elsewhere, keeps working
//! (docs/experiments.md).

use std::path::{Path, PathBuf};

/// The environment variable that overrides where shipped policies are looked up.
pub const POLICIES_ENV: &str = "EVASION_POLICIES";

/// The folder shipped policies are looked up in.
pub fn policies_dir() -> PathBuf {
    match std::env::var_os(POLICIES_ENV) {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => Path::new(env!("CARGO_MANIFEST_DIR")).join("policies"),
    }
}

/// The path of the shipped policy `name` (`slow-3-dqn`, or `slow-3-dqn.bin`), if there is one.
/// A name with a path separator is a path, never a shipped name.
pub fn shipped_path(name: &str) -> Option<PathBuf> {
    if name.is_empty() || name.contains(['/', '\\']) {
        return None;
    }
    let file = if name.ends_with(".bin") {
        name.to_string()
    } else {
        format!("{name}.bin")
    };
    let path = policies_dir().join(file);
    path.is_file().then_some(path)
}

/// The names of the shipped policies, sorted (empty if the folder cannot be read).
pub fn shipped_names() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(policies_dir())
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.strip_suffix(".bin").map(str::to_string)
        })
        .collect();
    names.sort();
    names
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shipped_name_resolves_with_or_without_its_extension_and_a_path_never_does() {
        let dqn = shipped_path("slow-3-dqn").expect("the repository ships slow-3-dqn");
        assert!(
            dqn.ends_with("policies/slow-3-dqn.bin"),
            "{}",
            dqn.display()
        );
        assert_eq!(shipped_path("slow-3-dqn.bin"), Some(dqn));
        assert_eq!(shipped_path("policies/slow-3-dqn"), None);
        assert_eq!(shipped_path("no-such-policy"), None);
        assert!(shipped_names().contains(&"slow-3-pqn".to_string()));
    }
}
