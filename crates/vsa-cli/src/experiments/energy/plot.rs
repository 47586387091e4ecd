//! The PNG of `vsa energy sweep`: D3.2.2 Fig. 11's energy-saving maps, drawn headless with
//! plotters (bitmap backend, the vendored DejaVu Sans).
//!
//! Layout ([`WIDTH_PX`] × [`height_px`]): one row per gravity setting of the sweep (with
//! gravity `mgL cos q` on top, then the horizontal joint), four heat maps per row: SEA J₁,
//! SEA J₂, PEA J₁, PEA J₂. Each map has `ω` (rad/s) across and `A` (rad) up, one cell per
//! grid point coloured by the saving against the stiff actuator on one viridis scale from 0
//! to 100 % shared by every map (the colour bar at the right), a white ring on the cell of
//! the largest saving and, in its legend, that saving with its `K̂` (and the PEA's `q̂_e`).

use std::path::Path;

use plotters::prelude::*;

use super::map::SavingMap;
use super::sweep::{SweepData, SweepError};
use crate::plot::{Area, DrawResult, SANS, colour_bar, draw_png, err, half_step, viridis};

/// Image width (px).
pub const WIDTH_PX: u32 = 2000;
/// Height of one row of maps (px).
pub const ROW_HEIGHT_PX: u32 = 500;
/// Height of the title (px).
pub const TITLE_HEIGHT_PX: u32 = 50;
/// Width of the colour bar (px).
const BAR_WIDTH_PX: u32 = 110;

/// The image height for `rows` gravity settings (px).
pub fn height_px(rows: usize) -> u32 {
    TITLE_HEIGHT_PX + ROW_HEIGHT_PX * rows as u32
}

fn index_name(index: &str) -> &'static str {
    match index {
        "j1" => "J₁ = ∫(τ·dθ/dt)² dt",
        _ => "J₂ = ∫τ² dt",
    }
}

/// One map: the cells, the best cell's ring and its legend.
fn heatmap(area: &Area<'_>, data: &SweepData, m: &SavingMap) -> DrawResult {
    let (amps, ws) = (&data.amplitudes_rad, &data.omegas_rad_per_sec);
    let n_w = ws.len();
    let (ha, hw) = (half_step(amps), half_step(ws));
    let (x0, x1) = (ws[0] - hw, ws[n_w - 1] + hw);
    let (y0, y1) = (amps[0] - ha, amps[amps.len() - 1] + ha);
    let setting = if m.gravity {
        "with gravity"
    } else {
        "horizontal"
    };
    let title = format!(
        "{}, {}, {setting}",
        m.actuation.to_uppercase(),
        index_name(m.index)
    );
    let mut chart = ChartBuilder::on(area)
        .caption(title, (SANS, 17))
        .margin(8)
        .x_label_area_size(42)
        .y_label_area_size(52)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("frequency ω (rad/s)")
        .y_desc("amplitude A (rad)")
        .label_style((SANS, 13))
        .axis_desc_style((SANS, 14))
        .draw()
        .map_err(err)?;
    chart
        .draw_series(m.cells.iter().enumerate().map(|(i, c)| {
            let (ia, iw) = (i / n_w, i % n_w);
            let (a, w) = (amps[ia], ws[iw]);
            Rectangle::new(
                [(w - hw, a - ha), (w + hw, a + ha)],
                viridis(c.saving_fraction).filled(),
            )
        }))
        .map_err(err)?;
    let best = m.cells.iter().copied().reduce(|b, c| {
        if c.saving_fraction > b.saving_fraction {
            c
        } else {
            b
        }
    });
    if let Some(b) = best {
        let preload = b
            .preload_rad
            .map_or(String::new(), |q| format!(", q_e = {q:.3} rad"));
        let ring = ShapeStyle::from(&WHITE).stroke_width(2);
        chart
            .draw_series(std::iter::once(Circle::new(
                (b.omega_rad_per_sec, b.amplitude_rad),
                6,
                ring,
            )))
            .map_err(err)?
            .label(format!(
                "max {:.1} % at K = {:.4} N m/rad{preload}",
                100.0 * b.saving_fraction,
                b.stiffness_nm_per_rad
            ))
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, ring));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(BLACK.mix(0.55))
            .label_font((SANS, 12).into_font().color(&WHITE))
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

fn draw(root: &Area<'_>, data: &SweepData) -> DrawResult {
    let c = &data.config;
    let root = root
        .titled(
            &format!(
                "Energy saving against the stiff actuator (D3.2.2 Fig. 11): single joint, {} kg at {} m, J_m = {} kg m², q_d = {} + A sin ωt, K in [{}, {}] N m/rad",
                c.mass_kg,
                c.length_m,
                c.motor_inertia_kg_m2,
                c.offset_rad,
                c.k_min_nm_per_rad,
                c.k_max_nm_per_rad
            ),
            (SANS, 22),
        )
        .map_err(err)?;
    let (maps_area, bar_area) =
        root.split_horizontally(root.dim_in_pixel().0 as i32 - BAR_WIDTH_PX as i32);
    let rows = c.gravity_settings().len();
    for (area, m) in maps_area.split_evenly((rows, 4)).iter().zip(&data.maps) {
        heatmap(area, data, m)?;
    }
    colour_bar(
        &bar_area,
        0.0,
        100.0,
        "saving w.r.t. the stiff actuator (%)",
    )
}

/// Draws the maps of `data` into one PNG of [`WIDTH_PX`] × [`height_px`] (one row per
/// gravity setting) at `path` (see the [module docs](self) for the layout).
///
/// # Errors
/// [`SweepError::Plot`] (with the path) if the font cannot be registered, the data do not
/// have four maps per gravity setting on a grid of at least one point, or drawing or encoding
/// fails (e.g. an unwritable path).
pub fn plot_png(data: &SweepData, path: &Path) -> Result<(), SweepError> {
    let fail = |message: String| SweepError::Plot {
        path: path.to_owned(),
        message,
    };
    let rows = data.config.gravity_settings().len();
    let cells = data.amplitudes_rad.len() * data.omegas_rad_per_sec.len();
    if cells == 0 {
        return Err(fail("empty grid: nothing to plot".into()));
    }
    if data.maps.len() != 4 * rows || data.maps.iter().any(|m| m.cells.len() != cells) {
        return Err(fail(format!(
            "{} maps for {rows} gravity settings of {cells} cells: four per setting expected",
            data.maps.len()
        )));
    }
    draw_png(path, (WIDTH_PX, height_px(rows)), |root| draw(root, data)).map_err(fail)
}
