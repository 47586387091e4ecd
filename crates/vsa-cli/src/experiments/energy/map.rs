//! The energy-saving maps of D3.2.2 Fig. 11: the saving of the optimal spring against the stiff
//! actuator (SEA: `K → ∞`; PEA: the joint without a spring) over the amplitude `A` and the
//! frequency `ω` of `q_d = B + A sin ωt`, for SEA and PEA, `J₁` and `J₂`, on a single joint
//! (issue 13 item 5; `vsa energy sweep`'s library side, with the CSV of both gravity settings
//! and the PNG, is [`super::sweep`] and [`super::plot`]).
//!
//! Default joint: 0.135 kg at 0.1 m (a point mass, `M = mL²`), `J_m = 1e-5 kg m²`, no damping,
//! `B = 0`, gravity as eq. (62)-(63) write it (`mgL cos q`); [`MapConfig::gravity`] `= false` is
//! the horizontal joint (the paper does not say which it used).

use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};

use serde::Serialize;
use vsa_core::control::energy::coefficients::single_joint_coefficients;
use vsa_core::control::energy::dynamics::SingleJoint;
use vsa_core::control::energy::error::EnergyError;
use vsa_core::control::energy::optimal::{
    Cost, PreloadBounds, StiffnessBounds, pea_optimum, sea_optimum,
};
use vsa_core::control::energy::trajectory::Sinusoid;

/// The map's grid and joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapConfig {
    /// The load at the link's end (kg).
    pub mass_kg: f64,
    /// The link's length (m).
    pub length_m: f64,
    /// `J_m` (kg m²).
    pub motor_inertia_kg_m2: f64,
    /// Gravity (`mgL cos q`) or the horizontal joint.
    pub gravity: bool,
    /// `B` (rad).
    pub offset_rad: f64,
    /// `A` range (rad) and samples.
    pub amplitude_rad: (f64, f64, usize),
    /// `ω` range (rad/s) and samples.
    pub omega_rad_per_sec: (f64, f64, usize),
    /// Admissible stiffness (N m/rad).
    pub stiffness_range_nm_per_rad: (f64, f64),
    /// Samples of each cycle (the integrals are spectrally accurate on a periodic grid).
    pub samples: usize,
}

impl Default for MapConfig {
    fn default() -> Self {
        Self {
            mass_kg: 0.135,
            length_m: 0.1,
            motor_inertia_kg_m2: 1e-5,
            gravity: true,
            offset_rad: 0.0,
            amplitude_rad: (0.05, 1.5, 30),
            omega_rad_per_sec: (0.5, 10.0, 40),
            stiffness_range_nm_per_rad: (1e-4, 1e3),
            samples: 128,
        }
    }
}

/// One cell of a map.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Cell {
    /// `A` (rad).
    pub amplitude_rad: f64,
    /// `ω` (rad/s).
    pub omega_rad_per_sec: f64,
    /// `1 − J(optimum)/J(stiff)`, in `[0, 1]` (round-off within [`SAVING_ROUNDOFF`] clamped).
    pub saving_fraction: f64,
    /// `K̂` (N m/rad).
    pub stiffness_nm_per_rad: f64,
    /// `q̂_e` (rad), PEA only.
    pub preload_rad: Option<f64>,
}

/// One of the four maps.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SavingMap {
    /// [`MapConfig::gravity`] of the map: with gravity (`mgL cos q`) or horizontal.
    pub gravity: bool,
    /// `sea` or `pea`.
    pub actuation: &'static str,
    /// `j1` or `j2`.
    pub index: &'static str,
    /// Row-major over `(A, ω)`.
    pub cells: Vec<Cell>,
}

fn grid((lo, hi, n): (f64, f64, usize), i: usize) -> f64 {
    if n <= 1 {
        lo
    } else {
        lo + (hi - lo) * i as f64 / (n - 1) as f64
    }
}

impl MapConfig {
    /// The `A` grid (rad): [`MapConfig::amplitude_rad`]'s samples, evenly spaced, both ends
    /// included (one sample: the lower end).
    pub fn amplitudes_rad(&self) -> Vec<f64> {
        (0..self.amplitude_rad.2)
            .map(|i| grid(self.amplitude_rad, i))
            .collect()
    }

    /// The `ω` grid (rad/s), as [`MapConfig::amplitudes_rad`].
    pub fn omegas_rad_per_sec(&self) -> Vec<f64> {
        (0..self.omega_rad_per_sec.2)
            .map(|i| grid(self.omega_rad_per_sec, i))
            .collect()
    }
}

/// How far past `[0, 1]` a saving may stray by round-off and be clamped back (see
/// [`Cell::saving_fraction`]).
pub const SAVING_ROUNDOFF: f64 = 1e-9;

/// The core's saving with round-off past `[0, 1]` clamped. Both costs are integrals of squares
/// (`≥ 0`) and the stiff actuator is admissible in the limit (the optimum never costs more),
/// but the closed forms evaluate the optimal cost as a difference of cycle integrals, which
/// round-off can take a little below zero: a saving of `1 + 2.2e-15` was seen for the
/// horizontal SEA J₁ at `K = ω²M`, where the motor stands still. A value further than
/// [`SAVING_ROUNDOFF`] outside `[0, 1]` is kept as it is, for the tests to see.
fn saving(x: f64) -> f64 {
    if (1.0..=1.0 + SAVING_ROUNDOFF).contains(&x) {
        1.0
    } else if (-SAVING_ROUNDOFF..0.0).contains(&x) {
        0.0
    } else {
        x
    }
}

/// The four maps (SEA J₁, SEA J₂, PEA J₁, PEA J₂) of `c`.
pub fn saving_maps(c: &MapConfig) -> Result<Vec<SavingMap>, EnergyError> {
    saving_maps_until(c, &AtomicBool::new(false)).map(Option::unwrap_or_default)
}

/// [`saving_maps`], reading `stop` before every amplitude row: `Ok(None)` once it is set
/// (nothing partial is returned).
pub fn saving_maps_until(
    c: &MapConfig,
    stop: &AtomicBool,
) -> Result<Option<Vec<SavingMap>>, EnergyError> {
    let g = if c.gravity { 9.81 } else { 0.0 };
    let joint = SingleJoint::new(
        c.mass_kg * c.length_m * c.length_m,
        c.mass_kg * g * c.length_m,
        0.0,
    )?;
    let bounds = StiffnessBounds::new(
        c.stiffness_range_nm_per_rad.0,
        c.stiffness_range_nm_per_rad.1,
    )?;
    let mut maps: Vec<SavingMap> = [("sea", "j1"), ("sea", "j2"), ("pea", "j1"), ("pea", "j2")]
        .into_iter()
        .map(|(actuation, index)| SavingMap {
            gravity: c.gravity,
            actuation,
            index,
            cells: Vec::new(),
        })
        .collect();
    for ia in 0..c.amplitude_rad.2 {
        if stop.load(Ordering::Relaxed) {
            return Ok(None);
        }
        let a = grid(c.amplitude_rad, ia);
        for iw in 0..c.omega_rad_per_sec.2 {
            let w = grid(c.omega_rad_per_sec, iw);
            let traj = Sinusoid::new(c.offset_rad, a, w, 0.0)?;
            let (sea, pea) =
                single_joint_coefficients(&joint, &traj, c.motor_inertia_kg_m2, None, c.samples)?;
            let qe = PreloadBounds::new(c.offset_rad - a - 3.0, c.offset_rad + a + 3.0)?;
            for (m, cost) in [(0, Cost::SquaredPower), (1, Cost::SquaredTorque)] {
                let o = sea_optimum(&sea, cost, bounds)?;
                maps[m].cells.push(Cell {
                    amplitude_rad: a,
                    omega_rad_per_sec: w,
                    saving_fraction: saving(o.saving_fraction),
                    stiffness_nm_per_rad: o.stiffness_nm_per_rad,
                    preload_rad: None,
                });
                let p = pea_optimum(&pea, cost, bounds, qe)?;
                maps[2 + m].cells.push(Cell {
                    amplitude_rad: a,
                    omega_rad_per_sec: w,
                    saving_fraction: saving(p.saving_fraction),
                    stiffness_nm_per_rad: p.stiffness_nm_per_rad,
                    preload_rad: Some(p.preload_rad),
                });
            }
        }
    }
    Ok(Some(maps))
}

/// The header of [`csv`].
pub const CSV_HEADER: &str = "gravity,actuation,index,amplitude_rad,omega_rad_per_sec,saving_fraction,stiffness_nm_per_rad,preload_rad";

/// The maps as one tidy CSV, header [`CSV_HEADER`] (`gravity` is `true` or `false`; the
/// pre-load empty for the SEA; numbers in shortest round-trip form).
pub fn csv(maps: &[SavingMap]) -> String {
    let mut s =
        String::with_capacity(100 * (1 + maps.iter().map(|m| m.cells.len()).sum::<usize>()));
    s.push_str(CSV_HEADER);
    s.push('\n');
    for m in maps {
        for c in &m.cells {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{}",
                m.gravity,
                m.actuation,
                m.index,
                c.amplitude_rad,
                c.omega_rad_per_sec,
                c.saving_fraction,
                c.stiffness_nm_per_rad,
                c.preload_rad.map_or(String::new(), |q| q.to_string())
            );
        }
    }
    s
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn only_round_off_is_clamped() {
        assert_eq!(saving(1.0 + 2.2e-15), 1.0);
        assert_eq!(saving(-1e-12), 0.0);
        assert_eq!(saving(0.25), 0.25);
        assert_eq!(saving(1.1), 1.1);
        assert_eq!(saving(-0.01), -0.01);
    }

    #[test]
    fn the_maps_save_where_the_paper_says_and_never_lose() {
        let c = MapConfig {
            amplitude_rad: (0.05, 1.5, 6),
            omega_rad_per_sec: (0.5, 10.0, 8),
            ..MapConfig::default()
        };
        let maps = saving_maps(&c).unwrap();
        assert_eq!(maps.len(), 4);
        for m in &maps {
            assert_eq!(m.cells.len(), 48);
            for cell in &m.cells {
                // The stiff actuator is admissible in the limit: the optimum never costs more.
                assert!(
                    (0.0..=1.0).contains(&cell.saving_fraction),
                    "{} {}: {cell:?}",
                    m.actuation,
                    m.index
                );
                assert!(cell.stiffness_nm_per_rad.is_finite());
            }
        }
        // Horizontal, B = 0: the PEA spring at resonance K = ω²M cancels the inertial torque,
        // for any amplitude (§3.4.1): the saving is ~100 %.
        let flat = MapConfig {
            gravity: false,
            ..c
        };
        let maps = saving_maps(&flat).unwrap();
        let pea_j2 = &maps[3];
        let mm = flat.mass_kg * flat.length_m * flat.length_m;
        for cell in &pea_j2.cells {
            let w2m = cell.omega_rad_per_sec.powi(2) * mm;
            if w2m >= flat.stiffness_range_nm_per_rad.0 {
                assert!(cell.saving_fraction > 0.999, "{cell:?}");
                assert!(
                    (cell.stiffness_nm_per_rad - w2m).abs() < 1e-6 * w2m.max(1e-6),
                    "{cell:?}"
                );
            }
        }
        for m in &maps {
            let best = m
                .cells
                .iter()
                .map(|c| c.saving_fraction)
                .fold(0.0, f64::max);
            std::eprintln!("{} {}: best saving {best:.4}", m.actuation, m.index);
        }
        let text = csv(&maps);
        assert_eq!(text.lines().count(), 1 + 4 * 48);
        assert!(!text.contains("NaN"));
    }
}
