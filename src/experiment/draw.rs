//! `evasion draw`: an episode's trajectory CSV (from `rollout --out` or `eval --record`, with its
//! `.meta.json` sidecar) drawn as a picture, and as an animation on request
//! ([`crate::analysis::report::episode_picture`]).

use super::rollout::meta_path;
use super::ExperimentError;
use crate::analysis::report::{episode_animation, episode_picture, EpisodePicture};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The part of the sidecar ([`super::rollout::RolloutMeta`]) a picture needs.
#[derive(Debug, Deserialize)]
struct SidecarView {
    scenario: String,
    evader: String,
    seed: u64,
    #[serde(rename = "L")]
    half_width: f64,
    dt: f64,
    #[serde(rename = "c")]
    capture_radius: f64,
    outcome: String,
    survival_s: f64,
}

/// Reads the trajectory at `csv` and its sidecar into what the picture shows.
pub fn read_episode(csv: &Path) -> Result<EpisodePicture, ExperimentError> {
    let bad = |path: &Path, message: String| ExperimentError::BadRunFile {
        path: path.display().to_string(),
        message,
    };
    let meta_file = meta_path(csv);
    let meta_text = std::fs::read_to_string(&meta_file).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            bad(
                &meta_file,
                "missing: a trajectory is drawn with its sidecar (rollout --out and eval --record write both)".into(),
            )
        } else {
            ExperimentError::io(&meta_file, e)
        }
    })?;
    let meta: SidecarView = serde_json::from_str(&meta_text)
        .map_err(|e| bad(&meta_file, format!("not an episode sidecar: {e}")))?;
    let mut reader = csv::Reader::from_path(csv).map_err(|e| match e.into_kind() {
        csv::ErrorKind::Io(io) => ExperimentError::io(csv, io),
        other => bad(csv, format!("{other:?}")),
    })?;
    let headers = reader
        .headers()
        .map_err(|e| bad(csv, e.to_string()))?
        .clone();
    let column = |name: &str| headers.iter().position(|h| h == name);
    let evader = match (column("evader_x"), column("evader_y")) {
        (Some(x), Some(y)) => (x, y),
        _ => {
            return Err(bad(
                csv,
                "not an episode trajectory (no evader_x, evader_y columns)".into(),
            ))
        }
    };
    let pursuers: Vec<(usize, usize)> = (1..)
        .map_while(|i| Some((column(&format!("p{i}_x"))?, column(&format!("p{i}_y"))?)))
        .collect();
    let mut picture = EpisodePicture {
        title: format!(
            "{} on {}, seed {}: {} after {:.0} s",
            meta.evader, meta.scenario, meta.seed, meta.outcome, meta.survival_s
        ),
        half_width: meta.half_width,
        capture_radius: meta.capture_radius,
        dt: meta.dt,
        evader: Vec::new(),
        pursuers: vec![Vec::new(); pursuers.len()],
    };
    for (row, record) in reader.records().enumerate() {
        let record = record.map_err(|e| bad(csv, e.to_string()))?;
        let at = |(x, y): (usize, usize)| -> Result<(f64, f64), ExperimentError> {
            let number = |i: usize| {
                record
                    .get(i)
                    .and_then(|v| v.parse::<f64>().ok())
                    .ok_or_else(|| {
                        bad(
                            csv,
                            format!("row {}: column {} is not a number", row + 2, &headers[i]),
                        )
                    })
            };
            Ok((number(x)?, number(y)?))
        };
        picture.evader.push(at(evader)?);
        for (path, &columns) in picture.pursuers.iter_mut().zip(&pursuers) {
            path.push(at(columns)?);
        }
    }
    if picture.evader.is_empty() {
        return Err(bad(csv, "holds no state".into()));
    }
    Ok(picture)
}

/// The trajectories `target` names: the CSV itself, or every `episode_<i>.csv` of an
/// `eval --record` folder in episode order.
pub fn episodes_in(target: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    if !target.is_dir() {
        if !target.exists() {
            return Err(ExperimentError::BadRunFile {
                path: target.display().to_string(),
                message: "no such file (draw takes a CSV that rollout --out or eval --record wrote, or an eval --record folder)".into(),
            });
        }
        return Ok(vec![target.to_path_buf()]);
    }
    let entries = std::fs::read_dir(target).map_err(|e| ExperimentError::io(target, e))?;
    let mut numbered: Vec<(u64, PathBuf)> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?;
            let i = name.strip_prefix("episode_")?.strip_suffix(".csv")?;
            Some((i.parse().ok()?, p.clone()))
        })
        .collect();
    if numbered.is_empty() {
        return Err(ExperimentError::BadRunFile {
            path: target.display().to_string(),
            message: "holds no episode_<i>.csv (write some with eval --record DIR)".into(),
        });
    }
    numbered.sort();
    Ok(numbered.into_iter().map(|(_, p)| p).collect())
}

/// Draws the episode at `csv` as `STEM.svg` and `STEM.png`, and with `animate` `STEM.gif`
/// too; `stem` defaults to the CSV's path without `.csv`. Returns the files written.
pub fn draw_episode(
    csv: &Path,
    stem: Option<&Path>,
    animate: bool,
) -> Result<Vec<PathBuf>, ExperimentError> {
    let picture = read_episode(csv)?;
    let stem = stem.map_or_else(|| csv.with_extension(""), Path::to_path_buf);
    episode_picture(&stem, &picture)?;
    let mut written: Vec<PathBuf> = ["svg", "png"]
        .iter()
        .map(|e| PathBuf::from(format!("{}.{e}", stem.display())))
        .collect();
    if animate {
        written.push(episode_animation(&stem, &picture)?);
    }
    Ok(written)
}
