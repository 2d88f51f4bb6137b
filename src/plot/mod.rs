//! SVG plots of simulation and optimisation results, drawn with plotters'
//! [`SVGBackend`].
//!
//! Every function renders the whole document into memory first and then
//! writes it atomically (temporary file in the same directory, then
//! [`std::fs::rename`]), so a failed run never leaves a half-written SVG.
//! The parent directory is created if it is missing.
//!
//! Bad data never panics: non-finite points are skipped (a line is broken
//! at them; magnitudes above 1e300 count as non-finite), empty series give a plot with a default axis range, and `x`/`y`
//! slices of different lengths are paired up to the shorter one.
//!
//! Imports nothing else of the crate.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use plotters::coord::Shift;
use plotters::prelude::*;

mod lines;
mod range;
mod stick;

mod histogram;
mod kick;

pub use histogram::{bin_counts, histogram};
pub use kick::{kick_figure, KickLeg};
pub use lines::{envelope_panel_plot, line_plot, log_history_plot, panel_plot};
pub use stick::{stick_strip, stick_strip_axes};

/// One named curve: `y[i]` plotted against `x[i]`.
///
/// Points where either coordinate is non-finite are skipped and break the
/// line; if `x` and `y` differ in length the extra values are ignored.
#[derive(Debug, Clone, Copy)]
pub struct Series<'a> {
    /// Legend name of the curve.
    pub name: &'a str,
    /// Abscissae.
    pub x: &'a [f64],
    /// Ordinates, paired with `x` by index.
    pub y: &'a [f64],
}

/// A horizontal band `[lower, upper]` drawn shaded behind the curves (e.g. a
/// joint limit band), with a legend name; either bound may be infinite (then
/// it is clipped to the plot range).
///
/// Finite bounds are included in the y range so the band edges are visible.
/// The bounds may be given in either order; a band with a NaN bound is
/// skipped.
#[derive(Debug, Clone, Copy)]
pub struct Band<'a> {
    /// Legend name of the band.
    pub name: &'a str,
    /// Lower bound (may be `-inf`).
    pub lower: f64,
    /// Upper bound (may be `+inf`).
    pub upper: f64,
}

/// One panel of a [`panel_plot`]: its own title, y-axis label, series and
/// bands. The x axis is shared by all panels.
#[derive(Debug, Clone)]
pub struct Panel<'a> {
    /// Title drawn above the panel.
    pub title: &'a str,
    /// Y-axis label, including units, e.g. `"knee angle (rad)"`.
    pub y_label: &'a str,
    /// Curves of this panel.
    pub series: Vec<Series<'a>>,
    /// Shaded bands of this panel.
    pub bands: Vec<Band<'a>>,
}

/// A shaded area between `lower[i]` and `upper[i]` over `x[i]` (e.g. the
/// range of a quantity over Monte Carlo samples), with a legend name.
/// Points where any value is non-finite break the area.
#[derive(Debug, Clone, Copy)]
pub struct ShadedArea<'a> {
    /// Legend name.
    pub name: &'a str,
    /// Abscissae.
    pub x: &'a [f64],
    /// Lower edge, paired with `x`.
    pub lower: &'a [f64],
    /// Upper edge, paired with `x`.
    pub upper: &'a [f64],
}

/// A [`Panel`] with envelopes, for [`envelope_panel_plot`]. A figure with
/// any envelope or limit line draws one legend above its panels and the
/// series after the first dashed.
#[derive(Debug, Clone)]
pub struct EnvelopePanel<'a> {
    /// The panel: title, y label, curves and bands.
    pub panel: Panel<'a>,
    /// Envelopes, coloured as the series of the same index.
    pub envelopes: Vec<ShadedArea<'a>>,
    /// Limits drawn as dashed lines (not shaded), in the colours of series
    /// 1, 2, ... (e.g. a second leg's limits).
    pub limit_lines: Vec<Band<'a>>,
}

/// One stick figure of a [`stick_strip`]: the time and the joint positions
/// `(x, y)` in metres, hip first. Non-finite points are skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Time of the frame in seconds, printed under the figure.
    pub t: f64,
    /// Joint positions in metres, from the hip down the chain.
    pub points: Vec<(f64, f64)>,
}

/// Error from writing a plot.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Plotters failed while drawing (its error, as text).
    #[error("plotting failed: {0}")]
    Backend(String),
    /// Creating the directory or writing/renaming the file failed.
    #[error("I/O error on {path}: {source}")]
    Io {
        /// The file or directory involved.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// An argument cannot be plotted (e.g. a non-finite frame spacing, or an
    /// output path without a file name).
    #[error("invalid plot input: {0}")]
    InvalidInput(String),
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for PlotError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        PlotError::Backend(e.to_string())
    }
}

/// The drawing area every plot renders onto.
type Area<'b> = DrawingArea<SVGBackend<'b>, Shift>;

/// Default size of [`line_plot`] and [`log_history_plot`] in pixels.
const LINE_SIZE: (u32, u32) = (900, 500);
/// Font family of all text.
const FONT: &str = "sans-serif";
/// Font size of the main title.
const TITLE_FONT: u32 = 22;
/// Height of the strip holding the main title in multi-part figures.
const TITLE_STRIP: u32 = 40;

/// Opacity of the major grid lines.
const GRID_ALPHA: f64 = 0.15;
/// Opacity of the minor grid lines.
const LIGHT_GRID_ALPHA: f64 = 0.05;

/// Line colours (Tableau 10, readable with most colour-vision deficiencies).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Band colours, drawn with low opacity.
const BAND_PALETTE: [RGBColor; 4] = [
    RGBColor(120, 120, 120),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
];

/// Colour of the `i`-th series.
fn series_color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Colour of the `i`-th band.
fn band_color(i: usize) -> RGBColor {
    BAND_PALETTE[i % BAND_PALETTE.len()]
}

/// Draws the main title centred in a strip of [`TITLE_STRIP`] pixels at the
/// top of `area` and returns the area below it.
fn title_strip<'b>(area: &Area<'b>, title: &str) -> Result<Area<'b>, PlotError> {
    let (top, rest) = area.split_vertically(TITLE_STRIP);
    let (w, h) = top.dim_in_pixel();
    let style = TextStyle::from((FONT, TITLE_FONT).into_font())
        .pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Center,
        ))
        .color(&BLACK);
    top.draw_text(title, &style, (w as i32 / 2, h as i32 / 2))?;
    Ok(rest)
}

/// Formats `v` with at most `decimals` decimals, dropping trailing zeros.
fn fmt_trimmed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Tick-label formatter for a linear axis spanning `lo..hi`: ticks that are
/// zero up to rounding print as `0`, very large or small magnitudes in
/// scientific notation, others with as many decimals as the tick spacing
/// needs.
fn tick_formatter(lo: f64, hi: f64) -> impl Fn(&f64) -> String {
    let span = (hi - lo).abs();
    let tiny = span * 1e-9;
    let step = span / 10.0;
    let decimals = if step > 0.0 && step.is_finite() {
        (1.0 - step.log10().floor()).clamp(0.0, 12.0) as usize
    } else {
        4
    };
    move |&v: &f64| {
        let a = v.abs();
        if a <= tiny {
            "0".to_string()
        } else if !(1e-3..1e5).contains(&a) {
            format!("{v:.1e}")
        } else {
            fmt_trimmed(v, decimals)
        }
    }
}

/// Renders an SVG of `size` pixels into memory with `draw` and, if that
/// succeeded, writes it atomically to `path`.
fn render_svg<F>(path: &Path, size: (u32, u32), draw: F) -> Result<(), PlotError>
where
    F: FnOnce(&Area<'_>) -> Result<(), PlotError>,
{
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
    }
    write_atomic(path, buf.as_bytes())
}

/// Distinguishes temporary files of concurrent writes from one process.
static TMP_COUNTER: AtomicUsize = AtomicUsize::new(0);

/// Writes `bytes` to a temporary file next to `path`, then renames it onto
/// `path`. Creates the parent directory if needed; removes the temporary
/// file on failure.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PlotError> {
    let io_err = |p: &Path| {
        let p = p.to_path_buf();
        move |source| PlotError::Io { path: p, source }
    };
    let file_name = path.file_name().ok_or_else(|| {
        PlotError::InvalidInput(format!("output path {} has no file name", path.display()))
    })?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        fs::create_dir_all(dir).map_err(io_err(dir))?;
    }
    let mut tmp_name = file_name.to_os_string();
    tmp_name.push(format!(
        ".{}-{}.tmp",
        std::process::id(),
        TMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let tmp = path.with_file_name(tmp_name);
    let written = (|| {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })();
    if let Err(e) = written {
        let _ = fs::remove_file(&tmp);
        return Err(io_err(&tmp)(e));
    }
    if let Err(e) = fs::rename(&tmp, path) {
        let _ = fs::remove_file(&tmp);
        return Err(io_err(path)(e));
    }
    Ok(())
}
