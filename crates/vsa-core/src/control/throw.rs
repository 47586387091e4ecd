//! The ball-throwing cost of Braun et al. eq. (48), `J_t = −d + ½∫(w‖F‖² + ε‖u‖²) dt`: the
//! distance `d(q(T), q̇(T))` of a ballistic release from the tip of an `N`-link planar arm, with
//! its exact gradient and Hessian, and the cost in the form the box-constrained iLQR takes
//! ([`super::ilqr::Cost`]).
//!
//! # The release
//! The arm's kinematics is the core's planar convention (`PlanarArm`): link `k`'s absolute
//! angle is `φ_k = β + q_1 + … + q_k` from the horizontal `+x` axis (`β` the base angle, 0 by
//! default), so the tip is at
//! `x = Σ l_k cos φ_k`, `y = h + Σ l_k sin φ_k` with the shoulder at height `h` above the
//! floor, and moves at `v = (−Σ l_k sin φ_k ω_k, Σ l_k cos φ_k ω_k)`, `ω_k = q̇_1 + … + q̇_k`.
//! The ball leaves the tip at `T` and flies as a point mass without drag under gravity `g`:
//! it lands after `t_f = (v_y + s)/g`, `s = √(v_y² + 2 g y)`, at
//! `d = x + v_x t_f` — the signed distance along the floor from below the shoulder, positive
//! forward along `+x`. The tip must be above the floor (`y > 0`): [`BallisticRelease::distance`]
//! returns `NaN` otherwise, which stops the iLQR with a non-finite report.
//!
//! # Derivatives
//! With `w = (x, y, v_x, v_y)`: `∂d/∂w = (1, v_x/s, t_f, v_x t_f/s)` and the non-zero second
//! derivatives `∂²d/∂y² = −g v_x/s³`, `∂²d/∂y∂v_x = 1/s`, `∂²d/∂y∂v_y = −v_x v_y/s³`,
//! `∂²d/∂v_x∂v_y = t_f/s`, `∂²d/∂v_y² = v_x t_f (s − v_y)/s³` (from `∂t_f/∂v_y = t_f/s`,
//! `∂t_f/∂y = 1/s`). The kinematics' first and second derivatives in `(q, q̇)` are sums over the
//! links distal to each joint; the Hessian is `J_wᵀ (∂²d/∂w²) J_w + Σ_m (∂d/∂w_m) ∂²w_m`.
//! Both are checked against finite differences in the tests.

use nalgebra::{SMatrix, SVector};

pub mod arm;

use super::ilqr::{Cost, RunningDerivatives};
use crate::error::{ConfigError, finite, non_negative, positive};

/// The release of a ball from the tip of an `N`-link planar arm (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallisticRelease<const N: usize> {
    /// Link lengths `l_k` (m), shoulder to tip.
    pub length_m: [f64; N],
    /// The shoulder's height above the floor `h` (m).
    pub shoulder_height_m: f64,
    /// Gravity `g` (m/s²), > 0.
    pub gravity_m_per_s2: f64,
    /// The direction `β` (rad, from `+x`) that `q_1 = 0` points along: `φ_k = β + q_1 + … + q_k`
    /// (as [`crate::model::arm::PlanarArm::base_angle_rad`]); default 0.
    pub base_angle_rad: f64,
}

impl<const N: usize> BallisticRelease<N> {
    /// A checked release: lengths `≥ 0` and not all zero, the height finite, `g > 0`.
    pub fn new(
        length_m: [f64; N],
        shoulder_height_m: f64,
        gravity_m_per_s2: f64,
    ) -> Result<Self, ConfigError> {
        for &l in &length_m {
            non_negative("length_m", l)?;
        }
        if length_m.iter().all(|l| *l == 0.0) {
            return Err(ConfigError::new(
                "length_m",
                0.0,
                crate::error::Allowed::AtLeast {
                    min: f64::MIN_POSITIVE,
                    reason: "the arm needs a link with a length",
                },
            ));
        }
        finite("shoulder_height_m", shoulder_height_m)?;
        positive("gravity_m_per_s2", gravity_m_per_s2)?;
        Ok(Self {
            length_m,
            shoulder_height_m,
            gravity_m_per_s2,
            base_angle_rad: 0.0,
        })
    }

    /// The same release from an arm whose `q_1 = 0` points along `base_angle_rad` (finite; e.g.
    /// `−π/2` for an arm that hangs at `q = 0`).
    pub fn with_base_angle_rad(self, base_angle_rad: f64) -> Result<Self, ConfigError> {
        finite("base_angle_rad", base_angle_rad)?;
        Ok(Self {
            base_angle_rad,
            ..self
        })
    }

    /// `(φ_k, ω_k)`: absolute angles and rates.
    fn absolute(&self, q: &[f64; N], qd: &[f64; N]) -> ([f64; N], [f64; N]) {
        let mut phi = [0.0; N];
        let mut om = [0.0; N];
        let (mut a, mut w) = (self.base_angle_rad, 0.0);
        for k in 0..N {
            a += q[k];
            w += qd[k];
            phi[k] = a;
            om[k] = w;
        }
        (phi, om)
    }

    /// The tip's `(x, y, v_x, v_y)` at `(q, q̇)` (m, m/s).
    pub fn tip(&self, q: &[f64; N], qd: &[f64; N]) -> [f64; 4] {
        let (phi, om) = self.absolute(q, qd);
        let mut w = [0.0, self.shoulder_height_m, 0.0, 0.0];
        for k in 0..N {
            let (s, c) = libm::sincos(phi[k]);
            let l = self.length_m[k];
            w[0] += l * c;
            w[1] += l * s;
            w[2] -= l * s * om[k];
            w[3] += l * c * om[k];
        }
        w
    }

    /// The distance `d` (m) of a release at `(q, q̇)`; `NaN` with the tip at or below the floor.
    pub fn distance(&self, q: &[f64; N], qd: &[f64; N]) -> f64 {
        let [x, y, vx, vy] = self.tip(q, qd);
        if y.is_nan() || y <= 0.0 {
            return f64::NAN;
        }
        let g = self.gravity_m_per_s2;
        let s = libm::sqrt(vy * vy + 2.0 * g * y);
        x + vx * (vy + s) / g
    }

    /// `d`, `∂d/∂z` and `∂²d/∂z²` with `z = (q_1 … q_N, q̇_1 … q̇_N)`, laid out as the first `2N`
    /// entries of an iLQR state (see the [module docs](self)). `NaN`s with the tip at or below
    /// the floor.
    pub fn distance_derivatives<const M: usize>(
        &self,
        q: &[f64; N],
        qd: &[f64; N],
    ) -> (f64, SVector<f64, M>, SMatrix<f64, M, M>) {
        debug_assert!(M == 2 * N);
        let mut grad = SVector::<f64, M>::zeros();
        let mut hess = SMatrix::<f64, M, M>::zeros();
        let [x, y, vx, vy] = self.tip(q, qd);
        if y.is_nan() || y <= 0.0 || M != 2 * N {
            grad.fill(f64::NAN);
            hess.fill(f64::NAN);
            return (f64::NAN, grad, hess);
        }
        let g = self.gravity_m_per_s2;
        let s = libm::sqrt(vy * vy + 2.0 * g * y);
        let tf = (vy + s) / g;
        let d = x + vx * tf;
        let s3 = s * s * s;
        // ∂d/∂w and ∂²d/∂w², w = (x, y, v_x, v_y).
        let dw = [1.0, vx / s, tf, vx * tf / s];
        let mut hw = [[0.0; 4]; 4];
        hw[1][1] = -g * vx / s3;
        hw[1][2] = 1.0 / s;
        hw[1][3] = -vx * vy / s3;
        hw[2][3] = tf / s;
        hw[3][3] = vx * tf * (s - vy) / s3;
        (hw[2][1], hw[3][1], hw[3][2]) = (hw[1][2], hw[1][3], hw[2][3]);
        // The kinematics: J_w (4 × 2N) and the Hessians of w's components.
        let (phi, om) = self.absolute(q, qd);
        let (mut sn, mut cs) = ([0.0; N], [0.0; N]);
        for k in 0..N {
            let (a, b) = libm::sincos(phi[k]);
            sn[k] = a * self.length_m[k];
            cs[k] = b * self.length_m[k];
        }
        // Tail sums over the links distal to joint i (k ≥ i).
        let tail = |f: &dyn Fn(usize) -> f64, i: usize| (i..N).map(f).sum::<f64>();
        let mut jw = [[0.0; M]; 4];
        for i in 0..N {
            jw[0][i] = -tail(&|k| sn[k], i);
            jw[1][i] = tail(&|k| cs[k], i);
            jw[2][i] = -tail(&|k| cs[k] * om[k], i);
            jw[3][i] = -tail(&|k| sn[k] * om[k], i);
            jw[2][N + i] = -tail(&|k| sn[k], i);
            jw[3][N + i] = tail(&|k| cs[k], i);
        }
        for a in 0..M {
            grad[a] = (0..4).map(|m| dw[m] * jw[m][a]).sum();
        }
        for a in 0..M {
            for b in 0..M {
                let mut h = 0.0;
                for m in 0..4 {
                    for n in 0..4 {
                        h += jw[m][a] * hw[m][n] * jw[n][b];
                    }
                }
                hess[(a, b)] = h;
            }
        }
        // Σ_m ∂d/∂w_m ∂²w_m: the q-q block and the q-q̇ cross block.
        for i in 0..N {
            for j in 0..N {
                let from = i.max(j);
                let qq = dw[0] * -tail(&|k| cs[k], from)
                    + dw[1] * -tail(&|k| sn[k], from)
                    + dw[2] * tail(&|k| sn[k] * om[k], from)
                    + dw[3] * -tail(&|k| cs[k] * om[k], from);
                hess[(i, j)] += qq;
                // ∂²/∂q_j ∂q̇_i of v_x and v_y.
                let cross = dw[2] * -tail(&|k| cs[k], from) + dw[3] * -tail(&|k| sn[k], from);
                hess[(j, N + i)] += cross;
                hess[(N + i, j)] += cross;
            }
        }
        (d, grad, hess)
    }
}

/// Eq. (48) with `w = 0` for an iLQR state whose first `2N` entries are `(q, q̇)`: the terminal
/// cost `−d(q(T), q̇(T))`, the running cost `½ ε ‖u‖² dt` (the regularization that makes the
/// problem non-singular; Braun et al. use `0 < ε ≪ 1`, the default `ε = 1e-6`).
///
/// The effort term `w‖F‖²` needs the spring force of a model and is not part of this cost. Arms
/// of up to [`MAX_JOINTS`] joints; a state shorter than `2N` or more joints give `NaN`s, which
/// stop the iLQR with a non-finite report.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThrowCost<const N: usize> {
    /// The release.
    pub release: BallisticRelease<N>,
    /// `ε` (a weight on `‖u‖²`, per second of the horizon).
    pub epsilon: f64,
    /// The control period `dt` (s): the running cost is `½ ε ‖u‖² dt`.
    pub dt_secs: f64,
}

impl<const N: usize> ThrowCost<N> {
    /// A checked cost: `ε ≥ 0`, `dt > 0`.
    pub fn new(
        release: BallisticRelease<N>,
        epsilon: f64,
        dt_secs: f64,
    ) -> Result<Self, ConfigError> {
        non_negative("epsilon", epsilon)?;
        positive("dt_secs", dt_secs)?;
        Ok(Self {
            release,
            epsilon,
            dt_secs,
        })
    }

    fn split<const NX: usize>(x: &SVector<f64, NX>) -> ([f64; N], [f64; N]) {
        (
            core::array::from_fn(|i| x[i]),
            core::array::from_fn(|i| x[N + i]),
        )
    }
}

impl<const N: usize, const NX: usize, const NU: usize> Cost<NX, NU> for ThrowCost<N> {
    fn running(&self, _k: usize, _x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        0.5 * self.epsilon * self.dt_secs * u.norm_squared()
    }
    fn running_derivatives(
        &self,
        _k: usize,
        _x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> RunningDerivatives<NX, NU> {
        let e = self.epsilon * self.dt_secs;
        RunningDerivatives {
            l_x: SVector::zeros(),
            l_u: u * e,
            l_xx: SMatrix::zeros(),
            l_uu: SMatrix::identity() * e,
            l_ux: SMatrix::zeros(),
        }
    }
    fn terminal(&self, x: &SVector<f64, NX>) -> f64 {
        if NX < 2 * N {
            return f64::NAN;
        }
        let (q, qd) = Self::split(x);
        -self.release.distance(&q, &qd)
    }
    fn terminal_derivatives(
        &self,
        x: &SVector<f64, NX>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>) {
        let mut g = SVector::<f64, NX>::zeros();
        let mut h = SMatrix::<f64, NX, NX>::zeros();
        if NX < 2 * N {
            g.fill(f64::NAN);
            return (g, h);
        }
        let (q, qd) = Self::split(x);
        // The (q, q̇) block through a 2N-sized evaluation, without generic_const_exprs: at most
        // MAX_JOINTS joints.
        let (_, dg, dh) = derivatives_dyn(&self.release, &q, &qd);
        for a in 0..2 * N {
            g[a] = -dg[a];
            for b in 0..2 * N {
                h[(a, b)] = -dh[a][b];
            }
        }
        (g, h)
    }
}

/// The most joints [`ThrowCost`] differentiates.
pub const MAX_JOINTS: usize = 4;

fn derivatives_dyn<const N: usize>(
    r: &BallisticRelease<N>,
    q: &[f64; N],
    qd: &[f64; N],
) -> (
    f64,
    [f64; 2 * MAX_JOINTS],
    [[f64; 2 * MAX_JOINTS]; 2 * MAX_JOINTS],
) {
    let mut g = [f64::NAN; 2 * MAX_JOINTS];
    let mut h = [[f64::NAN; 2 * MAX_JOINTS]; 2 * MAX_JOINTS];
    macro_rules! case {
        ($m:expr) => {{
            let (d, dg, dh) = r.distance_derivatives::<$m>(q, qd);
            for a in 0..$m {
                g[a] = dg[a];
                for b in 0..$m {
                    h[a][b] = dh[(a, b)];
                }
            }
            d
        }};
    }
    let d = match 2 * N {
        2 => case!(2),
        4 => case!(4),
        6 => case!(6),
        8 => case!(8),
        _ => f64::NAN,
    };
    (d, g, h)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;
