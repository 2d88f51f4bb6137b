//! Stick-figure strips drawn with an equal aspect ratio.

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::range::{drawable, Extent};
use super::{
    fmt_trimmed, render_svg, series_color, tick_formatter, title_strip, Area, Frame, PlotError,
    FONT, GRID_ALPHA, LIGHT_GRID_ALPHA, TITLE_STRIP,
};

/// Margin around the chart in pixels.
const MARGIN: u32 = 15;
/// Height of the x-axis area (tick labels and axis label).
const X_AXIS_AREA: u32 = 50;
/// Width of the y-axis area (tick labels and axis label).
const Y_AXIS_AREA: u32 = 65;
/// Largest width of the drawn figures in pixels.
const MAX_PLOT_W: f64 = 1400.0;
/// Largest height of the drawn figures in pixels.
const MAX_PLOT_H: f64 = 420.0;
/// Smallest width of the plotting area in pixels.
const MIN_PLOT_W: f64 = 300.0;
/// Smallest height of the drawn figures in pixels.
const MIN_PLOT_H: f64 = 150.0;
/// Pixel strip reserved under the figures for the time labels.
const LABEL_PX: f64 = 26.0;
/// Pixel strip reserved above the figures for the legend.
const LEGEND_PX: f64 = 50.0;
/// Relative padding around the figures' bounding box.
const PAD: f64 = 0.08;

/// The figures' bounding box in metres, padded: `((x0, x1), (y0, y1))`.
type BoxM = ((f64, f64), (f64, f64));

/// Axis ranges that show `content` (metres) in a plotting area of `px`
/// pixels with the same scale on both axes, keeping [`LABEL_PX`] free below
/// and [`LEGEND_PX`] free above the content.
fn fit_ranges(content: BoxM, px: (u32, u32)) -> BoxM {
    let ((x0, x1), (y0, y1)) = content;
    let (w, h) = (x1 - x0, y1 - y0);
    let (pw, ph) = (f64::from(px.0).max(1.0), f64::from(px.1).max(1.0));
    let free_h = (ph - LABEL_PX - LEGEND_PX).max(1.0);
    // pixels per metre
    let s = (pw / w).min(free_h / h);
    let cx = 0.5 * (x0 + x1);
    let half_w = 0.5 * pw / s;
    let span_h = ph / s;
    let extra = (span_h - h - (LABEL_PX + LEGEND_PX) / s).max(0.0);
    let y_lo = y0 - LABEL_PX / s - 0.5 * extra;
    ((cx - half_w, cx + half_w), (y_lo, y_lo + span_h))
}

/// A frame's joints shifted by `offset` metres in x; non-finite ones (also
/// after shifting, or too large to draw) become `None`.
fn shifted(frame: &Frame, offset: f64) -> Vec<Option<(f64, f64)>> {
    frame
        .points
        .iter()
        .map(|&(x, y)| {
            let p = (x + offset, y);
            (drawable(p.0) && drawable(p.1)).then_some(p)
        })
        .collect()
}

/// A figure ready to draw: time, x of its label, and its shifted joints.
struct Figure {
    t: f64,
    label_x: f64,
    joints: Vec<Option<(f64, f64)>>,
}

/// The chart layout, shared by the measuring pass and the drawing pass.
fn builder<'a, 'b>(area: &'a Area<'b>) -> ChartBuilder<'a, 'b, SVGBackend<'b>> {
    let mut b = ChartBuilder::on(area);
    b.margin(MARGIN)
        .x_label_area_size(X_AXIS_AREA)
        .y_label_area_size(Y_AXIS_AREA);
    b
}

/// Shifts frame `i` by `i * spacing` metres and places its time label at
/// the centre of its joints (or at its offset if it has none).
fn figures(frames: &[Frame], spacing: f64) -> Vec<Figure> {
    frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let offset = i as f64 * spacing;
            let joints = shifted(f, offset);
            let mut xe = Extent::new();
            for p in joints.iter().flatten() {
                xe.add(p.0);
            }
            let label_x = xe.bounds().map_or(offset, |(a, b)| 0.5 * (a + b));
            Figure {
                t: f.t,
                label_x,
                joints,
            }
        })
        .collect()
}

/// The padded bounding box of all joints and label positions, in metres.
fn content_box(figures: &[Figure]) -> BoxM {
    let (mut xe, mut ye) = (Extent::new(), Extent::new());
    for fig in figures {
        xe.add(fig.label_x);
        for &(x, y) in fig.joints.iter().flatten() {
            xe.add(x);
            ye.add(y);
        }
    }
    let ((x0, x1), (y0, y1)) = (xe.linear(0.0), ye.linear(0.0));
    let pad = PAD * (x1 - x0).max(y1 - y0);
    ((x0 - pad, x1 + pad), (y0 - pad, y1 + pad))
}

/// Image size in pixels that shows `content` at the largest scale within
/// the plot-size limits.
fn image_size(content: BoxM) -> (u32, u32) {
    let ((x0, x1), (y0, y1)) = content;
    let (w, h) = (x1 - x0, y1 - y0);
    let s = (MAX_PLOT_W / w).min(MAX_PLOT_H / h);
    // Saturating float-to-int casts of values clamped to a few thousand.
    let pw = (s * w).clamp(MIN_PLOT_W, MAX_PLOT_W).round() as u32;
    let ph = ((s * h).clamp(MIN_PLOT_H, MAX_PLOT_H) + LABEL_PX + LEGEND_PX).round() as u32;
    (
        pw + Y_AXIS_AREA + 2 * MARGIN,
        TITLE_STRIP + ph + X_AXIS_AREA + 2 * MARGIN,
    )
}

/// Draws sticks, joint and hip markers (with legend entries) and the time
/// labels, whose tops sit at height `label_y`.
fn draw_figures<'a>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    figures: &[Figure],
    label_y: f64,
) -> Result<(), PlotError> {
    let stick = RGBColor(60, 60, 60).stroke_width(2);
    let joint = series_color(0).filled();
    let hip = RED.filled();
    let segments = figures.iter().flat_map(|fig| {
        fig.joints
            .split(Option::is_none)
            .filter(|run| run.len() > 1)
            .map(|run| PathElement::new(run.iter().flatten().copied().collect::<Vec<_>>(), stick))
    });
    chart.draw_series(segments)?;
    chart
        .draw_series(figures.iter().flat_map(|fig| {
            fig.joints
                .iter()
                .skip(1)
                .flatten()
                .map(|&p| Circle::new(p, 4, joint))
        }))?
        .label("joint")
        .legend(move |(x, y)| Circle::new((x + 10, y), 4, joint));
    chart
        .draw_series(figures.iter().filter_map(|fig| {
            let p = fig.joints.first().copied().flatten()?;
            Some(EmptyElement::at(p) + Rectangle::new([(-6, -6), (6, 6)], hip))
        }))?
        .label("hip")
        .legend(move |(x, y)| Rectangle::new([(x + 4, y - 6), (x + 16, y + 6)], hip));

    let label_style = TextStyle::from((FONT, 14).into_font())
        .pos(Pos::new(HPos::Center, VPos::Top))
        .color(&BLACK);
    chart.draw_series(
        figures
            .iter()
            .filter(|fig| drawable(fig.label_x))
            .map(|fig| {
                Text::new(
                    format!("t = {:.2} s", fig.t),
                    (fig.label_x, label_y),
                    label_style.clone(),
                )
            }),
    )?;
    Ok(())
}

/// A stick-figure strip: each frame is the list of joint positions `(x, y)`
/// in metres (hip first), drawn side by side, shifted horizontally by
/// `spacing` metres per frame, each labelled with its time (`"t = 1.25 s"`)
/// under it.
///
/// Both axes have the same scale (1 m in x is 1 m in y); the image size is
/// chosen to fit the figures (the figures take at most about 1400×420 px).
/// Every joint gets a marker, the hip a larger red square; a legend explains
/// the markers. Non-finite joints are skipped and break the stick; no frames
/// gives an empty strip. Axis labels are `"x (m), frames shifted by … m"`
/// and `"y (m)"`.
///
/// # Errors
///
/// [`PlotError::InvalidInput`] for a non-finite `spacing` or a `path`
/// without a file name; [`PlotError::Backend`] or [`PlotError::Io`] if
/// drawing or writing fails.
pub fn stick_strip(
    path: &Path,
    title: &str,
    frames: &[Frame],
    spacing: f64,
) -> Result<(), PlotError> {
    stick_strip_axes(path, title, frames, spacing, ("x", "y"))
}

/// [`stick_strip`] of a view whose horizontal and vertical axes are named
/// `axes` (e.g. `("z", "y")` for a front view of a 3D leg).
///
/// # Errors
///
/// As [`stick_strip`].
pub fn stick_strip_axes(
    path: &Path,
    title: &str,
    frames: &[Frame],
    spacing: f64,
    axes: (&str, &str),
) -> Result<(), PlotError> {
    if !spacing.is_finite() {
        return Err(PlotError::InvalidInput(format!(
            "stick_strip spacing must be finite, got {spacing}"
        )));
    }
    let figures = figures(frames, spacing);
    let content = content_box(&figures);

    render_svg(path, image_size(content), |root| {
        let body = title_strip(root, title)?;
        // Measure the real plotting area so the scale is exactly equal.
        let px = builder(&body)
            .build_cartesian_2d(0.0..1.0, 0.0..1.0)?
            .plotting_area()
            .dim_in_pixel();
        let ((xa, xb), (ya, yb)) = fit_ranges(content, px);
        let mut chart = builder(&body).build_cartesian_2d(xa..xb, ya..yb)?;
        chart
            .configure_mesh()
            .x_desc(format!(
                "{} (m), frames shifted by {} m",
                axes.0,
                fmt_trimmed(spacing, 6)
            ))
            .y_desc(format!("{} (m)", axes.1))
            .x_label_formatter(&tick_formatter(xa, xb))
            .y_label_formatter(&tick_formatter(ya, yb))
            .bold_line_style(BLACK.mix(GRID_ALPHA))
            .light_line_style(BLACK.mix(LIGHT_GRID_ALPHA))
            .axis_desc_style((FONT, 15))
            .label_style((FONT, 12))
            .draw()?;
        draw_figures(&mut chart, &figures, content.1 .0)?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font((FONT, 13))
            .draw()?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::{fit_ranges, LABEL_PX, LEGEND_PX};

    #[test]
    fn fitted_ranges_have_equal_scale_and_contain_content() {
        for (content, px) in [
            (((0.0, 3.0), (-1.0, 0.2)), (900, 400)),
            (((0.0, 0.1), (-1.0, 0.2)), (300, 500)),
            (((-5.0, 5.0), (0.0, 0.01)), (1400, 200)),
        ] {
            let ((xa, xb), (ya, yb)) = fit_ranges(content, px);
            let sx = f64::from(px.0) / (xb - xa);
            let sy = f64::from(px.1) / (yb - ya);
            assert!((sx / sy - 1.0).abs() < 1e-9, "{sx} vs {sy}");
            let ((x0, x1), (y0, y1)) = content;
            assert!(xa <= x0 && xb >= x1);
            assert!(ya <= y0 - LABEL_PX / sy + 1e-9);
            assert!(yb >= y1 + LEGEND_PX / sy - 1e-9);
        }
    }
}
