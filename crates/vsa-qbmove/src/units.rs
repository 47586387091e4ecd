//! Wire units to SI (fact sheet §4.2-4.3, §6). Positions go on the wire as
//! `(int16)(internal >> res)` with 65536 internal ticks per turn, so one wire tick is
//! `2π / 2^(16 − res)` rad (res = 1, the default: 32768 ticks per turn, ≈ 0.011°). Currents are mA.

use core::f64::consts::PI;

/// Default resolution shift after `CMD_INIT_MEM`.
pub const DEFAULT_RESOLUTION: u8 = 1;
/// Default maximum preset (wire ticks at res 1), overwritten by `CMD_CALIBRATE`.
pub const DEFAULT_MAX_STIFFNESS_TICKS: i32 = 3000;
/// Default position limits (wire ticks at res 1): ±15000 = ±164.8°.
pub const DEFAULT_POSITION_LIMIT_TICKS: i32 = 15000;
/// Encoder counts the sensor really resolves per turn (12 useful bits).
pub const SENSOR_COUNTS_PER_TURN: u32 = 4096;

/// Radians per wire tick at resolution shift `res` (0 … 8).
pub fn rad_per_tick(res: u8) -> f64 {
    PI / f64::from(1u32 << (15 - u32::from(res.min(8))))
}

/// Wire ticks → rad.
pub fn ticks_to_rad(ticks: i32, res: u8) -> f64 {
    f64::from(ticks) * rad_per_tick(res)
}

/// rad → wire ticks, rounded to nearest; `None` if outside `i16` (the wire's range) or not finite.
pub fn rad_to_ticks(rad: f64, res: u8) -> Option<i16> {
    let t = rad / rad_per_tick(res);
    if t.is_finite() && t >= f64::from(i16::MIN) - 0.5 && t < f64::from(i16::MAX) + 0.5 {
        let r = if t < 0.0 { t - 0.5 } else { t + 0.5 };
        Some(r as i16)
    } else {
        None
    }
}

/// mA → A.
pub fn ma_to_a(ma: i16) -> f64 {
    f64::from(ma) * 1e-3
}

/// A preset fraction in [0, 1] → the `CMD_SET_POS_STIFF` stiffness word (`fraction·32767`).
pub fn stiffness_fraction_to_word(fraction: f64) -> Option<i16> {
    if (0.0..=1.0).contains(&fraction) {
        Some((fraction * 32767.0 + 0.5) as i16)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolution_one_is_32768_ticks_per_turn() {
        assert!((ticks_to_rad(32768, 1) - 2.0 * PI).abs() < 1e-12);
        assert!((ticks_to_rad(15000, 1) - 2.876).abs() < 1e-3);
        assert!((ticks_to_rad(3000, 1) - 0.5752).abs() < 1e-4);
        assert_eq!(rad_to_ticks(ticks_to_rad(-1234, 1), 1), Some(-1234));
        assert_eq!(rad_to_ticks(7.0, 1), None);
        assert_eq!(rad_to_ticks(f64::NAN, 1), None);
        assert_eq!(stiffness_fraction_to_word(0.5), Some(16384));
        assert_eq!(stiffness_fraction_to_word(1.0), Some(32767));
        assert_eq!(stiffness_fraction_to_word(1.1), None);
        assert_eq!(ma_to_a(-25), -0.025);
    }
}
