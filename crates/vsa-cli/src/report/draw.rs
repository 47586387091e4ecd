//! Drawing a [`Figure`] as a PNG: panels stacked vertically, each with axes with units, a
//! light grid, a legend, its band and markers (plotters' bitmap backend, the vendored font of
//! `crate::plot`).

use std::path::{Path, PathBuf};

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use serde::Serialize;

use super::{Figure, Marker, Panel, Report, ReportError, Stroke};
use crate::plot::{Area, DrawResult, SANS, draw_png, err};

/// Image width (px).
pub const WIDTH_PX: u32 = 1200;
/// Height of one panel (px).
pub const PANEL_HEIGHT_PX: u32 = 440;
/// Height of the figure's title strip (px).
pub const TITLE_HEIGHT_PX: u32 = 40;

/// matplotlib's `tab10` without its grey (every data colour is saturated).
const PALETTE: [RGBColor; 9] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// A rectangle of pixels, `[x0, x1) × [y0, y1)` from the image's top left.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct PixelRect {
    /// Left.
    pub x0: i32,
    /// Top.
    pub y0: i32,
    /// Right (exclusive).
    pub x1: i32,
    /// Bottom (exclusive).
    pub y1: i32,
}

/// A PNG written by [`write_pngs`], with where its panels' plotting areas are.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlotFile {
    /// The file.
    pub path: PathBuf,
    /// Its width (px).
    pub width_px: u32,
    /// Its height (px).
    pub height_px: u32,
    /// Each panel's plotting area (inside the axes), top to bottom.
    pub plot_areas_px: Vec<PixelRect>,
}

/// The height of a figure's image (px).
pub fn figure_height_px(f: &Figure) -> u32 {
    TITLE_HEIGHT_PX + PANEL_HEIGHT_PX * f.panels.len().max(1) as u32
}

/// Writes one PNG per figure of `report` into `dir` (created if missing), named
/// `<figure name>.png`.
pub fn write_pngs(report: &Report, dir: &Path) -> Result<Vec<PlotFile>, ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Write {
        path: dir.to_owned(),
        source,
    })?;
    let mut out = Vec::new();
    for f in &report.figures {
        let path = dir.join(format!("{}.png", f.name));
        let height = figure_height_px(f);
        let mut areas = Vec::new();
        draw_png(&path, (WIDTH_PX, height), |root| {
            let root = root.titled(&f.title, (SANS, 22)).map_err(err)?;
            let parts = root.split_evenly((f.panels.len().max(1), 1));
            for (p, area) in f.panels.iter().zip(&parts) {
                areas.push(panel(area, p)?);
            }
            Ok(())
        })
        .map_err(|message| ReportError::Plot {
            path: path.clone(),
            message,
        })?;
        out.push(PlotFile {
            path,
            width_px: WIDTH_PX,
            height_px: height,
            plot_areas_px: areas,
        });
    }
    Ok(out)
}

/// The smallest and largest finite values, padded by 5 % (a flat range gets ±0.5, or ±5 %).
fn padded(values: impl Iterator<Item = f64>, pad: bool) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
        let d = if lo == 0.0 { 0.5 } else { 0.05 * lo.abs() };
        return (lo - d, hi + d);
    }
    if pad {
        let d = 0.05 * (hi - lo);
        (lo - d, hi + d)
    } else {
        (lo, hi)
    }
}

type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws one panel into `area`; returns its plotting area in image pixels.
fn panel(area: &Area<'_>, p: &Panel) -> Result<PixelRect, String> {
    let ty = |y: f64| if p.log_y { y.log10() } else { y };
    let tx = |x: f64| if p.log_x { x.log10() } else { x };
    let xs = p
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|q| tx(q.0)))
        .chain(p.markers.iter().filter_map(|m| match m {
            Marker::VLine { x, .. } | Marker::Point { x, .. } => Some(tx(*x)),
            Marker::HLine { .. } => None,
        }));
    let (x_lo, x_hi) = padded(xs, false);
    let ys = p
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|q| ty(q.1)))
        .chain(p.markers.iter().filter_map(|m| match m {
            Marker::HLine { y, .. } | Marker::Point { y, .. } => Some(ty(*y)),
            Marker::VLine { .. } => None,
        }))
        .chain(p.band.iter().flat_map(|b| [ty(b.lo), ty(b.hi)]));
    let (y_lo, y_hi) = padded(ys, true);
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (SANS, 18))
        .margin(12)
        .margin_right(24)
        .x_label_area_size(44)
        .y_label_area_size(80)
        .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)
        .map_err(err)?;
    // Tick labels of a logarithmic axis: more digits when the axis spans under a decade.
    let digits = |lo: f64, hi: f64| if hi - lo < 1.0 { 2 } else { 1 };
    let (dx, dy) = (digits(x_lo, x_hi), digits(y_lo, y_hi));
    let log_x_fmt = move |v: &f64| format!("{:.*e}", dx, 10f64.powf(*v));
    let log_y_fmt = move |v: &f64| format!("{:.*e}", dy, 10f64.powf(*v));
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .label_style((SANS, 14))
        .axis_desc_style((SANS, 15))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(215, 215, 215));
    if p.log_y {
        mesh.y_label_formatter(&log_y_fmt);
    }
    if p.log_x {
        mesh.x_label_formatter(&log_x_fmt);
    }
    mesh.draw().map_err(err)?;
    if let Some(b) = &p.band {
        let c = RGBColor(44, 160, 44);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x_lo, ty(b.lo)), (x_hi, ty(b.hi))],
                c.mix(0.12).filled(),
            )))
            .map_err(err)?
            .label(b.label.as_str())
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 20, y + 5)], c.mix(0.3).filled())
            });
    }
    for s in &p.series {
        let c = colour(s.colour);
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .map(|&(x, y)| (tx(x), ty(y)))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        let drawn = match s.stroke {
            Stroke::Solid => chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                .map_err(err)?,
            Stroke::Dashed => chart
                .draw_series(DashedLineSeries::new(pts, 8, 5, c.stroke_width(2)))
                .map_err(err)?,
            Stroke::Dots => {
                chart
                    .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                    .map_err(err)?;
                chart
                    .draw_series(pts.into_iter().map(|q| Circle::new(q, 5, c.filled())))
                    .map_err(err)?
            }
        };
        let stroke = s.stroke;
        drawn
            .label(s.label.as_str())
            .legend(move |(x, y)| match stroke {
                Stroke::Dashed => PathElement::new([(x, y), (x + 8, y)], c.stroke_width(2)),
                _ => PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2)),
            });
    }
    markers(&mut chart, p, (x_lo, x_hi), (y_lo, y_hi), (&tx, &ty))?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((SANS, 13))
        .draw()
        .map_err(err)?;
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    Ok(PixelRect {
        x0: xr.start,
        y0: yr.start,
        x1: xr.end,
        y1: yr.end,
    })
}

/// The markers; each distinct label gets one legend entry.
fn markers(
    chart: &mut Chart<'_, '_>,
    p: &Panel,
    (x_lo, x_hi): (f64, f64),
    (y_lo, y_hi): (f64, f64),
    (tx, ty): (&dyn Fn(f64) -> f64, &dyn Fn(f64) -> f64),
) -> DrawResult {
    let mut labelled: Vec<&str> = Vec::new();
    for m in &p.markers {
        let (label, c, dashed, pts) = match m {
            Marker::VLine {
                x,
                label,
                colour: c,
                dashed,
            } => (
                label,
                colour(*c),
                *dashed,
                vec![(tx(*x), y_lo), (tx(*x), y_hi)],
            ),
            Marker::HLine {
                y,
                label,
                colour: c,
                dashed,
            } => (
                label,
                colour(*c),
                *dashed,
                vec![(x_lo, ty(*y)), (x_hi, ty(*y))],
            ),
            Marker::Point {
                x,
                y,
                label,
                colour: c,
            } => {
                let c = colour(*c);
                chart
                    .draw_series(std::iter::once(Circle::new(
                        (tx(*x), ty(*y)),
                        7,
                        BLACK.stroke_width(2),
                    )))
                    .map_err(err)?;
                let drawn = chart
                    .draw_series(std::iter::once(Circle::new(
                        (tx(*x), ty(*y)),
                        5,
                        c.filled(),
                    )))
                    .map_err(err)?;
                if !labelled.contains(&label.as_str()) {
                    labelled.push(label);
                    drawn
                        .label(label.as_str())
                        .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
                }
                continue;
            }
        };
        let drawn = if dashed {
            chart
                .draw_series(DashedLineSeries::new(pts, 6, 4, c.stroke_width(1)))
                .map_err(err)?
        } else {
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(1)))
                .map_err(err)?
        };
        if !labelled.contains(&label.as_str()) {
            labelled.push(label);
            drawn.label(label.as_str()).legend(move |(x, y)| {
                PathElement::new(
                    [(x, y), (x + if dashed { 8 } else { 20 }, y)],
                    c.stroke_width(1),
                )
            });
        }
    }
    Ok(())
}
