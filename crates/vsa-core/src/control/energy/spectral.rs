//! Spectral differentiation of a sampled periodic cycle, `no_std` and allocation-free on
//! caller-owned buffers: the `ḟ, f̈` of D3.2.2 eq. (42)-(44) when `f` is only known at samples
//! (a model evaluated on a grid, or a measured torque `f_a(t)`, §3.6.1).
//!
//! # Method
//! A cycle of `n` samples `x_i = x(iT/n)` (the end point `t = T` is the start and is not
//! repeated) has the discrete Fourier transform `X_b = Σ_i x_i e^{−2πi b i/n}`. Bin `b` is the
//! harmonic `h = b` for `b < n/2` and `h = b − n` for `b > n/2`, at `ν_h = 2πh/T`; the `k`-th
//! derivative of the trigonometric interpolant is the inverse transform of `(iν_h)^k X_b`.
//! This is exact for a band-limited cycle (harmonics `< n/2`) and spectrally accurate for a
//! smooth one.
//!
//! - **Nyquist bin** (`b = n/2`, even `n`): its interpolant `cos(πnt/T)` is real only for even
//!   `k`, so for odd `k` the bin is set to zero (the usual convention: the derivative stays
//!   real and the operator stays antisymmetric); for even `k` it is multiplied by
//!   `(−1)^{k/2} ν^k`.
//! - **Low-pass** (the model-free differentiator): with a cut-off `H`, every bin with `|h| > H`
//!   is zeroed before differentiating, so noise above the `H`-th harmonic — which the `k`-th
//!   derivative would amplify by `ν^k` — is removed. Choose `H` above the task's harmonics and
//!   well below `n/2`.
//!
//! # The FFT
//! A mixed-radix Stockham autosort FFT (no bit reversal; it ping-pongs between the data and a
//! scratch buffer) with radix-4, 2, 3, 5 and 7 stages (hand-written butterflies for 2, 3, 4, 5;
//! the 7-point DFT directly). Accepted lengths are `n ≥ 8` with no
//! prime factor above 7 (`2^a 3^b 5^c 7^d`: 1024, 4096, 10 000, 6000, …); any other length is
//! [`EnergyError::UnsupportedLength`]. The `n` twiddles `e^{−2πij/n}` live in a caller-owned
//! table filled once by [`Fft::new`].
//!
//! A real signal's transform and a real result's inverse use one `n/2`-point complex FFT each
//! (even `n ≥ 16`; the even and odd samples packed as real and imaginary parts), so
//! [`SpectralDifferentiator::derivatives`] costs one half-length forward, one full-length inverse
//! (`ẋ + iẍ`) and, with a low-pass, one half-length inverse (`x`).
//!
//! Stage with radix `p` after `L` points have been combined (`L' = pL`, `r' = n/L'`): with the
//! partial transforms stored at `y[k + L s]`,
//! `y'[k + Lq + L's'] = Σ_{m<p} ω_p^{mq} ω_{L'}^{mk} y[k + L(s' + r'm)]`, `ω_N = e^{−2πi/N}`.

use nalgebra::Complex;

use crate::error::positive;
use crate::math::sin_cos;

use super::error::{EnergyError, check_len, check_samples};

type C = Complex<f64>;

/// The most stages an accepted length can have (`n < 2^64` in radix ≥ 2).
const MAX_STAGES: usize = 64;

/// A planned FFT of one length, over a caller-owned twiddle table.
#[derive(Clone, Copy, Debug)]
pub struct Fft<'a> {
    /// `e^{−2πij/N}` for the table's length `N`, a multiple of `n`.
    twiddles: &'a [C],
    n: usize,
    radices: [u8; MAX_STAGES],
    stages: usize,
}

/// The stages of an `n`-point FFT, or `None` if `n` has a prime factor above 7.
fn factor(n: usize) -> Option<([u8; MAX_STAGES], usize)> {
    let mut radices = [0u8; MAX_STAGES];
    let mut stages = 0;
    let mut rest = n;
    for p in [4usize, 2, 3, 5, 7] {
        while rest.is_multiple_of(p) {
            radices[stages] = p as u8;
            stages += 1;
            rest /= p;
        }
    }
    (rest == 1).then_some((radices, stages))
}

impl<'a> Fft<'a> {
    /// Plans an FFT of length `n = twiddles.len()` and fills the table with `e^{−2πij/n}`.
    /// Errors: [`EnergyError::UnsupportedLength`] unless `n ≥ 8` has no prime factor above 7.
    pub fn new(twiddles: &'a mut [C]) -> Result<Self, EnergyError> {
        let n = twiddles.len();
        if n < 8 {
            return Err(EnergyError::UnsupportedLength { len: n });
        }
        let Some((radices, stages)) = factor(n) else {
            return Err(EnergyError::UnsupportedLength { len: n });
        };
        let step = -core::f64::consts::TAU / n as f64;
        for (j, w) in twiddles.iter_mut().enumerate() {
            let (s, c) = sin_cos(step * j as f64);
            *w = C::new(c, s);
        }
        Ok(Self {
            twiddles,
            n,
            radices,
            stages,
        })
    }

    /// The `n/2`-point FFT on the same table (its twiddles are every other one), for even `n`
    /// with `n/2 ≥ 8`; the real-signal transforms use it.
    pub fn half(&self) -> Option<Fft<'a>> {
        let h = self.n / 2;
        if !self.n.is_multiple_of(2) || h < 8 {
            return None;
        }
        let (radices, stages) = factor(h)?;
        Some(Fft {
            twiddles: self.twiddles,
            n: h,
            radices,
            stages,
        })
    }

    /// The length `n`.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Never true (`n ≥ 8`); for clippy's `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// `X_b = Σ_i x_i e^{−2πi b i/n}` in place; `data` and `scratch` of length `n`.
    pub fn forward(&self, data: &mut [C], scratch: &mut [C]) -> Result<(), EnergyError> {
        let n = self.len();
        check_len("data", data.len(), n)?;
        check_len("scratch", scratch.len(), n)?;
        let mut l = 1;
        let mut in_data = true;
        for stage in 0..self.stages {
            let p = usize::from(self.radices[stage]);
            if in_data {
                self.stage(p, l, data, scratch);
            } else {
                self.stage(p, l, scratch, data);
            }
            in_data = !in_data;
            l *= p;
        }
        if !in_data {
            data.copy_from_slice(scratch);
        }
        Ok(())
    }

    /// `x_i = (1/n) Σ_b X_b e^{2πi b i/n}` in place (the inverse of [`Self::forward`]), by
    /// `conj(forward(conj X))/n`.
    pub fn inverse(&self, data: &mut [C], scratch: &mut [C]) -> Result<(), EnergyError> {
        for x in data.iter_mut() {
            x.im = -x.im;
        }
        self.forward(data, scratch)?;
        let inv = 1.0 / self.len() as f64;
        for x in data.iter_mut() {
            *x = C::new(x.re * inv, -x.im * inv);
        }
        Ok(())
    }

    /// One Stockham stage of radix `p` after `l` points (see the [module docs](self)).
    fn stage(&self, p: usize, l: usize, x: &[C], y: &mut [C]) {
        let n = self.len();
        let lp = l * p;
        let r = n / lp;
        // ω_{L'}^{j} of this length is entry j N/L' of the N-entry table.
        let big = self.twiddles.len();
        let tw_step = big / lp;
        let w = self.twiddles;
        match p {
            2 => {
                for s in 0..r {
                    for k in 0..l {
                        let a = x[k + l * s];
                        let b = w[k * tw_step] * x[k + l * (s + r)];
                        y[k + lp * s] = a + b;
                        y[k + l + lp * s] = a - b;
                    }
                }
            }
            4 => {
                for s in 0..r {
                    for k in 0..l {
                        let z0 = x[k + l * s];
                        let z1 = w[k * tw_step] * x[k + l * (s + r)];
                        let z2 = w[2 * k * tw_step] * x[k + l * (s + 2 * r)];
                        let z3 = w[3 * k * tw_step] * x[k + l * (s + 3 * r)];
                        let (a, b) = (z0 + z2, z0 - z2);
                        let (c, d) = (z1 + z3, z1 - z3);
                        // −i d
                        let md = C::new(d.im, -d.re);
                        let o = k + lp * s;
                        y[o] = a + c;
                        y[o + l] = b + md;
                        y[o + 2 * l] = a - c;
                        y[o + 3 * l] = b - md;
                    }
                }
            }
            3 => {
                // X₀ = z₀ + t₁, X₁,₂ = z₀ − t₁/2 ∓ i (√3/2)(z₁ − z₂), t₁ = z₁ + z₂.
                let s3 = 0.866_025_403_784_438_6;
                for s in 0..r {
                    for k in 0..l {
                        let z0 = x[k + l * s];
                        let z1 = w[k * tw_step] * x[k + l * (s + r)];
                        let z2 = w[2 * k * tw_step] * x[k + l * (s + 2 * r)];
                        let t1 = z1 + z2;
                        let t2 = z0 - t1 * 0.5;
                        let t3 = (z1 - z2) * s3;
                        let mit3 = C::new(t3.im, -t3.re);
                        let o = k + lp * s;
                        y[o] = z0 + t1;
                        y[o + l] = t2 + mit3;
                        y[o + 2 * l] = t2 - mit3;
                    }
                }
            }
            5 => {
                // With t₁ = z₁ + z₄, t₂ = z₂ + z₃, t₃ = z₁ − z₄, t₄ = z₂ − z₃ and
                // cⱼ = cos(2πj/5), sⱼ = sin(2πj/5): X₀ = z₀ + t₁ + t₂,
                // X₁,₄ = z₀ + c₁t₁ + c₂t₂ ∓ i(s₁t₃ + s₂t₄), X₂,₃ = z₀ + c₂t₁ + c₁t₂ ∓ i(s₂t₃ − s₁t₄).
                let (c1, c2) = (0.309_016_994_374_947_45, -0.809_016_994_374_947_5);
                let (s1, s2) = (0.951_056_516_295_153_5, 0.587_785_252_292_473_1);
                for s in 0..r {
                    for k in 0..l {
                        let z0 = x[k + l * s];
                        let z1 = w[k * tw_step] * x[k + l * (s + r)];
                        let z2 = w[2 * k * tw_step] * x[k + l * (s + 2 * r)];
                        let z3 = w[3 * k * tw_step] * x[k + l * (s + 3 * r)];
                        let z4 = w[4 * k * tw_step] * x[k + l * (s + 4 * r)];
                        let (t1, t2, t3, t4) = (z1 + z4, z2 + z3, z1 - z4, z2 - z3);
                        let a1 = z0 + t1 * c1 + t2 * c2;
                        let a2 = z0 + t1 * c2 + t2 * c1;
                        let b1 = t3 * s1 + t4 * s2;
                        let b2 = t3 * s2 - t4 * s1;
                        let (mib1, mib2) = (C::new(b1.im, -b1.re), C::new(b2.im, -b2.re));
                        let o = k + lp * s;
                        y[o] = z0 + t1 + t2;
                        y[o + l] = a1 + mib1;
                        y[o + 2 * l] = a2 + mib2;
                        y[o + 3 * l] = a2 - mib2;
                        y[o + 4 * l] = a1 - mib1;
                    }
                }
            }
            _ => {
                // Radix 7: the p-point DFT directly, ω_p^j = w[j n/p].
                let wp = big / p;
                let mut z = [C::new(0.0, 0.0); 7];
                for s in 0..r {
                    for k in 0..l {
                        for (m, zm) in z.iter_mut().enumerate().take(p) {
                            *zm = w[m * k * tw_step] * x[k + l * (s + r * m)];
                        }
                        for q in 0..p {
                            let mut acc = z[0];
                            for (m, zm) in z.iter().enumerate().take(p).skip(1) {
                                acc += w[((m * q) % p) * wp] * zm;
                            }
                            y[k + l * q + lp * s] = acc;
                        }
                    }
                }
            }
        }
    }
}

/// The angular frequency `ν_h` of bin `b` of an `n`-point cycle of period `period_secs`, and
/// whether it is the Nyquist bin.
#[inline]
fn bin_frequency(b: usize, n: usize, period_secs: f64) -> (i64, f64, bool) {
    let h = if 2 * b <= n {
        b as i64
    } else {
        b as i64 - n as i64
    };
    let nyquist = 2 * b == n;
    (h, core::f64::consts::TAU * h as f64 / period_secs, nyquist)
}

/// Spectral differentiation on caller-owned buffers: an [`Fft`] plus a workspace of `3n`
/// complex numbers (`spectrum | work | scratch`).
#[derive(Debug)]
pub struct SpectralDifferentiator<'a> {
    fft: Fft<'a>,
    workspace: &'a mut [C],
}

impl<'a> SpectralDifferentiator<'a> {
    /// Plans the length `n = twiddles.len()` (see [`Fft::new`] for the lengths accepted); the
    /// `workspace` must hold `3n` complex numbers.
    pub fn new(twiddles: &'a mut [C], workspace: &'a mut [C]) -> Result<Self, EnergyError> {
        let n = twiddles.len();
        let fft = Fft::new(twiddles)?;
        check_len("workspace", workspace.len(), 3 * n)?;
        Ok(Self { fft, workspace })
    }

    /// The cycle length `n`.
    pub fn len(&self) -> usize {
        self.fft.len()
    }

    /// Never true (`n ≥ 8`).
    pub fn is_empty(&self) -> bool {
        self.fft.is_empty()
    }

    /// The planned FFT.
    pub fn fft(&self) -> &Fft<'a> {
        &self.fft
    }

    /// `spectrum ← FFT(signal)`, checked: lengths `n`, period `> 0`, every sample finite.
    fn transform(&mut self, period_secs: f64, signal: &[f64]) -> Result<(), EnergyError> {
        let n = self.len();
        positive("period_secs", period_secs)?;
        check_samples(signal.len())?;
        check_len("signal", signal.len(), n)?;
        if let Some(i) = signal.iter().position(|x| !x.is_finite()) {
            return Err(EnergyError::NonFinite {
                quantity: "signal",
                joint: 0,
                sample: i,
            });
        }
        let (spectrum, rest) = self.workspace.split_at_mut(n);
        let (work, scratch) = rest.split_at_mut(n);
        forward_real(&self.fft, signal, spectrum, work, scratch)
    }

    /// `out ← d^k x/dt^k` of the cycle `signal` (period `period_secs`), low-passed to
    /// harmonics `|h| ≤ cutoff_harmonic` if given (see the [module docs](self) for the
    /// Nyquist bin). `order = 0` with a cut-off is the low-pass filter alone.
    pub fn differentiate(
        &mut self,
        period_secs: f64,
        order: u32,
        cutoff_harmonic: Option<usize>,
        signal: &[f64],
        out: &mut [f64],
    ) -> Result<(), EnergyError> {
        let n = self.len();
        check_len("out", out.len(), n)?;
        self.transform(period_secs, signal)?;
        let (spectrum, rest) = self.workspace.split_at_mut(n);
        for (b, x) in spectrum.iter_mut().enumerate() {
            let (h, nu, nyquist) = bin_frequency(b, n, period_secs);
            let cut = cutoff_harmonic.is_some_and(|c| h.unsigned_abs() > c as u64);
            if cut || (nyquist && order % 2 == 1) {
                *x = C::new(0.0, 0.0);
                continue;
            }
            // (iν)^k = ν^k i^k.
            let mag = libm::pow(nu, f64::from(order));
            let ik = match order % 4 {
                0 => C::new(1.0, 0.0),
                1 => C::new(0.0, 1.0),
                2 => C::new(-1.0, 0.0),
                _ => C::new(0.0, -1.0),
            };
            *x *= ik * mag;
        }
        let (work, scratch) = rest.split_at_mut(n);
        inverse_real(&self.fft, spectrum, out, work, scratch)
    }

    /// The cycle and its first two derivatives at once: `f ← x` (low-passed if
    /// `cutoff_harmonic` is given), `fd ← ẋ`, `fdd ← ẍ`, with one forward and one or two inverse
    /// transforms (`ẋ` and `ẍ` share one: both spectra are Hermitian, so the inverse of
    /// `D₁ + i D₂` is `ẋ + i ẍ`).
    pub fn derivatives(
        &mut self,
        period_secs: f64,
        cutoff_harmonic: Option<usize>,
        signal: &[f64],
        f: &mut [f64],
        fd: &mut [f64],
        fdd: &mut [f64],
    ) -> Result<(), EnergyError> {
        let n = self.len();
        check_len("f", f.len(), n)?;
        check_len("fd", fd.len(), n)?;
        check_len("fdd", fdd.len(), n)?;
        self.transform(period_secs, signal)?;
        self.synthesize(period_secs, cutoff_harmonic, Some(signal), f, fd, fdd)
    }

    /// The low-passed cycle and its first two derivatives on a coarser grid of `m` samples
    /// (`coarse`'s length, `t_j = jT/m`): the `n`-sample `signal` is transformed here, its
    /// harmonics `|h| ≤ cutoff_harmonic` are moved to `coarse`'s spectrum (scaled by `m/n`)
    /// and synthesized there into `f, fd, fdd` (length `m`). The values are those of the same
    /// band-limited interpolant as [`Self::derivatives`], at the coarse instants. Needs
    /// `2 · cutoff_harmonic < m ≤ n`.
    ///
    /// Why: every coefficient integrand is a product of at most four such signals and of `q_d`
    /// factors, so with `q_d` of `Q` harmonics its degree is at most `4 max(H, Q)`, and the
    /// periodic rectangle rule on `m > 4 max(H, Q)` samples is exact for it
    /// (see [`super::coefficients::model_free_coefficients_resampled`]).
    #[allow(clippy::too_many_arguments)]
    pub fn resampled_derivatives(
        &mut self,
        coarse: &mut SpectralDifferentiator<'_>,
        period_secs: f64,
        cutoff_harmonic: usize,
        signal: &[f64],
        f: &mut [f64],
        fd: &mut [f64],
        fdd: &mut [f64],
    ) -> Result<(), EnergyError> {
        let (n, m) = (self.len(), coarse.len());
        if m > n || 2 * cutoff_harmonic >= m {
            return Err(crate::error::ConfigError::new(
                "cutoff_harmonic",
                cutoff_harmonic as f64,
                crate::error::Allowed::AtMost {
                    max: ((m.min(n + 1) - 1) / 2) as f64,
                    reason: "the coarse grid (no longer than the cycle) must hold harmonics ±H \
                             below its Nyquist bin",
                },
            )
            .into());
        }
        check_len("f", f.len(), m)?;
        check_len("fd", fd.len(), m)?;
        check_len("fdd", fdd.len(), m)?;
        self.transform(period_secs, signal)?;
        let x = &self.workspace[..n];
        let scale = m as f64 / n as f64;
        let y = &mut coarse.workspace[..m];
        y.fill(C::new(0.0, 0.0));
        y[0] = x[0] * scale;
        for h in 1..=cutoff_harmonic {
            y[h] = x[h] * scale;
            y[m - h] = x[n - h] * scale;
        }
        coarse.synthesize(period_secs, Some(cutoff_harmonic), None, f, fd, fdd)
    }

    /// From the spectrum in `workspace[..n]`: `fd + i fdd ← IFFT(D₁ + iD₂)` and `f` low-passed
    /// (or `unfiltered` copied when nothing is cut).
    fn synthesize(
        &mut self,
        period_secs: f64,
        cutoff_harmonic: Option<usize>,
        unfiltered: Option<&[f64]>,
        f: &mut [f64],
        fd: &mut [f64],
        fdd: &mut [f64],
    ) -> Result<(), EnergyError> {
        let n = self.len();
        let filtering = cutoff_harmonic.is_some_and(|c| 2 * c < n);
        let (spectrum, rest) = self.workspace.split_at_mut(n);
        let (work, scratch) = rest.split_at_mut(n);
        for (b, (x, z)) in spectrum.iter_mut().zip(work.iter_mut()).enumerate() {
            let (h, nu, nyquist) = bin_frequency(b, n, period_secs);
            if cutoff_harmonic.is_some_and(|c| h.unsigned_abs() > c as u64) {
                *x = C::new(0.0, 0.0);
                *z = C::new(0.0, 0.0);
                continue;
            }
            // D₁ = iν X (0 at Nyquist), D₂ = −ν² X; z = D₁ + i D₂.
            let d1 = if nyquist {
                C::new(0.0, 0.0)
            } else {
                C::new(-nu * x.im, nu * x.re)
            };
            let d2 = *x * (-nu * nu);
            *z = C::new(d1.re - d2.im, d1.im + d2.re);
        }
        self.fft.inverse(work, scratch)?;
        for ((a, b), z) in fd.iter_mut().zip(fdd.iter_mut()).zip(work.iter()) {
            *a = z.re;
            *b = z.im;
        }
        match unfiltered {
            Some(signal) if !filtering => f.copy_from_slice(signal),
            _ => inverse_real(&self.fft, spectrum, f, work, scratch)?,
        }
        Ok(())
    }
}

/// `spectrum ← FFT(signal)` of a real signal (length `n`; `work`, `scratch` of length `n`).
///
/// For even `n` with an `n/2`-point plan, by one half-length complex FFT: with
/// `z_k = x_{2k} + i x_{2k+1}` and `Z = FFT_{n/2}(z)`, the even and odd samples' transforms are
/// `E_b = (Z_b + conj Z_{n/2−b})/2` and `O_b = (Z_b − conj Z_{n/2−b})/(2i)`, and
/// `X_b = E_b + ω_n^b O_b`, `X_{n−b} = conj X_b`.
fn forward_real(
    fft: &Fft<'_>,
    signal: &[f64],
    spectrum: &mut [C],
    work: &mut [C],
    scratch: &mut [C],
) -> Result<(), EnergyError> {
    let n = fft.len();
    let Some(half) = fft.half() else {
        for (s, &x) in spectrum.iter_mut().zip(signal) {
            *s = C::new(x, 0.0);
        }
        return fft.forward(spectrum, scratch);
    };
    let h = n / 2;
    for (k, z) in work[..h].iter_mut().enumerate() {
        *z = C::new(signal[2 * k], signal[2 * k + 1]);
    }
    half.forward(&mut work[..h], &mut scratch[..h])?;
    let step = fft.twiddles.len() / n;
    for b in 0..=h {
        let zb = work[b % h];
        let zc = work[(h - b) % h].conj();
        let e = (zb + zc) * 0.5;
        let d = (zb - zc) * 0.5;
        // O = d / i = −i d.
        let o = C::new(d.im, -d.re);
        let x = e + fft.twiddles[b * step] * o;
        spectrum[b] = x;
        if b > 0 && b < h {
            spectrum[n - b] = x.conj();
        }
    }
    Ok(())
}

/// `out ← Re IFFT(spectrum)`, for a Hermitian `spectrum` (a real signal's); `work`,
/// `scratch` of length `n`; `spectrum` is left unchanged.
///
/// For even `n` with an `n/2`-point plan, by one half-length inverse: with
/// `E_k = (X_k + X_{k+n/2})/2` and `O_k = (X_k − X_{k+n/2}) ω_n^{−k}/2` (the even and odd
/// samples' transforms), `IFFT_{n/2}(E + iO)_k = x_{2k} + i x_{2k+1}`.
fn inverse_real(
    fft: &Fft<'_>,
    spectrum: &[C],
    out: &mut [f64],
    work: &mut [C],
    scratch: &mut [C],
) -> Result<(), EnergyError> {
    let n = fft.len();
    let Some(half) = fft.half() else {
        work.copy_from_slice(spectrum);
        fft.inverse(work, scratch)?;
        for (o, x) in out.iter_mut().zip(work.iter()) {
            *o = x.re;
        }
        return Ok(());
    };
    let h = n / 2;
    let step = fft.twiddles.len() / n;
    for (k, z) in work[..h].iter_mut().enumerate() {
        let (a, b) = (spectrum[k], spectrum[k + h]);
        let e = (a + b) * 0.5;
        let o = (a - b) * fft.twiddles[k * step].conj() * 0.5;
        // z = e + i o.
        *z = C::new(e.re - o.im, e.im + o.re);
    }
    half.inverse(&mut work[..h], &mut scratch[..h])?;
    for (k, z) in work[..h].iter().enumerate() {
        out[2 * k] = z.re;
        out[2 * k + 1] = z.im;
    }
    Ok(())
}

/// The open cycle of a closed one: `closed` holds `n + 1` samples at `t_i = iT/n`,
/// `i = 0 … n`, so its last sample is its first one period later; if they meet within
/// `tolerance` the first `n` are returned, else [`EnergyError::NotPeriodic`] naming `signal`.
/// For a measured (noisy) cycle, `tolerance` must allow for the noise.
pub fn open_cycle<'s>(
    signal: &'static str,
    closed: &'s [f64],
    tolerance: f64,
) -> Result<&'s [f64], EnergyError> {
    crate::error::non_negative("tolerance", tolerance)?;
    check_samples(closed.len().saturating_sub(1))?;
    let (start, end) = (closed[0], closed[closed.len() - 1]);
    if (end - start).abs() <= tolerance {
        Ok(&closed[..closed.len() - 1])
    } else {
        Err(EnergyError::NotPeriodic {
            signal,
            start,
            end,
            tolerance,
        })
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::vec;
    use std::vec::Vec;

    fn naive_dft(x: &[C]) -> Vec<C> {
        let n = x.len();
        (0..n)
            .map(|b| {
                let mut acc = C::new(0.0, 0.0);
                for (i, xi) in x.iter().enumerate() {
                    let (s, c) =
                        libm::sincos(-core::f64::consts::TAU * ((b * i) % n) as f64 / n as f64);
                    acc += C::new(c, s) * xi;
                }
                acc
            })
            .collect()
    }

    #[test]
    fn the_fft_is_the_dft_for_every_radix() {
        for n in [8usize, 12, 16, 30, 49, 60, 64, 105, 120, 128, 250, 1000] {
            let x: Vec<C> = (0..n)
                .map(|i| {
                    C::new(
                        libm::sin(0.7 * i as f64 + 0.3),
                        libm::cos(1.9 * i as f64 * i as f64),
                    )
                })
                .collect();
            let mut tw = vec![C::new(0.0, 0.0); n];
            let fft = Fft::new(&mut tw).expect("supported");
            let mut y = x.clone();
            let mut scratch = vec![C::new(0.0, 0.0); n];
            fft.forward(&mut y, &mut scratch).expect("lengths");
            let d = naive_dft(&x);
            let err = y
                .iter()
                .zip(&d)
                .map(|(a, b)| (a - b).norm_sqr().sqrt())
                .fold(0.0, f64::max);
            assert!(err <= 1e-12 * n as f64, "{n}: {err}");
            fft.inverse(&mut y, &mut scratch).expect("lengths");
            let err = y
                .iter()
                .zip(&x)
                .map(|(a, b)| (a - b).norm_sqr().sqrt())
                .fold(0.0, f64::max);
            assert!(err <= 1e-13 * n as f64, "{n}: round trip {err}");
        }
    }

    #[test]
    fn the_real_transforms_are_the_complex_ones() {
        // Odd n and n/2 < 8 take the full complex path, the others the half-length one.
        for n in [8usize, 15, 16, 30, 45, 64, 250, 1000] {
            let x: Vec<f64> = (0..n)
                .map(|i| libm::sin(0.7 * i as f64 * i as f64 + 0.3))
                .collect();
            let mut tw = vec![C::new(0.0, 0.0); n];
            let fft = Fft::new(&mut tw).expect("supported");
            assert_eq!(fft.half().is_some(), n % 2 == 0 && n >= 16, "{n}");
            let (mut spec, mut work, mut scratch) = (
                vec![C::new(0.0, 0.0); n],
                vec![C::new(0.0, 0.0); n],
                vec![C::new(0.0, 0.0); n],
            );
            forward_real(&fft, &x, &mut spec, &mut work, &mut scratch).expect("ok");
            let d = naive_dft(&x.iter().map(|&v| C::new(v, 0.0)).collect::<Vec<_>>());
            let err = spec
                .iter()
                .zip(&d)
                .map(|(a, b)| (a - b).norm_sqr().sqrt())
                .fold(0.0, f64::max);
            assert!(err <= 1e-12 * n as f64, "{n}: {err}");
            let mut back = vec![0.0; n];
            inverse_real(&fft, &spec, &mut back, &mut work, &mut scratch).expect("ok");
            let err = back
                .iter()
                .zip(&x)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err <= 1e-13 * n as f64, "{n}: round trip {err}");
        }
    }

    #[test]
    fn unsupported_lengths_and_buffers_are_refused() {
        for n in [0usize, 4, 7, 11, 22, 1001] {
            let mut tw = vec![C::new(0.0, 0.0); n];
            assert_eq!(
                Fft::new(&mut tw).map(|_| ()),
                Err(EnergyError::UnsupportedLength { len: n })
            );
        }
        let mut tw = vec![C::new(0.0, 0.0); 16];
        let mut ws = vec![C::new(0.0, 0.0); 47];
        assert_eq!(
            SpectralDifferentiator::new(&mut tw, &mut ws).map(|_| ()),
            Err(EnergyError::LengthMismatch {
                buffer: "workspace",
                len: 47,
                expected: 48
            })
        );
        let mut tw = vec![C::new(0.0, 0.0); 16];
        let mut ws = vec![C::new(0.0, 0.0); 48];
        let mut d = SpectralDifferentiator::new(&mut tw, &mut ws).expect("ok");
        let x = [1.0; 16];
        let mut out = [0.0; 15];
        assert_eq!(
            d.differentiate(1.0, 1, None, &x, &mut out),
            Err(EnergyError::LengthMismatch {
                buffer: "out",
                len: 15,
                expected: 16
            })
        );
        let mut out = [0.0; 16];
        assert!(matches!(
            d.differentiate(0.0, 1, None, &x, &mut out),
            Err(EnergyError::Config(crate::error::ConfigError {
                field: "period_secs",
                ..
            }))
        ));
        let mut bad = x;
        bad[5] = f64::NAN;
        assert_eq!(
            d.differentiate(1.0, 1, None, &bad, &mut out),
            Err(EnergyError::NonFinite {
                quantity: "signal",
                joint: 0,
                sample: 5
            })
        );
    }

    #[test]
    fn derivatives_of_a_band_limited_cycle_are_exact() {
        // x = Σ_h a_h cos(hωt) + b_h sin(hωt), h ≤ 7, on n = 16 (harmonics below Nyquist).
        let (t, n) = (1.7, 16usize);
        let w = core::f64::consts::TAU / t;
        let a = [0.3, -0.5, 0.2, 0.1, 0.05, -0.02, 0.01];
        let b = [0.7, 0.1, -0.3, 0.04, 0.06, 0.03, -0.02];
        let eval = |tt: f64, k: u32| -> f64 {
            let mut s = if k == 0 { 0.4 } else { 0.0 };
            for h in 0..7 {
                let nu = (h + 1) as f64 * w;
                let ph = nu * tt + f64::from(k) * core::f64::consts::FRAC_PI_2;
                s += libm::pow(nu, f64::from(k)) * (a[h] * libm::cos(ph) + b[h] * libm::sin(ph));
            }
            s
        };
        let x: Vec<f64> = (0..n).map(|i| eval(i as f64 * t / n as f64, 0)).collect();
        let mut tw = vec![C::new(0.0, 0.0); n];
        let mut ws = vec![C::new(0.0, 0.0); 3 * n];
        let mut d = SpectralDifferentiator::new(&mut tw, &mut ws).expect("ok");
        let mut out = vec![0.0; n];
        for k in 0..=4u32 {
            d.differentiate(t, k, None, &x, &mut out).expect("ok");
            let scale = libm::pow(7.0 * w, f64::from(k));
            for (i, o) in out.iter().enumerate() {
                let e = eval(i as f64 * t / n as f64, k);
                assert!(
                    (o - e).abs() <= 1e-12 * scale,
                    "k = {k}, i = {i}: {o} vs {e}"
                );
            }
        }
        let (mut f, mut fd, mut fdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        d.derivatives(t, None, &x, &mut f, &mut fd, &mut fdd)
            .expect("ok");
        for i in 0..n {
            let tt = i as f64 * t / n as f64;
            assert_eq!(f[i], x[i]);
            assert!((fd[i] - eval(tt, 1)).abs() <= 1e-12 * 7.0 * w);
            assert!((fdd[i] - eval(tt, 2)).abs() <= 1e-12 * 49.0 * w * w);
        }
        // A cut-off at 3 harmonics keeps exactly harmonics 1-3.
        d.derivatives(t, Some(3), &x, &mut f, &mut fd, &mut fdd)
            .expect("ok");
        for i in 0..n {
            let tt = i as f64 * t / n as f64;
            let mut e = [0.4, 0.0];
            for h in 0..3 {
                let nu = (h + 1) as f64 * w;
                e[0] += a[h] * libm::cos(nu * tt) + b[h] * libm::sin(nu * tt);
                e[1] += nu * (-a[h] * libm::sin(nu * tt) + b[h] * libm::cos(nu * tt));
            }
            assert!((f[i] - e[0]).abs() <= 1e-13 && (fd[i] - e[1]).abs() <= 1e-12 * w);
        }
    }

    #[test]
    fn the_nyquist_bin_is_dropped_for_odd_orders_only() {
        // x_i = (−1)^i is the Nyquist cosine cos(πnt/T): its 1st derivative at the samples is
        // 0, its 2nd is −ν² x.
        let (n, t) = (8usize, 2.0);
        let x: Vec<f64> = (0..n)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let nu = core::f64::consts::TAU * (n / 2) as f64 / t;
        let mut tw = vec![C::new(0.0, 0.0); n];
        let mut ws = vec![C::new(0.0, 0.0); 3 * n];
        let mut d = SpectralDifferentiator::new(&mut tw, &mut ws).expect("ok");
        let mut out = vec![0.0; n];
        d.differentiate(t, 1, None, &x, &mut out).expect("ok");
        assert!(out.iter().all(|o| o.abs() < 1e-12), "{out:?}");
        d.differentiate(t, 2, None, &x, &mut out).expect("ok");
        for (o, xi) in out.iter().zip(&x) {
            assert!((o + nu * nu * xi).abs() < 1e-10, "{o}");
        }
    }

    #[test]
    fn closed_cycles_must_meet_their_start() {
        let closed: Vec<f64> = (0..=8)
            .map(|i| libm::sin(i as f64 * 0.25 * core::f64::consts::PI))
            .collect();
        assert_eq!(open_cycle("f", &closed, 1e-12).map(<[f64]>::len), Ok(8));
        let mut bad = closed.clone();
        bad[8] = 0.1;
        assert_eq!(
            open_cycle("f_a", &bad, 0.05),
            Err(EnergyError::NotPeriodic {
                signal: "f_a",
                start: closed[0],
                end: 0.1,
                tolerance: 0.05
            })
        );
        assert_eq!(
            open_cycle("f", &closed[..8], 1.0),
            Err(EnergyError::TooFewSamples { samples: 7, min: 8 })
        );
    }
}
