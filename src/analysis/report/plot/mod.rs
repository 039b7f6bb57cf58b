//! Drawing of the report figures with plotters.
//!
//! Each figure is described once as a [`Figure`] that can draw onto any
//! plotters backend; [`write_figure`] then renders it to both SVG and PNG so
//! the two files always show the same chart.

use std::iter;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use super::{CurveSeries, PlotError, PointSeries};

mod episode;
pub use episode::{episode_animation, episode_picture, EpisodePicture};

/// Width of the PNG output in pixels (the SVG uses the same user units).
pub const PLOT_WIDTH: u32 = 1024;
/// Height of the PNG output in pixels (the SVG uses the same user units).
pub const PLOT_HEIGHT: u32 = 640;

/// DejaVu Sans (Bitstream Vera licence, see `data/fonts/LICENSE-DejaVu.txt`).
/// Embedded because the `ab_glyph` text backend has no access to system fonts,
/// and embedding makes the PNGs independent of what the machine has installed.
static FONT_BYTES: &[u8] = include_bytes!("../../../../data/fonts/DejaVuSans.ttf");

/// The family name plotters' default text styles ask for.
const FONT_FAMILY: &str = "sans-serif";

/// Okabe–Ito colours: distinguishable with the common forms of colour
/// blindness, and dark enough to read on white.
const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];

/// Opacity of confidence bands: light enough that overlapping bands of
/// different learners stay readable.
const BAND_ALPHA: f64 = 0.2;

fn series_colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Registers the embedded font once per process. Registration is global in
/// plotters, so repeated or concurrent plotting must not redo it.
fn ensure_font(stem: &Path) -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| register_font(FONT_FAMILY, FontStyle::Normal, FONT_BYTES).is_ok());
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font {
            path: stem.to_path_buf(),
        })
    }
}

/// `STEM.ext`, appending rather than replacing so stems containing dots
/// (`eps0.1`) keep their full name.
fn with_appended_extension(stem: &Path, ext: &str) -> PathBuf {
    let mut name = stem.as_os_str().to_owned();
    name.push(".");
    name.push(ext);
    PathBuf::from(name)
}

/// A chart that can be drawn on any plotters backend.
trait Figure {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>;
}

/// Registers the font and makes the folder `stem`'s files go into.
fn prepare(stem: &Path) -> Result<(), PlotError> {
    ensure_font(stem)?;
    if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| PlotError::CreateDir {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    Ok(())
}

/// Renders `figure` to `STEM.svg` and `STEM.png`.
fn write_figure(stem: &Path, figure: &impl Figure) -> Result<(), PlotError> {
    write_figure_sized(stem, figure, (PLOT_WIDTH, PLOT_HEIGHT))
}

/// [`write_figure`] at `size` pixels (and SVG user units).
fn write_figure_sized(
    stem: &Path,
    figure: &impl Figure,
    size: (u32, u32),
) -> Result<(), PlotError> {
    prepare(stem)?;

    let svg_path = with_appended_extension(stem, "svg");
    let draw_err = |path: &Path, e: &dyn std::fmt::Display| PlotError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    {
        let root = SVGBackend::new(&svg_path, size).into_drawing_area();
        figure
            .draw(&root)
            .and_then(|()| root.present())
            .map_err(|e| draw_err(&svg_path, &e))?;
    }

    let png_path = with_appended_extension(stem, "png");
    {
        let root = BitMapBackend::new(&png_path, size).into_drawing_area();
        figure
            .draw(&root)
            .and_then(|()| root.present())
            .map_err(|e| draw_err(&png_path, &e))?;
    }
    Ok(())
}

/// Checks the shape and values shared by both series kinds.
fn check_series(
    stem: &Path,
    label: &str,
    x_len: usize,
    values: &[f64],
    low: &[f64],
    high: &[f64],
) -> Result<(), PlotError> {
    let invalid = |reason: String| PlotError::InvalidSeries {
        path: stem.to_path_buf(),
        label: label.to_string(),
        reason,
    };
    if x_len == 0 {
        return Err(invalid("it has no points".into()));
    }
    if values.len() != x_len || low.len() != x_len || high.len() != x_len {
        return Err(invalid(format!(
            "lengths differ: {x_len} x values, {} values, {} low, {} high",
            values.len(),
            low.len(),
            high.len()
        )));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(invalid(format!(
            "value {} at point {i} is not finite",
            values[i]
        )));
    }
    Ok(())
}

/// A y range that always shows the full `[0, 1]` of a success rate (so
/// figures are comparable at a glance), widened if any plotted value or bound
/// falls outside it, plus a small margin so lines at 0 or 1 are not hidden by
/// the frame.
fn rate_axis_range<'a>(values: impl Iterator<Item = &'a f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for &v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    let pad = 0.03 * (hi - lo);
    (lo - pad, hi + pad)
}

/// Tick labels for environment steps: `250k`, `1.5M` instead of `1500000.0`.
fn format_steps(v: f64) -> String {
    let (scaled, suffix) = match v.abs() {
        a if a >= 1e9 => (v / 1e9, "G"),
        a if a >= 1e6 => (v / 1e6, "M"),
        a if a >= 1e3 => (v / 1e3, "k"),
        _ => (v, ""),
    };
    let text = format!("{scaled:.2}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    format!("{text}{suffix}")
}

/// Maximal runs of consecutive indices where both band edges are finite; the
/// band is drawn per run so a missing bound leaves a gap instead of a spike.
fn finite_runs(low: &[f64], high: &[f64]) -> Vec<std::ops::Range<usize>> {
    let mut runs = Vec::new();
    let mut start = None;
    for i in 0..=low.len() {
        let ok = i < low.len() && low[i].is_finite() && high[i].is_finite();
        match (ok, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                runs.push(s..i);
                start = None;
            }
            _ => {}
        }
    }
    runs
}

fn legend_style<'a, 'b, DB, CT>(
    chart: &'b mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font((FONT_FAMILY, 16))
        .draw()
}

struct LearningCurves<'s> {
    title: &'s str,
    axis: XAxis,
    series: &'s [CurveSeries],
}

/// What a learning curve's x values are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum XAxis {
    /// Environment steps (ticks as 250k, 1.5M).
    EnvSteps,
    /// Seconds of training.
    WallSeconds,
}

impl Figure for LearningCurves<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;

        let xs = self.series.iter().flat_map(|s| s.x.iter().copied());
        let (mut x0, mut x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        if x0 == x1 {
            // A single evaluation point still needs a non-empty axis.
            x0 -= 1.0;
            x1 += 1.0;
        }
        let (y0, y1) = rate_axis_range(
            self.series
                .iter()
                .flat_map(|s| s.mean.iter().chain(&s.low).chain(&s.high)),
        );

        let mut chart = ChartBuilder::on(root)
            .caption(self.title, (FONT_FAMILY, 26))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(match self.axis {
                XAxis::EnvSteps => "env steps",
                XAxis::WallSeconds => "training wall time (s)",
            })
            .y_desc("success rate")
            .x_label_formatter(&|v| match self.axis {
                XAxis::EnvSteps => format_steps(*v),
                // Whole seconds as such, ticks between them (a short run's) with a decimal.
                XAxis::WallSeconds if v.fract().abs() < 1e-9 => format!("{v:.0}"),
                XAxis::WallSeconds => format!("{v:.1}"),
            })
            .label_style((FONT_FAMILY, 15))
            .axis_desc_style((FONT_FAMILY, 18))
            .draw()?;

        for (i, s) in self.series.iter().enumerate() {
            let colour = series_colour(i);
            for run in finite_runs(&s.low, &s.high) {
                if run.len() < 2 {
                    continue; // a band needs two points to have area
                }
                // Upper edge left to right, then lower edge back: one closed outline.
                let outline: Vec<(f64, f64)> = run
                    .clone()
                    .map(|j| (s.x[j], s.high[j]))
                    .chain(run.rev().map(|j| (s.x[j], s.low[j])))
                    .collect();
                chart.draw_series(iter::once(Polygon::new(
                    outline,
                    colour.mix(BAND_ALPHA).filled(),
                )))?;
            }
            chart
                .draw_series(LineSeries::new(
                    s.x.iter().copied().zip(s.mean.iter().copied()),
                    colour.stroke_width(2),
                ))?
                .label(s.label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3))
                });
        }
        // Success rates usually rise over training, so the lower right is the
        // corner least likely to cover the curves.
        legend_style(&mut chart, SeriesLabelPosition::LowerRight)
    }
}

/// Draws learning curves (mean line plus translucent confidence band per
/// series) against environment steps, to `STEM.svg` and `STEM.png`.
///
/// The x axis is labelled "env steps" and the y axis "success rate"; the y
/// axis always spans at least `[0, 1]`. Non-finite band bounds leave a gap in
/// that series' band.
///
/// # Errors
/// [`PlotError::NoSeries`] if `series` is empty, [`PlotError::InvalidSeries`]
/// if a series has no points, vectors of different lengths, or a non-finite `x`
/// or `mean`; [`PlotError::CreateDir`] / [`PlotError::Draw`] if the files cannot
/// be written.
pub fn learning_curves(
    path_stem: &Path,
    title: &str,
    series: &[CurveSeries],
) -> Result<(), PlotError> {
    learning_curves_against(path_stem, title, XAxis::EnvSteps, series)
}

/// [`learning_curves`] with the x values read as `axis` says (env steps or wall seconds).
///
/// # Errors
/// As [`learning_curves`].
pub fn learning_curves_against(
    path_stem: &Path,
    title: &str,
    axis: XAxis,
    series: &[CurveSeries],
) -> Result<(), PlotError> {
    if series.is_empty() {
        return Err(PlotError::NoSeries {
            path: path_stem.to_path_buf(),
        });
    }
    for s in series {
        check_series(path_stem, &s.label, s.x.len(), &s.mean, &s.low, &s.high)?;
        if let Some(i) = s.x.iter().position(|x| !x.is_finite()) {
            return Err(PlotError::InvalidSeries {
                path: path_stem.to_path_buf(),
                label: s.label.clone(),
                reason: format!("x value {} at point {i} is not finite", s.x[i]),
            });
        }
    }
    write_figure(
        path_stem,
        &LearningCurves {
            title,
            axis,
            series,
        },
    )
}

/// A continuous f64 axis whose ticks are exactly the given values.
///
/// Plotters' own `with_key_points` combinator on an f64 range cannot be used
/// with `configure_mesh` (the f64 range opts out of default label formatting),
/// so this small coordinate type does the same job.
struct CountAxis {
    range: Range<f64>,
    ticks: Vec<f64>,
}

impl Ranged for CountAxis {
    type ValueType = f64;
    type FormatOption = DefaultFormatting;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        RangedCoordf64::from(self.range.clone()).map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            // No fine grid lines between pursuer counts.
            return Vec::new();
        }
        // Thin the ticks evenly if there are more counts than fit.
        let max = hint.max_num_points().max(1);
        let step = self.ticks.len().div_ceil(max).max(1);
        self.ticks.iter().copied().step_by(step).collect()
    }

    fn range(&self) -> Range<f64> {
        self.range.clone()
    }
}

struct SuccessVsPursuers<'s> {
    title: &'s str,
    series: &'s [PointSeries],
}

/// Total horizontal spread, in pursuer units, over which the series at one
/// pursuer count are dodged so their error bars do not sit on top of each other.
const DODGE_SPREAD: f64 = 0.24;

impl Figure for SuccessVsPursuers<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;

        let mut counts: Vec<u32> = self.series.iter().flat_map(|s| s.n.clone()).collect();
        counts.sort_unstable();
        counts.dedup();
        // `check_series` guarantees at least one point.
        let (n_min, n_max) = (counts[0] as f64, counts[counts.len() - 1] as f64);
        let (y0, y1) = rate_axis_range(
            self.series
                .iter()
                .flat_map(|s| s.value.iter().chain(&s.low).chain(&s.high)),
        );

        // Ticks only at the pursuer counts that were evaluated: the axis is
        // really discrete, and fractional ticks would suggest otherwise.
        let x_axis = CountAxis {
            range: (n_min - 0.5)..(n_max + 0.5),
            ticks: counts.iter().map(|&c| c as f64).collect(),
        };
        let mut chart = ChartBuilder::on(root)
            .caption(self.title, (FONT_FAMILY, 26))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(x_axis, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc("pursuers")
            .y_desc("success rate")
            .x_label_formatter(&|v| format!("{}", v.round() as i64))
            .label_style((FONT_FAMILY, 15))
            .axis_desc_style((FONT_FAMILY, 18))
            .draw()?;

        let k = self.series.len();
        for (i, s) in self.series.iter().enumerate() {
            let colour = series_colour(i);
            let offset = if k > 1 {
                (i as f64 / (k - 1) as f64 - 0.5) * DODGE_SPREAD
            } else {
                0.0
            };
            let mut points: Vec<(f64, f64, f64, f64)> = (0..s.n.len())
                .map(|j| (s.n[j] as f64 + offset, s.value[j], s.low[j], s.high[j]))
                .collect();
            // Connect points in pursuer order whatever order they were given in.
            points.sort_by(|a, b| a.0.total_cmp(&b.0));

            chart.draw_series(
                points
                    .iter()
                    .filter(|p| p.2.is_finite() && p.3.is_finite())
                    .map(|&(x, v, lo, hi)| {
                        ErrorBar::new_vertical(x, lo, v, hi, colour.stroke_width(2), 10)
                    }),
            )?;
            chart
                .draw_series(LineSeries::new(
                    points.iter().map(|p| (p.0, p.1)),
                    colour.stroke_width(2),
                ))?
                .label(s.label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3))
                });
            chart.draw_series(
                points
                    .iter()
                    .map(|p| Circle::new((p.0, p.1), 4, colour.filled())),
            )?;
        }
        // Success usually falls as pursuers are added, leaving the right free, except at the top,
        // where a ceiling such as the planner's stays at 1.
        legend_style(&mut chart, SeriesLabelPosition::MiddleRight)
    }
}

/// Draws success rate against the number of pursuers, one line with error bars
/// per series (learner), to `STEM.svg` and `STEM.png`.
///
/// Put the regime (e.g. the pursuer policy or observation setting) in `title`
/// and call once per regime. Series sharing a pursuer count are shifted
/// slightly sideways so their error bars stay distinguishable; x ticks are at
/// the evaluated counts. Points whose bounds are not finite get no error bar.
///
/// # Errors
/// As for [`learning_curves`].
pub fn success_vs_pursuers(
    path_stem: &Path,
    title: &str,
    series: &[PointSeries],
) -> Result<(), PlotError> {
    if series.is_empty() {
        return Err(PlotError::NoSeries {
            path: path_stem.to_path_buf(),
        });
    }
    for s in series {
        check_series(path_stem, &s.label, s.n.len(), &s.value, &s.low, &s.high)?;
    }
    write_figure(path_stem, &SuccessVsPursuers { title, series })
}

#[cfg(test)]
mod tests;
