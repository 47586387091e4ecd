//! Small numeric helpers with bit-reproducible results on every target.
//!
//! Everything transcendental goes through the `libm` crate so that a host build (where `std`
//! would use the platform's C library) and a firmware build give identical bits.

/// `(sinh x, cosh x)` from a single `expm1` (accurate near 0, unlike `(eˣ − e⁻ˣ)/2`).
///
/// With `e = eˣ − 1` (for `x ≥ 0`): `sinh x = (e + e/(e + 1))/2`, `cosh x = sinh x + 1/(e + 1)`.
/// Odd symmetry gives `x < 0`.
#[inline]
pub fn sinh_cosh(x: f64) -> (f64, f64) {
    let ax = if x < 0.0 { -x } else { x };
    let e = libm::expm1(ax);
    let inv = 1.0 / (e + 1.0); // e^{-|x|}
    let s = 0.5 * (e + e * inv);
    let c = s + inv;
    (if x < 0.0 { -s } else { s }, c)
}

/// `acosh(x)` for `x ≥ 1` (via `libm`).
#[inline]
pub fn acosh(x: f64) -> f64 {
    libm::acosh(x)
}

/// `(sin x, cos x)` (via `libm`).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// Square root (IEEE-exact on every target).
#[inline]
pub fn sqrt(x: f64) -> f64 {
    libm::sqrt(x)
}

/// FNV-1a (64-bit) over 64-bit words — the bit patterns of `f64` values — rather than bytes: one
/// xor and one multiply per value. A cheap, portable fingerprint of a run, used to check that
/// the firmware and the host compute the same trajectory bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self::new()
    }
}

impl Fnv1a {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    /// The empty hash.
    pub const fn new() -> Self {
        Self(Self::OFFSET)
    }
    /// Mix in `x`'s bit pattern.
    pub fn write_f64(&mut self, x: f64) {
        self.write_u64(x.to_bits());
    }
    /// Mix in the word `x`: `h = (h ⊕ x)·p`.
    pub fn write_u64(&mut self, x: u64) {
        self.0 = (self.0 ^ x).wrapping_mul(Self::PRIME);
    }
    /// The hash so far.
    pub const fn finish(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinh_cosh_matches_libm() {
        for &x in &[-3.0, -1.0, -1e-9, 0.0, 1e-12, 0.3, 1.0, 5.0, 20.0] {
            let (s, c) = sinh_cosh(x);
            let (rs, rc) = (libm::sinh(x), libm::cosh(x));
            assert!(
                (s - rs).abs() <= 4e-16 * rs.abs().max(1e-300),
                "sinh {x}: {s} vs {rs}"
            );
            assert!((c - rc).abs() <= 4e-16 * rc, "cosh {x}: {c} vs {rc}");
        }
    }

    #[test]
    fn fnv1a_word_steps() {
        let mut h = Fnv1a::new();
        h.write_u64(0);
        assert_eq!(
            h.finish(),
            0xcbf2_9ce4_8422_2325_u64.wrapping_mul(0x0000_0100_0000_01b3)
        );
        let mut g = Fnv1a::new();
        g.write_f64(1.0);
        assert_ne!(g.finish(), h.finish());
        // Order matters.
        let (mut a, mut b) = (Fnv1a::new(), Fnv1a::new());
        a.write_u64(1);
        a.write_u64(2);
        b.write_u64(2);
        b.write_u64(1);
        assert_ne!(a.finish(), b.finish());
    }
}
