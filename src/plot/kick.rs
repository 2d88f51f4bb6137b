//! The kick as a clinician pictures it: each leg's stick figures over one
//! kick cycle drawn on top of each other (lighter early, darker late), the
//! toe tip's path, the hip, the direction of the water surface and the pool
//! floor, and the swimming direction.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::range::{drawable, Extent};
use super::{
    render_svg, series_color, tick_formatter, title_strip, PlotError, FONT, GRID_ALPHA,
    LIGHT_GRID_ALPHA, TITLE_STRIP,
};

/// One leg of a [`kick_figure`]: its name and its stick figures, each the
/// joint positions in metres (hip first), `x` in the swimming direction and
/// `y` up (towards the water surface).
#[derive(Debug, Clone)]
pub struct KickLeg<'a> {
    /// Panel title, e.g. "operated leg (right)".
    pub name: &'a str,
    /// Stick figures over one cycle, in time order.
    pub frames: Vec<Vec<(f64, f64)>>,
    /// The toe tip's path over the cycle (the leg's distal tip).
    pub toe_path: Vec<(f64, f64)>,
    /// Its legend name, e.g. "toe tip path".
    pub tip: &'a str,
}

/// Width of one leg's panel in pixels.
const PANEL_W: u32 = 560;
/// Pixels of the axis label areas.
const AXIS: u32 = 55;
/// Margin in pixels.
const MARGIN: u32 = 12;
/// Colour of the water-surface line.
const SURFACE: RGBColor = RGBColor(30, 110, 200);
/// Colour of the pool-floor line.
const FLOOR: RGBColor = RGBColor(140, 100, 60);

/// Padded bounding box of every leg's joints (m), with room above and below
/// for the surface and floor labels.
fn content(legs: &[KickLeg]) -> ((f64, f64), (f64, f64)) {
    let (mut xe, mut ye) = (Extent::new(), Extent::new());
    for p in legs.iter().flat_map(|l| l.frames.iter().flatten()) {
        xe.add(p.0);
        ye.add(p.1);
    }
    let ((x0, x1), (y0, y1)) = (xe.linear(0.0), ye.linear(0.0));
    let pad = 0.12 * (x1 - x0).max(y1 - y0);
    ((x0 - pad, x1 + pad), (y0 - 2.0 * pad, y1 + 2.0 * pad))
}

/// Side-by-side panels, one per leg, on the same equal-aspect axes: the
/// overlaid stick figures, the toe path (dashed), the hip (red square),
/// "water surface" above and "pool floor" below (directions: the model's
/// pool has no free surface and no floor), and an arrow for the swimming
/// direction (+x).
///
/// # Errors
///
/// [`PlotError::Backend`] or [`PlotError::Io`] if drawing or writing fails.
pub fn kick_figure(path: &Path, title: &str, legs: &[KickLeg]) -> Result<(), PlotError> {
    let ((x0, x1), (y0, y1)) = content(legs);
    let plot_w = f64::from(PANEL_W - AXIS - 2 * MARGIN);
    let plot_h = (plot_w * (y1 - y0) / (x1 - x0)).clamp(120.0, 700.0);
    // equal scale: widen the narrower range to the pixel aspect
    let s = (plot_w / (x1 - x0)).min(plot_h / (y1 - y0));
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (hx, hy) = (0.5 * plot_w / s, 0.5 * plot_h / s);
    let (xa, xb, ya, yb) = (cx - hx, cx + hx, cy - hy, cy + hy);
    let n = u32::try_from(legs.len().max(1)).unwrap_or(1);
    let height = TITLE_STRIP + plot_h.round() as u32 + AXIS + 2 * MARGIN;
    render_svg(path, (PANEL_W * n, height), |root| {
        let body = title_strip(root, title)?;
        let areas = body.split_evenly((1, legs.len().max(1)));
        for (leg, area) in legs.iter().zip(areas.iter()) {
            let mut chart = ChartBuilder::on(area)
                .caption(leg.name, (FONT, 16))
                .margin(MARGIN)
                .x_label_area_size(AXIS - 10)
                .y_label_area_size(AXIS)
                .build_cartesian_2d(xa..xb, ya..yb)?;
            chart
                .configure_mesh()
                .x_desc("forward from the hip (m)")
                .y_desc("height above the hip (m)")
                .x_label_formatter(&tick_formatter(xa, xb))
                .y_label_formatter(&tick_formatter(ya, yb))
                .bold_line_style(BLACK.mix(GRID_ALPHA))
                .light_line_style(BLACK.mix(LIGHT_GRID_ALPHA))
                .axis_desc_style((FONT, 13))
                .label_style((FONT, 11))
                .draw()?;
            draw_water(&mut chart, (xa, xb), (ya, yb))?;
            draw_leg(&mut chart, leg)?;
        }
        Ok(())
    })
}

/// The chart type of one leg's panel.
type Chart<'a> = ChartContext<
    'a,
    SVGBackend<'a>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Surface and floor lines with labels, and the swimming-direction arrow.
fn draw_water<'a>(
    chart: &mut Chart<'a>,
    (xa, xb): (f64, f64),
    (ya, yb): (f64, f64),
) -> Result<(), PlotError> {
    let h = yb - ya;
    let (top, bottom) = (yb - 0.06 * h, ya + 0.06 * h);
    let (blue, brown) = (SURFACE, FLOOR);
    chart.draw_series([
        PathElement::new(vec![(xa, top), (xb, top)], blue.stroke_width(2)),
        PathElement::new(vec![(xa, bottom), (xb, bottom)], brown.stroke_width(2)),
    ])?;
    let left = |c: &'static RGBColor| {
        TextStyle::from((FONT, 13).into_font())
            .pos(Pos::new(HPos::Left, VPos::Center))
            .color(c)
    };
    let x_text = xa + 0.02 * (xb - xa);
    chart.draw_series([
        Text::new(
            "water surface (above)",
            (x_text, top - 0.04 * h),
            left(&SURFACE),
        ),
        Text::new(
            "pool floor (below)",
            (x_text, bottom + 0.04 * h),
            left(&FLOOR),
        ),
    ])?;
    // arrow in the upper right: swimming direction is +x
    let (ay, a1) = (top - 0.12 * h, xb - 0.04 * (xb - xa));
    let a0 = a1 - 0.25 * (xb - xa);
    let head = 0.03 * (xb - xa);
    chart.draw_series([PathElement::new(
        vec![(a0, ay), (a1, ay)],
        BLACK.stroke_width(2),
    )])?;
    chart.draw_series([Polygon::new(
        vec![
            (a1, ay),
            (a1 - head, ay + 0.5 * head),
            (a1 - head, ay - 0.5 * head),
        ],
        BLACK.filled(),
    )])?;
    let right = TextStyle::from((FONT, 13).into_font())
        .pos(Pos::new(HPos::Right, VPos::Top))
        .color(&BLACK);
    chart.draw_series([Text::new("swimming direction", (a1, ay - 0.03 * h), right)])?;
    Ok(())
}

/// The overlaid stick figures, the toe path and the hip.
fn draw_leg<'a>(chart: &mut Chart<'a>, leg: &KickLeg) -> Result<(), PlotError> {
    let n = leg.frames.len().max(1);
    let base = series_color(0);
    for (k, f) in leg.frames.iter().enumerate() {
        let alpha = 0.25 + 0.75 * (k + 1) as f64 / n as f64;
        let pts: Vec<(f64, f64)> = f
            .iter()
            .copied()
            .filter(|p| drawable(p.0) && drawable(p.1))
            .collect();
        chart.draw_series([PathElement::new(
            pts.clone(),
            base.mix(alpha).stroke_width(3),
        )])?;
        chart.draw_series(
            pts.iter()
                .skip(1)
                .map(|&p| Circle::new(p, 3, base.mix(alpha).filled())),
        )?;
    }
    let toe: Vec<(f64, f64)> = leg
        .toe_path
        .iter()
        .copied()
        .filter(|p| drawable(p.0) && drawable(p.1))
        .collect();
    chart
        .draw_series([plotters::element::DashedPathElement::new(
            toe,
            5,
            4,
            series_color(1).stroke_width(2),
        )])?
        .label(leg.tip)
        .legend(|(x, y)| {
            PathElement::new(vec![(x, y), (x + 20, y)], series_color(1).stroke_width(2))
        });
    chart
        .draw_series([
            EmptyElement::at((0.0, 0.0)) + Rectangle::new([(-6, -6), (6, 6)], RED.filled())
        ])?
        .label("hip")
        .legend(|(x, y)| Rectangle::new([(x + 4, y - 6), (x + 16, y + 6)], RED.filled()));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font((FONT, 12))
        .draw()?;
    Ok(())
}
