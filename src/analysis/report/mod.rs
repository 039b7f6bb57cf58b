//! Figures for the comparison report.
//!
//! Every figure is written twice from one path stem: `STEM.svg` (vector, for
//! documents) and `STEM.png` (raster, [`PLOT_WIDTH`] × [`PLOT_HEIGHT`] pixels,
//! for quick viewing). The extensions are appended to the stem rather than
//! replacing an existing one, so a stem such as `out/eps0.1` yields
//! `out/eps0.1.svg`. Missing parent directories are created.
//!
//! Text in PNGs is rasterised with DejaVu Sans, embedded in the binary (see
//! `data/fonts/LICENSE-DejaVu.txt`), so plots look the same on any machine and
//! need no system fonts.
//!
//! Bounds (`low`/`high`) that are not finite — for example the `NaN` bounds of
//! [`crate::analysis::stats::mean_ci95`] for a single seed — are allowed: no band or error
//! bar is drawn at those points. The plotted values themselves must be finite.

mod plot;

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use plot::{
    episode_animation, episode_picture, learning_curves, learning_curves_against,
    success_vs_pursuers, EpisodePicture, XAxis, PLOT_HEIGHT, PLOT_WIDTH,
};

/// One learner's learning curve: a mean line with a confidence band.
///
/// All four vectors are indexed by evaluation point and must have the same,
/// non-zero length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurveSeries {
    /// Legend text.
    pub label: String,
    /// Environment steps at each evaluation point.
    pub x: Vec<f64>,
    /// Mean success rate over seeds at each point.
    pub mean: Vec<f64>,
    /// Lower edge of the band (e.g. the lower 95% CI bound).
    pub low: Vec<f64>,
    /// Upper edge of the band.
    pub high: Vec<f64>,
}

/// One learner's success rate as a function of the number of pursuers, with an
/// interval (e.g. Wilson or bootstrap) at each pursuer count.
///
/// All four vectors are indexed by point and must have the same, non-zero
/// length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointSeries {
    /// Legend text.
    pub label: String,
    /// Number of pursuers at each point.
    pub n: Vec<u32>,
    /// Success rate at each point.
    pub value: Vec<f64>,
    /// Lower end of the error bar.
    pub low: Vec<f64>,
    /// Upper end of the error bar.
    pub high: Vec<f64>,
}

/// Why a figure could not be written. Every variant names the file (or, before
/// any file is chosen, the path stem) it concerns.
#[derive(Debug, Error)]
pub enum PlotError {
    /// The series list was empty: there is nothing to draw, and an empty chart
    /// in a report would hide the mistake.
    #[error("{}: no series to plot", .path.display())]
    NoSeries {
        /// The path stem of the figure.
        path: PathBuf,
    },
    /// A series is inconsistent (mismatched lengths, no points, non-finite
    /// values).
    #[error("{}: series {label:?}: {reason}", .path.display())]
    InvalidSeries {
        /// The path stem of the figure.
        path: PathBuf,
        /// The offending series' label.
        label: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The output directory could not be created.
    #[error("{}: cannot create output directory: {source}", .path.display())]
    CreateDir {
        /// The directory that could not be created.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// Plotters failed while drawing or writing the file.
    #[error("{}: drawing failed: {message}", .path.display())]
    Draw {
        /// The SVG or PNG file being written.
        path: PathBuf,
        /// Plotters' error, rendered as text (its error type is generic over
        /// the backend).
        message: String,
    },
    /// The embedded font could not be parsed or registered.
    #[error("{}: the embedded font could not be loaded", .path.display())]
    Font {
        /// The path stem of the figure.
        path: PathBuf,
    },
}
