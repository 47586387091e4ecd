//! The PNG of `vsa kick sweep`: the VSA Kick paper's Figs. 2-6 (Garabini et al., ICRA 2012) in
//! one image, drawn headless with plotters (bitmap backend, no system fonts: DejaVu Sans is
//! vendored in `assets/fonts/` with its licence and registered from bytes once).
//!
//! Layout ([`WIDTH_PX`] × [`HEIGHT_PX`]): top row, Figs. 2, 3, 4 as heatmaps of the one-switch
//! SEA's `q̇(T)` over `(T, ω)` (models P, S, A; Table I), each with its own colour scale, grey
//! where there is no plan, and the paper's upper bound contour (the free-time optimum `T*(ω)`,
//! S and A only) in white; bottom row, Fig. 5 (the constrained SEA's iso-`T` curves over `ω`,
//! §III-B, with each `T`'s optimal constant stiffness as a dot and the unconstrained free-time
//! optima of models S and A dashed) and Fig. 6 (over `T`: the VSA of Theorem 1, the search with
//! `θ` and `k` free, the SEA at `k_max`; `T_t` dotted).

use std::path::Path;

use plotters::prelude::*;
use vsa_core::control::kick::sea::SeaModel;

use super::sweep::{SeaGrid, SweepData, SweepError};
use crate::plot::{Area, DrawResult, SANS, TAB10, colour_bar, draw_png, err, half_step, viridis};

/// Image width (px).
pub const WIDTH_PX: u32 = 1800;
/// Image height (px).
pub const HEIGHT_PX: u32 = 1100;

/// Consecutive runs of present points (a `None` or a point outside `[y_lo, y_hi]` breaks a
/// line).
fn runs(
    points: impl Iterator<Item = (f64, Option<f64>)>,
    y_lo: f64,
    y_hi: f64,
) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur = Vec::new();
    for (x, y) in points {
        match y.filter(|y| y.is_finite() && *y >= y_lo && *y <= y_hi) {
            Some(y) => cur.push((x, y)),
            None => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

fn figure_title(model: SeaModel) -> &'static str {
    match model {
        SeaModel::Position => "Fig. 2: SEA, position input (P)",
        SeaModel::Speed => "Fig. 3: SEA, speed input (S)",
        SeaModel::Acceleration => "Fig. 4: SEA, acceleration input (A)",
    }
}

/// Figs. 2-4: one heatmap with its colour bar.
fn heatmap(area: &Area<'_>, data: &SweepData, grid: &SeaGrid) -> DrawResult {
    let ts = &data.terminal_times_secs;
    let ws = &data.omegas_rad_per_sec;
    let n_w = ws.len();
    let (ht, hw) = (half_step(ts), half_step(ws));
    let (x0, x1) = (ts[0] - ht, ts[ts.len() - 1] + ht);
    let (y0, y1) = (ws[0] - hw, ws[n_w - 1] + hw);
    let values = grid.final_speed_rad_per_sec.iter().flatten().copied();
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo.min(0.0), hi)
    } else {
        (0.0, 1.0)
    };
    let scale = |v: f64| (v - lo) / (hi - lo);

    let (map_area, bar_area) = area.split_horizontally(area.dim_in_pixel().0 as i32 - 105);
    let bound = match grid.model {
        SeaModel::Position => format!("θ_max = {:.4}", grid.u_max),
        _ => format!("{}", grid.u_max),
    };
    let title = format!(
        "{}, u_max = {bound} {}",
        figure_title(grid.model),
        grid.model.u_max_unit()
    );
    let mut chart = ChartBuilder::on(&map_area)
        .caption(title, (SANS, 19))
        .margin(8)
        .x_label_area_size(42)
        .y_label_area_size(58)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("terminal time T (s)")
        .y_desc("ω = √(k/m) (rad/s)")
        .label_style((SANS, 14))
        .axis_desc_style((SANS, 15))
        .draw()
        .map_err(err)?;
    let grey = RGBColor(200, 200, 200);
    chart
        .draw_series(ts.iter().enumerate().flat_map(|(i_t, &t)| {
            ws.iter().enumerate().map(move |(i_w, &w)| {
                let colour = match grid.at(i_t, i_w, n_w) {
                    Some(v) => viridis(scale(v)),
                    None => grey,
                };
                Rectangle::new([(t - ht, w - hw), (t + ht, w + hw)], colour.filled())
            })
        }))
        .map_err(err)?;
    // The upper bound contour: (T*(ω), ω) inside the plotted T range.
    let contour = runs(
        grid.upper_bound
            .iter()
            .zip(ws)
            .map(|(p, &w)| (w, p.map(|p| p.terminal_time_secs))),
        x0,
        x1,
    );
    let mut labelled = false;
    for run in contour {
        let series = chart
            .draw_series(LineSeries::new(
                run.into_iter().map(|(w, t)| (t, w)),
                WHITE.stroke_width(3),
            ))
            .map_err(err)?;
        if !labelled {
            series
                .label("free-time optimum T*(ω) (upper bound contour)")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], WHITE.stroke_width(3)));
            labelled = true;
        }
    }
    if !labelled && grid.upper_bound.iter().all(Option::is_none) {
        // Model P: no interior free-time optimum (the speed grows with ωT).
        chart
            .draw_series(std::iter::once(PathElement::new(
                [(x0, y1), (x0, y1)],
                TRANSPARENT,
            )))
            .map_err(err)?
            .label("no free-time optimum (speed grows with ωT)")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], TRANSPARENT));
        labelled = true;
    }
    if labelled {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(BLACK.mix(0.55))
            .label_font((SANS, 13).into_font().color(&WHITE))
            .draw()
            .map_err(err)?;
    }

    // The colour bar.
    colour_bar(&bar_area, lo, hi, "final speed dq/dt(T) (rad/s)")
}

/// Line colours of the Fig. 5 curves and Fig. 6 series.
const COLOURS: [RGBColor; 8] = [
    TAB10[0], TAB10[1], TAB10[2], TAB10[3], TAB10[4], TAB10[5], TAB10[6], TAB10[7],
];

fn max_of<'a>(it: impl Iterator<Item = &'a Option<f64>>) -> f64 {
    it.flatten()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
}

/// Fig. 5: the constrained SEA over ω, one line per iso-T, with the optima and the
/// unconstrained free-time optima of models S and A.
fn fig5(area: &Area<'_>, data: &SweepData) -> DrawResult {
    let ws = &data.constrained_omegas_rad_per_sec;
    let (x0, x1) = (ws[0], ws[ws.len() - 1]);
    let top = data
        .constrained
        .iter()
        .map(|c| {
            max_of(c.final_speed_rad_per_sec.iter())
                .max(c.optimum.map_or(0.0, |o| o.final_speed_rad_per_sec))
        })
        .fold(0.0, f64::max);
    let y1 = if top > 0.0 { 1.5 * top } else { 1.0 };
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "Fig. 5: SEA, acceleration input, |θ| ≤ {:.4} rad, |dθ/dt| ≤ {} rad/s, |d²θ/dt²| ≤ {} rad/s² (one reversal)",
                data.config.theta_max_rad,
                data.config.theta_dot_max_rad_per_sec,
                data.config.theta_ddot_max_rad_per_sec2
            ),
            (SANS, 19),
        )
        .margin(10)
        .x_label_area_size(42)
        .y_label_area_size(58)
        .build_cartesian_2d(x0..x1, 0.0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("ω = √(k/m) (rad/s)")
        .y_desc("final speed dq/dt(T) (rad/s)")
        .label_style((SANS, 14))
        .axis_desc_style((SANS, 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    for (i, c) in data.constrained.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let mut labelled = false;
        for run in runs(
            ws.iter()
                .copied()
                .zip(c.final_speed_rad_per_sec.iter().copied()),
            0.0,
            y1,
        ) {
            let s = chart
                .draw_series(LineSeries::new(run, colour.stroke_width(2)))
                .map_err(err)?;
            if !labelled {
                s.label(format!("T = {} s", c.terminal_time_secs))
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                labelled = true;
            }
        }
        if let Some(o) = c.optimum {
            chart
                .draw_series(std::iter::once(Circle::new(
                    (o.omega_rad_per_sec, o.final_speed_rad_per_sec),
                    5,
                    colour.filled(),
                )))
                .map_err(err)?;
        }
    }
    // The unconstrained free-time optima over ω (the paper's dashed lines).
    let grid_ws = &data.omegas_rad_per_sec;
    for (model, colour) in [
        (SeaModel::Speed, RGBColor(90, 90, 90)),
        (SeaModel::Acceleration, RGBColor(0, 0, 0)),
    ] {
        let grid = data.sea_grid(model);
        let mut labelled = false;
        for run in runs(
            grid_ws
                .iter()
                .copied()
                .zip(
                    grid.upper_bound
                        .iter()
                        .map(|p| p.map(|p| p.final_speed_rad_per_sec)),
                )
                .filter(|(w, _)| *w >= x0 && *w <= x1),
            0.0,
            y1,
        ) {
            let s = chart
                .draw_series(DashedLineSeries::new(run, 8, 5, colour.stroke_width(1)))
                .map_err(err)?;
            if !labelled {
                let name = match model {
                    SeaModel::Speed => "free-time optimum, model S (4·u_max)",
                    _ => "free-time optimum, model A",
                };
                s.label(name).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(1))
                });
                labelled = true;
            }
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((SANS, 13))
        .draw()
        .map_err(err)?;
    Ok(())
}

/// One Fig. 6 line: its label, `T`s, speeds, colour, and whether the points get markers.
type Series<'a> = (&'a str, &'a [f64], &'a [Option<f64>], RGBColor, bool);

/// Fig. 6: the VSA (Theorem 1), θ and k free, and the SEA at k_max, over T.
fn fig6(area: &Area<'_>, data: &SweepData) -> DrawResult {
    let ts = &data.terminal_times_secs;
    let v = &data.vsa;
    let (x0, x1) = (ts[0], ts[ts.len() - 1]);
    let top = max_of(v.theorem_1_rad_per_sec.iter())
        .max(max_of(v.sea_k_max_rad_per_sec.iter()))
        .max(max_of(v.free_rad_per_sec.iter()));
    let y1 = if top > 0.0 { 1.08 * top } else { 1.0 };
    let cfg = &data.config;
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "Fig. 6: VSA vs SEA (θ_max = {:.4} rad, ω_max = {:.3}, ω_min = {:.3} rad/s)",
                cfg.theta_max_rad,
                v.omega_max_rad_per_sec,
                (cfg.k_min_nm_per_rad / cfg.inertia_kg_m2).sqrt()
            ),
            (SANS, 19),
        )
        .margin(10)
        .x_label_area_size(42)
        .y_label_area_size(58)
        .build_cartesian_2d(x0..x1, 0.0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("terminal time T (s)")
        .y_desc("final speed dq/dt(T) (rad/s)")
        .label_style((SANS, 14))
        .axis_desc_style((SANS, 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    let series: [Series<'_>; 3] = [
        (
            "VSA, Theorem 1 (θ, k bang-bang, one θ switch)",
            ts,
            &v.theorem_1_rad_per_sec,
            COLOURS[0],
            false,
        ),
        (
            "VSA, θ(t) and k(t) free (search, lower bound)",
            &v.free_terminal_times_secs,
            &v.free_rad_per_sec,
            COLOURS[2],
            true,
        ),
        (
            "SEA at k = k_max (Table I, P)",
            ts,
            &v.sea_k_max_rad_per_sec,
            COLOURS[3],
            false,
        ),
    ];
    for (name, xs, ys, colour, markers) in series {
        let mut labelled = false;
        for run in runs(xs.iter().copied().zip(ys.iter().copied()), 0.0, y1) {
            if markers {
                chart
                    .draw_series(run.iter().map(|&p| Circle::new(p, 4, colour.filled())))
                    .map_err(err)?;
            }
            let s = chart
                .draw_series(LineSeries::new(run, colour.stroke_width(2)))
                .map_err(err)?;
            if !labelled {
                s.label(name).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2))
                });
                labelled = true;
            }
        }
    }
    let tt = v.transition_time_secs;
    if tt >= x0 && tt <= x1 {
        chart
            .draw_series(DashedLineSeries::new(
                [(tt, 0.0), (tt, y1)],
                4,
                4,
                BLACK.stroke_width(1),
            ))
            .map_err(err)?
            .label(format!("T_t = π√(m/k_max) = {tt:.3} s"))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(1)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((SANS, 13))
        .draw()
        .map_err(err)?;
    Ok(())
}

fn draw(root: &Area<'_>, data: &SweepData) -> DrawResult {
    let root = root
        .titled(
            "The VSA kick (Garabini et al., ICRA 2012): final link speed dq/dt at the terminal time T, with q(T) = 0",
            (SANS, 24),
        )
        .map_err(err)?;
    let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 as i32 / 2);
    for (area, grid) in top.split_evenly((1, 3)).iter().zip(&data.sea) {
        heatmap(area, data, grid)?;
    }
    let halves = bottom.split_evenly((1, 2));
    fig5(&halves[0], data)?;
    fig6(&halves[1], data)
}

/// Draws Figs. 2-6 of `data` into one PNG of [`WIDTH_PX`] × [`HEIGHT_PX`] at `path` (see the
/// [module docs](self) for the panels).
///
/// # Errors
/// [`SweepError::Plot`] (with the path) if the font cannot be registered or drawing or
/// encoding fails (e.g. an unwritable path).
pub fn plot_png(data: &SweepData, path: &Path) -> Result<(), SweepError> {
    let fail = |message: String| SweepError::Plot {
        path: path.to_owned(),
        message,
    };
    if data.terminal_times_secs.is_empty()
        || data.omegas_rad_per_sec.is_empty()
        || data.constrained_omegas_rad_per_sec.is_empty()
    {
        return Err(fail("empty grid: nothing to plot".into()));
    }
    draw_png(path, (WIDTH_PX, HEIGHT_PX), |root| draw(root, data)).map_err(fail)
}
