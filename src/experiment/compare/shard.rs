//! `--shard I/K`: the part of the grid one process owns, and `shards.json`, the number of parts an
//! output folder is split into (`docs/experiments.md`, "Running on a cluster").

use super::super::ExperimentError;
use crate::persist::atomic::write_new;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Part `index` (0-based, as Slurm's `SLURM_ARRAY_TASK_ID`) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Shard, String> {
        let bad = || format!("expected I/K with 0 <= I < K (for example 0/4), got `{s}`");
        let (i, k) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = k.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The file that fixes how many shards an output folder is split into.
pub(super) const SHARDS_FILE: &str = "shards.json";

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ShardsRecord {
    shards: usize,
}

/// The shard count recorded in `out`, if any.
pub(super) fn recorded_count(out: &Path) -> Result<Option<usize>, ExperimentError> {
    let path = out.join(SHARDS_FILE);
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            let bad = |message: String| ExperimentError::BadRunFile {
                path: path.display().to_string(),
                message,
            };
            let record: ShardsRecord =
                serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
            // A folder split into no parts would give its runs no owner.
            if record.shards == 0 {
                return Err(bad("shards must be >= 1, got 0".into()));
            }
            Ok(Some(record.shards))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(ExperimentError::io(&path, e)),
    }
}

/// Records that `out` is split into `count` shards. The first process to get there writes the
/// file (created once, never replaced: no two shards write it); every later one must agree, since
/// two splits of one grid would give a run two owners.
pub(super) fn record_count(
    out: &Path,
    count: usize,
    flag: &'static str,
) -> Result<(), ExperimentError> {
    let path = out.join(SHARDS_FILE);
    let json = serde_json::to_string(&ShardsRecord { shards: count }).expect("serializes");
    write_new(&path, json.as_bytes()).map_err(|e| ExperimentError::io(&path, e))?;
    match recorded_count(out)? {
        Some(k) if k == count => Ok(()),
        Some(k) => Err(ExperimentError::Invalid {
            key: flag,
            message: format!(
                "does not fit {}: it is split into {k} shards ({SHARDS_FILE}), not {count}; \
                 use K = {k} or another --out",
                out.display()
            ),
        }),
        None => Err(ExperimentError::io(
            &path,
            std::io::Error::other("vanished right after it was written"),
        )),
    }
}
