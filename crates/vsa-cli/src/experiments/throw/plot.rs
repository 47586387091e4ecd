//! The PNG of `vsa throw`: the planned stiffness profile (the presets `d₁(t)`, `d₂(t)` of the
//! VSA, the SEA's constant preset for reference) above the planned link speeds `q̇₁(t)`,
//! `q̇₂(t)` of the VSA, the best SEA and the rigid arm. Drawn headless with plotters
//! (the shared `crate::plot` helpers).

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::config::{Resolved, ThrowVariant};
use super::run::Plan;
use crate::plot::{Area, DrawResult, SANS, TAB10, draw_png, err};

/// Image width (px).
pub const WIDTH_PX: u32 = 1200;
/// Image height (px).
pub const HEIGHT_PX: u32 = 900;

const VSA: RGBColor = TAB10[0];
const SEA: RGBColor = TAB10[3];
const RIGID: RGBColor = TAB10[2];

fn colour(v: ThrowVariant) -> RGBColor {
    match v {
        ThrowVariant::Vsa => VSA,
        ThrowVariant::Sea => SEA,
        ThrowVariant::Rigid => RIGID,
    }
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0);
    }
    let pad = 0.06 * (hi - lo).max(1e-3);
    (lo - pad, hi + pad)
}

type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn legend<'b>(chart: &mut Chart<'b, 'b>) -> DrawResult {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((SANS, 14))
        .draw()
        .map_err(err)
}

fn presets(area: &Area<'_>, r: &Resolved, plans: &[Plan], h: f64, n: usize) -> DrawResult {
    let d_max = r.arm.spring.preset_max_rad;
    let t_end = n as f64 * h;
    let mut chart = ChartBuilder::on(area)
        .caption(
            "Stiffness profile: the preset d(t) (planned servo state)",
            (SANS, 19),
        )
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(62)
        .build_cartesian_2d(0.0..t_end, -0.05 * d_max..1.08 * d_max)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time t (s)")
        .y_desc("preset d (rad)")
        .label_style((SANS, 14))
        .axis_desc_style((SANS, 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    for p in plans.iter().filter(|p| p.variant != ThrowVariant::Rigid) {
        let c = colour(p.variant);
        for j in 0..2 {
            let pts: Vec<(f64, f64)> = (0..=n)
                .filter_map(|k| p.presets(k).map(|d| (k as f64 * h, d[j])))
                .collect();
            let name = match p.preset_rad {
                Some(d) => format!("SEA (d = {d:.3} rad), joint {}", j + 1),
                None => format!("VSA, joint {}", j + 1),
            };
            if j == 0 {
                chart
                    .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                    .map_err(err)?
                    .label(name)
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            } else {
                chart
                    .draw_series(DashedLineSeries::new(pts, 7, 5, c.stroke_width(2)))
                    .map_err(err)?
                    .label(name)
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 8, y)], c.stroke_width(2))
                    });
            }
        }
    }
    legend(&mut chart)
}

fn speeds(area: &Area<'_>, plans: &[Plan], h: f64, n: usize) -> DrawResult {
    let t_end = n as f64 * h;
    let (lo, hi) = range(plans.iter().flat_map(|p| {
        (0..=n).flat_map(move |k| {
            let l = p.link(k);
            [l[2], l[3]]
        })
    }));
    let mut chart = ChartBuilder::on(area)
        .caption(
            "Link speeds dq/dt (planned); joint 1 solid, joint 2 dashed",
            (SANS, 19),
        )
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(62)
        .build_cartesian_2d(0.0..t_end, lo..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time t (s)")
        .y_desc("link speed dq/dt (rad/s)")
        .label_style((SANS, 14))
        .axis_desc_style((SANS, 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    for p in plans {
        let c = colour(p.variant);
        let base = match (p.variant, p.preset_rad) {
            (ThrowVariant::Sea, Some(d)) => format!("SEA (d = {d:.3} rad)"),
            (ThrowVariant::Rigid, _) => "rigid".to_owned(),
            _ => "VSA".to_owned(),
        };
        for j in 0..2 {
            let pts: Vec<(f64, f64)> = (0..=n).map(|k| (k as f64 * h, p.link(k)[2 + j])).collect();
            let name = format!("{base}, joint {}", j + 1);
            if j == 0 {
                chart
                    .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                    .map_err(err)?
                    .label(name)
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            } else {
                chart
                    .draw_series(DashedLineSeries::new(pts, 7, 5, c.stroke_width(2)))
                    .map_err(err)?
                    .label(name)
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 8, y)], c.stroke_width(2))
                    });
            }
        }
    }
    legend(&mut chart)
}

/// Draw the profiles of `plans` into the PNG `path` ([`WIDTH_PX`] × [`HEIGHT_PX`]).
pub fn plot_png(r: &Resolved, plans: &[Plan], path: &Path) -> Result<(), String> {
    if plans.is_empty() {
        return Err("no plan to draw".into());
    }
    let n = r.config.steps;
    let h = r.h_secs();
    draw_png(path, (WIDTH_PX, HEIGHT_PX), |root| {
        let root = root
            .titled(
                &format!(
                    "vsa throw: release at T = {} s (Braun et al. §VII, two qbmoves)",
                    r.config.horizon_secs
                ),
                (SANS, 22),
            )
            .map_err(err)?;
        let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 as i32 / 2);
        presets(&top, r, plans, h, n)?;
        speeds(&bottom, plans, h, n)
    })
}
