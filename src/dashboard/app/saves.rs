//! Where the dashboard's `s` and `m` write: names that never replace an earlier save, in a
//! folder beside the runs (docs/dashboard.md).

use super::App;
use std::path::PathBuf;

/// Where `s` and `m` save unless `watch --save-dir` names another folder: beside the runs
/// `evasion train` makes, never into the shipped `policies/`.
pub const DEFAULT_SAVE_DIR: &str = "data/runs/dashboard";

impl App {
    /// Where the last `s` saved learner `name`'s policy:
    /// `<save_dir>/dashboard-<scenario>-<name>-<number>.bin`.
    pub fn save_path(&self, name: &str) -> PathBuf {
        self.numbered_save_path(name, self.save_number)
    }

    fn numbered_save_path(&self, name: &str, number: u64) -> PathBuf {
        // A scenario name could come from a user's file; keep the file name tame.
        let scenario: String = self
            .info
            .name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        self.save_dir
            .join(format!("dashboard-{scenario}-{name}-{number}.bin"))
    }

    /// The first number above the last save's that no learner's file has yet.
    pub(super) fn next_save_number(&self) -> u64 {
        (self.save_number + 1..)
            .find(|&n| {
                self.trainers
                    .iter()
                    .all(|t| !self.numbered_save_path(&t.name, n).exists())
            })
            .expect("some number is free")
    }

    /// Where `m` writes the episode on screen:
    /// `<save_dir>/dashboard-<scenario>-<source>-ep<index>.mcap`.
    /// (`-2`, `-3`, .. before `.mcap` when that file exists: a recording is never replaced).
    pub fn episode_mcap_path(&self, source: &str, index: u64) -> PathBuf {
        let stem = format!("dashboard-{}-{source}-ep{index}", self.info.name);
        std::iter::once(self.save_dir.join(format!("{stem}.mcap")))
            .chain((2..).map(|n| self.save_dir.join(format!("{stem}-{n}.mcap"))))
            .find(|p| !p.exists())
            .expect("some name is free")
    }
}
