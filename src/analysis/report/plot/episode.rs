//! One episode as a picture: the arena, every body's path, where each started and ended
//! ([`episode_picture`], SVG and PNG), and the same episode as an animated GIF
//! ([`episode_animation`]) for slides.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{prepare, series_colour, with_appended_extension, write_figure_sized, Figure};
use super::{PlotError, FONT_FAMILY};

/// Side of the still picture, pixels (and SVG user units): a square, like the arena.
pub const PICTURE_SIDE: u32 = 720;
/// Side of the animation's frames, pixels: smaller, so that a few hundred frames stay a few MB.
pub const ANIMATION_SIDE: u32 = 480;
/// Most frames an animation holds; longer episodes are shown at every k-th step.
pub const MAX_FRAMES: usize = 150;
/// The shortest frame delay browsers honour (GIF delays are in hundredths of a second, and
/// most viewers play anything under 2 as 10).
const MIN_FRAME_DELAY_MS: u32 = 20;

/// What an episode picture shows: the positions of every body after each step (the start state
/// first), in the arena's metres.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodePicture {
    /// The title line, e.g. "flee on slow-3, seed 0: captured after 21 s".
    pub title: String,
    /// L: the arena is `[-L, L]^2`.
    pub half_width: f64,
    /// c: a pursuer within this distance captures, drawn around each pursuer's last position.
    pub capture_radius: f64,
    /// The simulation step, s: sets the animation's speed (real time where the viewer allows).
    pub dt: f64,
    /// The evader's positions, one per state.
    pub evader: Vec<(f64, f64)>,
    /// Each pursuer's positions, one per state, as many as the evader's.
    pub pursuers: Vec<Vec<(f64, f64)>>,
}

impl EpisodePicture {
    fn check(&self, stem: &Path) -> Result<(), PlotError> {
        let invalid = |label: &str, reason: String| PlotError::InvalidSeries {
            path: stem.to_path_buf(),
            label: label.to_string(),
            reason,
        };
        if self.evader.is_empty() {
            return Err(invalid("evader", "it has no states".into()));
        }
        if !(self.half_width.is_finite() && self.half_width > 0.0) {
            return Err(invalid(
                "arena",
                format!("half width {} is not positive", self.half_width),
            ));
        }
        for (i, p) in self.pursuers.iter().enumerate() {
            if p.len() != self.evader.len() {
                return Err(invalid(
                    &format!("pursuer {}", i + 1),
                    format!(
                        "{} states against the evader's {}",
                        p.len(),
                        self.evader.len()
                    ),
                ));
            }
        }
        let all = self.evader.iter().chain(self.pursuers.iter().flatten());
        if let Some((x, y)) = all
            .copied()
            .find(|(x, y)| !(x.is_finite() && y.is_finite()))
        {
            return Err(invalid("positions", format!("({x}, {y}) is not finite")));
        }
        Ok(())
    }

    /// The states shown in an animation: every k-th, and always the last.
    fn frame_states(&self) -> Vec<usize> {
        let n = self.evader.len();
        let stride = n.div_ceil(MAX_FRAMES).max(1);
        let mut frames: Vec<usize> = (0..n).step_by(stride).collect();
        if frames.last() != Some(&(n - 1)) {
            frames.push(n - 1);
        }
        frames
    }
}

/// The evader's colour; pursuers take the palette's next ones.
fn evader_colour() -> RGBColor {
    series_colour(0)
}

fn pursuer_colour(i: usize) -> RGBColor {
    series_colour(1 + i)
}

/// The picture of the states up to and including `upto`.
struct EpisodeFrame<'p> {
    picture: &'p EpisodePicture,
    upto: usize,
    /// Only the still picture has a legend and start markers; an animation's frames show time.
    still: bool,
}

impl Figure for EpisodeFrame<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let p = self.picture;
        root.fill(&WHITE)?;
        // A margin beyond the walls, so that a body on a wall is not cut by the frame.
        let l = p.half_width * 1.04;
        let title_size = if self.still { 20 } else { 15 };
        let mut chart = ChartBuilder::on(root)
            .caption(&p.title, (FONT_FAMILY, title_size))
            .margin(12)
            .x_label_area_size(if self.still { 36 } else { 26 })
            .y_label_area_size(if self.still { 48 } else { 36 })
            .build_cartesian_2d(-l..l, -l..l)?;
        chart
            .configure_mesh()
            .x_desc(if self.still { "x (m)" } else { "" })
            .y_desc(if self.still { "y (m)" } else { "" })
            .light_line_style(WHITE)
            .label_style((FONT_FAMILY, if self.still { 14 } else { 11 }))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()?;
        let w = p.half_width;
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(-w, -w), (w, -w), (w, w), (-w, w), (-w, -w)],
            BLACK.stroke_width(2),
        )))?;
        let end = self.upto;
        let radius = if self.still { 6 } else { 5 };
        let bodies = std::iter::once(("evader".to_string(), &p.evader, evader_colour())).chain(
            p.pursuers
                .iter()
                .enumerate()
                .map(|(i, path)| (format!("pursuer {}", i + 1), path, pursuer_colour(i))),
        );
        for (k, (label, path, colour)) in bodies.enumerate() {
            let is_evader = k == 0;
            let line = chart.draw_series(LineSeries::new(
                path[..=end].iter().copied(),
                colour.stroke_width(if is_evader { 3 } else { 2 }),
            ))?;
            if self.still {
                line.label(label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
                // Where it started: a hollow marker.
                chart.draw_series(std::iter::once(Circle::new(
                    path[0],
                    radius,
                    colour.stroke_width(2),
                )))?;
            }
            // Where it is: the evader a disc, a pursuer a triangle, told apart by shape too.
            let at = path[end];
            if is_evader {
                chart.draw_series(std::iter::once(Circle::new(at, radius, colour.filled())))?;
            } else {
                chart.draw_series(std::iter::once(TriangleMarker::new(
                    at,
                    radius + 2,
                    colour.filled(),
                )))?;
                // The capture radius around it, to scale.
                let ring: Vec<(f64, f64)> = (0..=48)
                    .map(|j| {
                        let a = j as f64 / 48.0 * std::f64::consts::TAU;
                        (
                            at.0 + p.capture_radius * a.cos(),
                            at.1 + p.capture_radius * a.sin(),
                        )
                    })
                    .collect();
                chart.draw_series(std::iter::once(PathElement::new(
                    ring,
                    colour.mix(0.5).stroke_width(1),
                )))?;
            }
        }
        if self.still {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FONT_FAMILY, 14))
                .draw()?;
        } else {
            let t = end as f64 * p.dt;
            root.draw(&Text::new(
                format!("t = {t:.1} s"),
                (ANIMATION_SIDE as i32 - 96, ANIMATION_SIDE as i32 - 22),
                (FONT_FAMILY, 14),
            ))?;
        }
        Ok(())
    }
}

/// Draws the whole episode as `STEM.svg` and `STEM.png` ([`PICTURE_SIDE`] square).
///
/// # Errors
/// [`PlotError::InvalidSeries`] for a picture without states, paths of different lengths or
/// non-finite positions; [`PlotError::CreateDir`] / [`PlotError::Draw`] if a file cannot be
/// written.
pub fn episode_picture(stem: &Path, picture: &EpisodePicture) -> Result<(), PlotError> {
    picture.check(stem)?;
    let frame = EpisodeFrame {
        picture,
        upto: picture.evader.len() - 1,
        still: true,
    };
    write_figure_sized(stem, &frame, (PICTURE_SIDE, PICTURE_SIDE))
}

/// Draws the episode as an animated GIF, `STEM.gif`: at most [`MAX_FRAMES`] frames, each
/// showing the paths so far, played at the episode's own pace where the viewer allows it. The
/// file appears whole or not at all (it is written beside and renamed), so an interrupted
/// drawing leaves a previous animation as it was. Returns the path written.
///
/// # Errors
/// As [`episode_picture`].
pub fn episode_animation(stem: &Path, picture: &EpisodePicture) -> Result<PathBuf, PlotError> {
    picture.check(stem)?;
    prepare(stem)?;
    let frames = picture.frame_states();
    let stride = frames.get(1).map_or(1, |f| f - frames[0]);
    let delay_ms = ((stride as f64 * picture.dt * 1000.0).round() as u32).max(MIN_FRAME_DELAY_MS);
    let path = with_appended_extension(stem, "gif");
    let partial = with_appended_extension(stem, "gif.partial");
    let draw_err = |e: &dyn std::fmt::Display| PlotError::Draw {
        path: path.clone(),
        message: e.to_string(),
    };
    {
        let side = (ANIMATION_SIDE, ANIMATION_SIDE);
        let root = BitMapBackend::gif(&partial, side, delay_ms)
            .map_err(|e| draw_err(&e))?
            .into_drawing_area();
        for &upto in &frames {
            let frame = EpisodeFrame {
                picture,
                upto,
                still: false,
            };
            frame
                .draw(&root)
                .and_then(|()| root.present())
                .map_err(|e| draw_err(&e))?;
        }
    }
    std::fs::rename(&partial, &path).map_err(|e| draw_err(&e))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn picture(states: usize) -> EpisodePicture {
        EpisodePicture {
            title: "flee on slow-3, seed 0: escaped after 30 s".into(),
            half_width: 10.0,
            capture_radius: 0.5,
            dt: 0.1,
            evader: (0..states).map(|i| (i as f64 * 0.01, 0.0)).collect(),
            pursuers: vec![(0..states).map(|i| (-5.0, i as f64 * 0.01)).collect()],
        }
    }

    #[test]
    fn long_episodes_are_thinned_to_the_frame_cap_and_keep_their_last_state() {
        let p = picture(301);
        let f = p.frame_states();
        assert!(f.len() <= MAX_FRAMES + 1, "{} frames", f.len());
        assert_eq!(f[0], 0);
        assert_eq!(*f.last().unwrap(), 300);
        // 301 states over at most 150 frames: every 3rd state, then the last.
        assert_eq!(f[1], 3);
        assert_eq!(picture(10).frame_states(), (0..10).collect::<Vec<_>>());
    }

    #[test]
    fn a_picture_with_paths_of_different_lengths_is_refused_naming_the_pursuer() {
        let mut p = picture(5);
        p.pursuers[0].pop();
        let e = episode_picture(Path::new("x"), &p).unwrap_err().to_string();
        assert!(
            e.contains("pursuer 1") && e.contains("4 states against the evader's 5"),
            "{e}"
        );
        let mut p = picture(5);
        p.evader[2].1 = f64::NAN;
        let e = episode_picture(Path::new("x"), &p).unwrap_err().to_string();
        assert!(e.contains("not finite"), "{e}");
    }

    #[test]
    fn the_picture_and_the_animation_are_written_whole() {
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("sub/episode");
        let p = picture(40);
        episode_picture(&stem, &p).unwrap();
        let png = std::fs::read(dir.path().join("sub/episode.png")).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        let svg = std::fs::read_to_string(dir.path().join("sub/episode.svg")).unwrap();
        assert!(svg.contains("pursuer 1") && svg.contains("escaped after 30 s"));
        let gif = episode_animation(&stem, &p).unwrap();
        let bytes = std::fs::read(&gif).unwrap();
        assert_eq!(&bytes[..6], b"GIF89a");
        assert!(!dir.path().join("sub/episode.gif.partial").exists());
        // A real decoder reads 40 frames of 480 x 480, each delayed 0.1 s (a step; in hundredths).
        let mut options = gif::DecodeOptions::new();
        options.set_color_output(gif::ColorOutput::RGBA);
        let mut decoder = options
            .read_info(std::fs::File::open(&gif).unwrap())
            .unwrap();
        assert_eq!((decoder.width(), decoder.height()), (480, 480));
        let mut delays = Vec::new();
        while let Some(frame) = decoder.read_next_frame().unwrap() {
            delays.push(frame.delay);
        }
        assert_eq!(delays, vec![10; 40]);
    }
}
