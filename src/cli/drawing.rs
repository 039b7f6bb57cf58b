//! `evasion draw`: episodes as pictures (and animations) for papers and slides.

use crate::experiment::{draw, progress};
use anyhow::{bail, Result};
use indicatif::ProgressBar;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct DrawArgs {
    /// An episode's trajectory CSV (rollout --out, eval --record; its .meta.json beside it), or
    /// an eval --record folder, whose every episode is drawn beside its CSV.
    #[arg(value_name = "FILE.csv|DIR")]
    pub episodes: PathBuf,
    /// Path stem of the pictures of one episode: STEM.svg, STEM.png (and STEM.gif) [default: the
    /// CSV's path without .csv].
    #[arg(long, value_name = "STEM")]
    pub out: Option<PathBuf>,
    /// Also write the episode as an animated GIF (at most 150 frames, at the episode's pace).
    #[arg(long)]
    pub gif: bool,
}

pub fn run(args: DrawArgs) -> Result<()> {
    let episodes = draw::episodes_in(&args.episodes)?;
    if args.out.is_some() && args.episodes.is_dir() {
        bail!(
            "--out names the pictures of one episode; {} is a folder, whose episodes are drawn beside their CSVs",
            args.episodes.display()
        );
    }
    // An animation takes seconds an episode: show how far a folder has got.
    let bar = if episodes.len() > 1 || args.gif {
        progress::count_bar("draw", episodes.len() as u64, "episodes")
    } else {
        ProgressBar::hidden()
    };
    for csv in &episodes {
        let written = draw::draw_episode(csv, args.out.as_deref(), args.gif)?;
        let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
        let line = format!("wrote {}", names.join(", "));
        if bar.is_hidden() {
            println!("{line}");
        } else {
            bar.println(line);
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(())
}
