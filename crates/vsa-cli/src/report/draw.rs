//! Drawing a [`Figure`] as a PNG: panels stacked vertically, each with axes with units, a
//! light grid, a legend, its band and markers (plotters' bitmap backend, the vendored font of
//! `crate::plot`).

use std::path::{Path, PathBuf};

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use serde::Serialize;

use super::{Figure, Marker, Panel, Report, ReportError, Stroke};
use crate::plot::{Area, DrawResult, SANS, TAB10, draw_png, err};

/// Image width (px).
pub const WIDTH_PX: u32 = 1200;
/// Height of one panel (px).
pub const PANEL_HEIGHT_PX: u32 = 440;
/// Height of the figure's title strip (px).
pub const TITLE_HEIGHT_PX: u32 = 40;

/// A palette colour: matplotlib's `tab10` without its grey (every data colour is saturated).
fn colour(i: usize) -> RGBColor {
    let i = i % (TAB10.len() - 1);
    TAB10[if i >= 7 { i + 1 } else { i }]
}

/// A line's legend swatch at `$at`, 20 px long: solid, or two dashes when `$dashed`.
macro_rules! swatch {
    ($at:expr, $dashed:expr, $style:expr) => {{
        let (a, b) = if $dashed { (7, 13) } else { (10, 10) };
        EmptyElement::at($at)
            + PathElement::new([(0, 0), (a, 0)], $style)
            + PathElement::new([(b, 0), (20, 0)], $style)
    }};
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
    /// Each panel's legend entries as drawn, top to bottom (only what the panel draws: a
    /// series without points has none).
    pub legends: Vec<Vec<String>>,
    /// Each panel's legend box (`null` without a legend), placed where it hides no data.
    pub legend_areas_px: Vec<Option<PixelRect>>,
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
        out.push(draw_figure(f, path)?);
    }
    Ok(out)
}

/// Draws `f` as the PNG `path`.
fn draw_figure(f: &Figure, path: PathBuf) -> Result<PlotFile, ReportError> {
    let height = figure_height_px(f);
    let mut drawn = Vec::new();
    draw_png(&path, (WIDTH_PX, height), |root| {
        let root = root.titled(&f.title, (SANS, 22)).map_err(err)?;
        let parts = root.split_evenly((f.panels.len().max(1), 1));
        for (p, area) in f.panels.iter().zip(&parts) {
            drawn.push(panel(area, p)?);
        }
        Ok(())
    })
    .map_err(|message| ReportError::Plot {
        path: path.clone(),
        message,
    })?;
    Ok(PlotFile {
        path,
        width_px: WIDTH_PX,
        height_px: height,
        plot_areas_px: drawn.iter().map(|d| d.plot_area).collect(),
        legends: drawn.iter().map(|d| d.legend.clone()).collect(),
        legend_areas_px: drawn.iter().map(|d| d.legend_area).collect(),
    })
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

/// What a drawn panel is: its plotting area, its legend's entries and where the legend is
/// (image pixels).
#[derive(Debug, Clone, PartialEq)]
struct Drawn {
    plot_area: PixelRect,
    legend: Vec<String>,
    legend_area: Option<PixelRect>,
}

/// The label of a linear axis' tick: plotters' own format (the shortest decimals that show
/// the value, at least one), except that a value that prints as zero has no sign (a tick a
/// rounding error below 0 is not "-0.0").
pub(crate) fn tick_label(v: f64) -> String {
    let s = plotters::data::float::FloatPrettyPrinter {
        allow_scientific: false,
        min_decimal: 1,
        max_decimal: 5,
    }
    .print(v);
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_owned(),
        _ => s,
    }
}

/// The label of a tick on an axis of whole numbers (iterations): the integer, none between.
pub(crate) fn integer_tick_label(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        // `+ 0.0` turns -0 into 0.
        format!("{}", v.round() + 0.0)
    } else {
        String::new()
    }
}

/// The legend's entries of a panel, in the order they are listed: the band, then each series
/// that has a point to draw, then each distinct marker label. Only what is drawn is listed.
pub(crate) fn legend_entries(p: &Panel) -> Vec<String> {
    let mut out: Vec<String> = p.band.iter().map(|b| b.label.clone()).collect();
    out.extend(
        p.series
            .iter()
            .filter(|s| drawable(p, s))
            .map(|s| s.label.clone()),
    );
    let mut marks: Vec<&String> = Vec::new();
    for m in &p.markers {
        let (Marker::VLine { label, .. }
        | Marker::HLine { label, .. }
        | Marker::Point { label, .. }) = m;
        if !marks.contains(&label) {
            marks.push(label);
        }
    }
    out.extend(marks.into_iter().cloned());
    out
}

/// Whether a series has a point that can be drawn on the panel's axes.
fn drawable(p: &Panel, s: &super::Series) -> bool {
    s.points.iter().any(|&(x, y)| {
        let x = if p.log_x { x.log10() } else { x };
        let y = if p.log_y { y.log10() } else { y };
        x.is_finite() && y.is_finite()
    })
}

/// The chart of a panel before its ranges: the caption, margins and label areas.
fn chart_builder<'a, 'b>(
    area: &'a Area<'b>,
    title: &str,
) -> ChartBuilder<'a, 'b, BitMapBackend<'b>> {
    let mut b = ChartBuilder::on(area);
    b.caption(title, (SANS, 18))
        .margin(12)
        .margin_right(24)
        .x_label_area_size(44)
        .y_label_area_size(80);
    b
}

/// The size of a panel's plotting area (px) in an area of `size`: the same builder on a scratch
/// bitmap (it does not depend on the ranges).
fn plot_size(size: (u32, u32), title: &str) -> Result<(i32, i32), String> {
    let mut buf = vec![0u8; size.0 as usize * size.1 as usize * 3];
    let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
    let chart = chart_builder(&root, title)
        .build_cartesian_2d(0.0..1.0, 0.0..1.0)
        .map_err(err)?;
    let (w, h) = chart.plotting_area().dim_in_pixel();
    Ok((w as i32, h as i32))
}

/// The legend's font.
const LEGEND_FONT_PX: u32 = 13;
/// plotters' legend: the swatch column and the margin around the text (its defaults).
const LEGEND_SWATCH_PX: i32 = 30;
const LEGEND_MARGIN_PX: i32 = 10;
/// plotters' gap between a legend placed in a corner and the plotting area's edge.
const LEGEND_INSET_PX: i32 = 5;

/// The legend box's size (px) for `entries`, as plotters lays it out.
fn legend_size(entries: &[String]) -> Result<(i32, i32), String> {
    let font: TextStyle = (SANS, LEGEND_FONT_PX).into();
    let mut text = plotters::element::MultiLineText::<_, &str>::new((0, 0), &font);
    for e in entries {
        text.push_line(e.as_str());
    }
    let (w, h) = text.estimate_dimension().map_err(err)?;
    Ok((
        w + LEGEND_SWATCH_PX + 2 * LEGEND_MARGIN_PX,
        h + 2 * LEGEND_MARGIN_PX,
    ))
}

/// A segment in plotting-area pixels, with a half-width (a line's stroke, a dot's radius).
type Segment = ((f64, f64), (f64, f64), f64);

/// Whether the segment `a`–`b` comes within `r` px of the box `[x0, x1] × [y0, y1]`
/// (Liang–Barsky clipping against the box grown by `r`).
fn hits(((ax, ay), (bx, by), r): Segment, (x0, y0, x1, y1): (f64, f64, f64, f64)) -> bool {
    let (x0, y0, x1, y1) = (x0 - r, y0 - r, x1 + r, y1 + r);
    let (dx, dy) = (bx - ax, by - ay);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, ax - x0), (dx, x1 - ax), (-dy, ay - y0), (dy, y1 - ay)] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// Where the legend goes in a plotting area of `size` (px, from its top left) so that it hides
/// none of `data`: the first free one of the corners, then the edges' middles; `None` when
/// every place hides some.
fn free_place(size: (i32, i32), legend: (i32, i32), data: &[Segment]) -> Option<(i32, i32)> {
    let (w, h) = size;
    let (lw, lh) = legend;
    let (left, centre, right) = (LEGEND_INSET_PX, (w - lw) / 2, w - lw - LEGEND_INSET_PX);
    let (top, middle, bottom) = (LEGEND_INSET_PX, (h - lh) / 2, h - lh - LEGEND_INSET_PX);
    [
        (right, top),
        (left, top),
        (right, bottom),
        (left, bottom),
        (centre, top),
        (centre, bottom),
        (right, middle),
        (left, middle),
    ]
    .into_iter()
    .find(|&(x, y)| {
        let b = (
            f64::from(x),
            f64::from(y),
            f64::from(x + lw),
            f64::from(y + lh),
        );
        !data.iter().any(|&s| hits(s, b))
    })
}

/// Draws one panel into `area`.
fn panel(area: &Area<'_>, p: &Panel) -> Result<Drawn, String> {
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
    let (y_lo, data_top) = padded(ys, true);

    // The legend: where it hides no data; else above the data, with headroom made for it.
    let legend = legend_entries(p);
    let size = plot_size(area.dim_in_pixel(), &p.title)?;
    let (lw, lh) = if legend.is_empty() {
        (0, 0)
    } else {
        legend_size(&legend)?
    };
    let segments = |y_hi: f64| -> Vec<Segment> {
        let (w, h) = (f64::from(size.0), f64::from(size.1));
        let px = |x: f64, y: f64| {
            (
                (x - x_lo) / (x_hi - x_lo) * w,
                (y_hi - y) / (y_hi - y_lo) * h,
            )
        };
        let mut v = Vec::new();
        for s in p.series.iter() {
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .map(|&(x, y)| (tx(x), ty(y)))
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .map(|(x, y)| px(x, y))
                .collect();
            let r = if s.stroke == Stroke::Dots { 6.0 } else { 2.0 };
            if pts.len() == 1 || s.stroke == Stroke::Dots {
                v.extend(pts.iter().map(|&q| (q, q, r)));
            }
            v.extend(pts.windows(2).map(|w| (w[0], w[1], 2.0)));
        }
        for m in &p.markers {
            v.push(match *m {
                Marker::VLine { x, .. } => (px(tx(x), y_lo), px(tx(x), data_top), 1.0),
                Marker::HLine { y, .. } => (px(x_lo, ty(y)), px(x_hi, ty(y)), 1.0),
                Marker::Point { x, y, .. } => {
                    let q = px(tx(x), ty(y));
                    (q, q, 8.0)
                }
            });
        }
        v
    };
    let (y_hi, place) = if legend.is_empty() {
        (data_top, (0, 0))
    } else if let Some(at) = free_place(size, (lw, lh), &segments(data_top)) {
        (data_top, at)
    } else {
        // The data below the legend's bottom (and a gap); at most 70 % of the height given up.
        let free = f64::from(size.1 - lh - 2 * LEGEND_INSET_PX - 4).max(0.3 * f64::from(size.1));
        let y_hi = y_lo + (data_top - y_lo) * f64::from(size.1) / free;
        let at = free_place(size, (lw, lh), &segments(y_hi))
            .unwrap_or((size.0 - lw - LEGEND_INSET_PX, LEGEND_INSET_PX));
        (y_hi, at)
    };

    let mut chart = chart_builder(area, &p.title)
        .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)
        .map_err(err)?;
    // Tick labels of a logarithmic axis: more digits when the axis spans under a decade.
    let digits = |lo: f64, hi: f64| if hi - lo < 1.0 { 2 } else { 1 };
    let (dx, dy) = (digits(x_lo, x_hi), digits(y_lo, y_hi));
    let log_x_fmt = move |v: &f64| format!("{:.*e}", dx, 10f64.powf(*v));
    let log_y_fmt = move |v: &f64| format!("{:.*e}", dy, 10f64.powf(*v));
    let lin_fmt = |v: &f64| tick_label(*v);
    let int_fmt = |v: &f64| integer_tick_label(*v);
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .label_style((SANS, 14))
        .axis_desc_style((SANS, 15))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(215, 215, 215));
    if p.log_y {
        mesh.y_label_formatter(&log_y_fmt);
    } else {
        mesh.y_label_formatter(&lin_fmt);
    }
    if p.log_x {
        mesh.x_label_formatter(&log_x_fmt);
    } else if p.x_integers {
        // A label at each integer tick only, at most 11 ticks.
        let span = (x_hi.floor() - x_lo.ceil()).max(0.0) as usize + 1;
        mesh.x_labels(span.clamp(2, 11)).x_label_formatter(&int_fmt);
    } else {
        mesh.x_label_formatter(&lin_fmt);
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
    for s in p.series.iter().filter(|s| drawable(p, s)) {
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
            .legend(move |at| swatch!(at, stroke == Stroke::Dashed, c.stroke_width(2)));
    }
    // Vertical lines up to the data's top (not into the headroom made for the legend).
    markers(&mut chart, p, (x_lo, x_hi), (y_lo, data_top), (&tx, &ty))?;
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    let legend_area = if legend.is_empty() {
        None
    } else {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::Coordinate(place.0, place.1))
            .margin(LEGEND_MARGIN_PX as u32)
            .legend_area_size(LEGEND_SWATCH_PX as u32)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((SANS, LEGEND_FONT_PX))
            .draw()
            .map_err(err)?;
        Some(PixelRect {
            x0: xr.start + place.0,
            y0: yr.start + place.1,
            x1: xr.start + place.0 + lw,
            y1: yr.start + place.1 + lh,
        })
    };
    Ok(Drawn {
        plot_area: PixelRect {
            x0: xr.start,
            y0: yr.start,
            x1: xr.end,
            y1: yr.end,
        },
        legend,
        legend_area,
    })
}

/// The markers; each distinct label gets one legend entry.
fn markers<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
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
            drawn
                .label(label.as_str())
                .legend(move |at| swatch!(at, dashed, c.stroke_width(1)));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::{Marker, Panel, Series};
    use super::*;

    #[test]
    fn the_palette_is_tab10_without_its_grey() {
        let p: Vec<RGBColor> = (0..9).map(colour).collect();
        assert_eq!(p[..7], TAB10[..7]);
        assert_eq!(p[7..], TAB10[8..]);
        assert_eq!(colour(9), colour(0));
    }

    #[test]
    fn ticks_near_zero_have_no_sign() {
        // plotters' own format gives "-0.0" for a tick a rounding error below zero.
        let plotters = plotters::data::float::FloatPrettyPrinter {
            allow_scientific: false,
            min_decimal: 1,
            max_decimal: 5,
        };
        assert_eq!(plotters.print(-1e-17), "-0.0");
        for v in [-1e-17, -0.0, 0.0, 1e-17, -4e-6] {
            assert_eq!(tick_label(v), "0.0", "{v}");
        }
        assert_eq!(tick_label(-0.5), "-0.5");
        assert_eq!(tick_label(-0.05), "-0.05");
        assert_eq!(tick_label(2.0), "2.0");
        assert_eq!(tick_label(-10.0), "-10.0");
        assert_eq!(tick_label(0.25), "0.25");
        assert_eq!(integer_tick_label(-1e-12), "0");
        assert_eq!(integer_tick_label(3.0), "3");
        assert_eq!(integer_tick_label(0.5), "");
    }

    fn series(label: &str, points: Vec<(f64, f64)>) -> Series {
        Series {
            label: label.into(),
            points,
            colour: 0,
            stroke: Stroke::Solid,
        }
    }

    /// A panel like the kick's: a rising line, a series without points (a law without a
    /// plan), a dot at the top right (the planned final speed) and a switch line.
    fn kick_like() -> Panel {
        let mut p = Panel::new("speed", "t (s)", "v (rad/s)");
        p.series.push(series(
            "executed",
            (0..=100)
                .map(|i| (f64::from(i) / 10.0, f64::from(i) / 10.0))
                .collect(),
        ));
        p.series.push(series("planned", Vec::new()));
        p.markers.push(Marker::Point {
            x: 10.0,
            y: 10.0,
            label: "planned final".into(),
            colour: 3,
        });
        for x in [2.0, 6.0] {
            p.markers.push(Marker::VLine {
                x,
                label: "k switch".into(),
                colour: 3,
                dashed: true,
            });
        }
        p
    }

    #[test]
    fn the_legend_lists_what_is_drawn() {
        let p = kick_like();
        assert_eq!(
            legend_entries(&p),
            ["executed", "planned final", "k switch"],
            "no entry for the series without points, one per marker label"
        );
        let mut with_band = p.clone();
        with_band.band = Some(super::super::Band {
            lo: -1.0,
            hi: 1.0,
            label: "band".into(),
        });
        assert_eq!(legend_entries(&with_band)[0], "band");
        let dir = tempfile::tempdir().expect("tmp");
        let f = Figure {
            name: "k".into(),
            title: "k".into(),
            panels: vec![p.clone()],
        };
        let file = draw_figure(&f, dir.path().join("k.png")).expect("draws");
        assert_eq!(file.legends, vec![legend_entries(&p)]);
    }

    #[test]
    fn the_legend_hides_no_data() {
        let dir = tempfile::tempdir().expect("tmp");
        let f = Figure {
            name: "k".into(),
            title: "k".into(),
            panels: vec![kick_like()],
        };
        let file = draw_figure(&f, dir.path().join("k.png")).expect("draws");
        let plot = file.plot_areas_px[0];
        let legend = file.legend_areas_px[0].expect("a legend");
        // The dot at (10, 10): the plot's right edge, 1/22 of its height below its top (the y
        // range is padded by 5 % of 10 on each side).
        let dot = (
            plot.x1,
            plot.y0 + (f64::from(plot.y1 - plot.y0) / 22.0).round() as i32,
        );
        let near = |r: PixelRect, (x, y): (i32, i32), d: i32| {
            x >= r.x0 - d && x < r.x1 + d && y >= r.y0 - d && y < r.y1 + d
        };
        assert!(
            !near(legend, dot, 8),
            "legend {legend:?} over the dot {dot:?}"
        );
        // The line runs from the bottom left to the top right: the free corner is the top left.
        assert!(
            legend.x0 < plot.x0 + 20 && legend.y0 < plot.y0 + 20,
            "{legend:?} in {plot:?}"
        );

        // Data in every corner and along every edge: the legend gets headroom above the data.
        let mut p = Panel::new("full", "t", "y");
        p.series.push(series(
            "square wave",
            (0..=400)
                .map(|i| {
                    (
                        f64::from(i) / 40.0,
                        if (i / 10) % 2 == 0 { 0.0 } else { 1.0 },
                    )
                })
                .collect(),
        ));
        let f = Figure {
            name: "full".into(),
            title: "full".into(),
            panels: vec![p],
        };
        let file = draw_figure(&f, dir.path().join("full.png")).expect("draws");
        let plot = file.plot_areas_px[0];
        let legend = file.legend_areas_px[0].expect("a legend");
        // The wave's top (y = 1) is below the legend's bottom: its pixel row is found in the
        // image as the highest row with the series' colour.
        let img = image_rows(&dir.path().join("full.png"));
        let top = (plot.y0..plot.y1)
            .find(|&y| {
                (plot.x0..plot.x1)
                    .filter(|&x| !near(legend, (x, y), 0))
                    .any(|x| img(x, y) == [31, 119, 180])
            })
            .expect("the wave is drawn");
        assert!(
            top > legend.y1,
            "the wave's top row {top} under the legend {legend:?}"
        );
    }

    /// The pixels of a PNG as a lookup `(x, y) -> rgb`.
    fn image_rows(path: &Path) -> impl Fn(i32, i32) -> [u8; 3] + use<> {
        let decoder = png::Decoder::new(std::fs::File::open(path).expect("open"));
        let mut reader = decoder.read_info().expect("png");
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).expect("frame");
        let (w, ch) = (
            info.width as usize,
            if info.color_type == png::ColorType::Rgba {
                4
            } else {
                3
            },
        );
        move |x, y| {
            let i = (y as usize * w + x as usize) * ch;
            [buf[i], buf[i + 1], buf[i + 2]]
        }
    }
}
