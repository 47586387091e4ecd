//! What the PNG plots share (`vsa kick sweep`, `vsa energy sweep`): the vendored font, the
//! viridis colour map, grid cell edges, the colour bar. Drawn headless with plotters (bitmap
//! backend, no system fonts: DejaVu Sans is vendored in `assets/fonts/` with its licence and
//! registered from bytes once per process).

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

/// The vendored font (DejaVu Sans, Bitstream Vera licence: `assets/fonts/LICENSE`).
static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
static FONT_REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();

/// The font family every text uses.
pub(crate) const SANS: &str = "sans-serif";

/// A drawing area of the bitmap backend.
pub(crate) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
/// A drawing step: plotters' errors as their message.
pub(crate) type DrawResult = Result<(), String>;

/// A plotters error as its message.
pub(crate) fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Registers the vendored font as `sans-serif` (once per process).
fn register_font() -> Result<(), String> {
    FONT_REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(SANS, FontStyle::Normal, FONT)
                .map_err(|_| "the vendored DejaVuSans.ttf is not a usable font".to_owned())
        })
        .clone()
}

/// Registers the font, draws `draw` on a white bitmap of `size` (px) and encodes it as the
/// PNG `path`.
pub(crate) fn draw_png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area<'_>) -> DrawResult,
) -> DrawResult {
    register_font()?;
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    draw(&root)?;
    root.present().map_err(err)
}

/// matplotlib's `tab10` in its order (index 7 is its grey): the line colours of every plot.
pub(crate) const TAB10: [RGBColor; 10] = [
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

/// Viridis, five anchors, linearly interpolated; `x` in `[0, 1]` (clamped; not finite: 0).
pub(crate) fn viridis(x: f64) -> RGBColor {
    const A: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let x = if x.is_finite() {
        x.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let f = x * (A.len() - 1) as f64;
    let i = (f.floor() as usize).min(A.len() - 2);
    let u = f - i as f64;
    let mix = |a: f64, b: f64| (a + (b - a) * u).round() as u8;
    RGBColor(
        mix(A[i].0, A[i + 1].0),
        mix(A[i].1, A[i + 1].1),
        mix(A[i].2, A[i + 1].2),
    )
}

/// Half the spacing of a grid (for cell edges), 0 for fewer than two points.
pub(crate) fn half_step(v: &[f64]) -> f64 {
    if v.len() < 2 {
        0.0
    } else {
        0.5 * (v[v.len() - 1] - v[0]) / (v.len() - 1) as f64
    }
}

/// A vertical viridis colour bar over `[lo, hi]` (`lo < hi`) with the axis label `label`,
/// filling `area` (about 100 px wide).
pub(crate) fn colour_bar(area: &Area<'_>, lo: f64, hi: f64, label: &str) -> DrawResult {
    let mut bar = ChartBuilder::on(area)
        .margin_top(36)
        .margin_bottom(50)
        .margin_right(8)
        .y_label_area_size(62)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(err)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(label)
        .label_style((SANS, 13))
        .axis_desc_style((SANS, 14))
        .draw()
        .map_err(err)?;
    let steps = 120;
    bar.draw_series((0..steps).map(|i| {
        let a = lo + (hi - lo) * i as f64 / steps as f64;
        let b = lo + (hi - lo) * (i + 1) as f64 / steps as f64;
        let mid = 0.5 * (a + b);
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            viridis((mid - lo) / (hi - lo)).filled(),
        )
    }))
    .map_err(err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_clamps() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(-3.0), viridis(0.0));
        assert_eq!(viridis(7.0), viridis(1.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        assert_eq!(viridis(0.5), RGBColor(33, 145, 140));
    }

    #[test]
    fn tab10_is_matplotlibs() {
        assert_eq!(TAB10[0], RGBColor(31, 119, 180));
        assert_eq!(TAB10[7], RGBColor(127, 127, 127));
        assert_eq!(TAB10[9], RGBColor(23, 190, 207));
    }

    #[test]
    fn half_step_is_half_the_spacing() {
        assert_eq!(half_step(&[]), 0.0);
        assert_eq!(half_step(&[3.0]), 0.0);
        assert_eq!(half_step(&[1.0, 2.0, 3.0]), 0.5);
    }
}
