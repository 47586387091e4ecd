//! The planar serial arm of D3.2.2 §2.1, eq. (1)-(2), link side, with a VSA in every joint:
//!
//! `M(q) q̈ + C(q, q̇) q̇ + G(q) = −τ_e(q − r, u) − B q̇ + τ_ext`
//!
//! for `N = 1, 2, 3` links (any `N` works; const generics keep the state fixed-size).
//!
//! # Kinematics and the inertia matrix
//! Joint angles are relative (`q_i` is link `i` against link `i − 1`); the absolute angle of link
//! `j` is `φ_j = q_1 + … + q_j`. Link `i`'s centre of mass is at `c_i` along it, after links
//! `1 … i−1` of lengths `l_j`. With `a_ij = l_j` for `j < i` and `a_ii = c_i`, and the constant
//! weights `W_jk = Σ_{i ≥ max(j,k)} m_i a_ij a_ik`, the inertia matrix in absolute angles is
//! `H_jk = W_jk cos(φ_j − φ_k) + δ_jk I_j` and in joint angles `M = Lᵀ H L` (`L` the lower
//! triangle of ones, `φ = L q`).
//!
//! # Coriolis matrix
//! `C_φ[j][k] = W_jk sin(φ_j − φ_k) φ̇_k` and `C = Lᵀ C_φ L`. Then `C q̇` is the planar chain's
//! centripetal/Coriolis vector and `Ṁ − 2C` is skew-symmetric (the property D3.2.2's Lyapunov
//! argument, eq. (24)-(25), uses): with `S_jk = sin(φ_j − φ_k)` antisymmetric and `W` symmetric,
//! `(Ḣ − 2C_φ)_jk = −W_jk S_jk (φ̇_j + φ̇_k)` is antisymmetric, and the congruence by `L` keeps it so.
//!
//! # Gravity
//! Gravity `g` acts along −y (angles from +x): `G_k = Σ_{j ≥ k} g cos φ_j Σ_{i ≥ j} m_i a_ij`.
//! The base may be mounted turned by [`PlanarArm::base_angle_rad`] `= β`: then
//! `φ_j = β + q_1 + … + q_j`, so `q_1` is measured from the direction at angle `β` (only gravity
//! sees absolute angles; `M` and `C` depend on the relative ones). D3.2.2 §4's chains put the
//! upright vertical at `q_1 = π/4` ([`PlanarArm::with_base_angle_rad`] `(π/4)`), so that
//! Experiment 2's trajectory crosses it.
//!
//! # Derivatives
//! Exact `∂M/∂q`, `∂(C q̇)/∂(q, q̇)`, `∂G/∂q` and the partials of the inverse-dynamics bias
//! `M a + C q̇ + G` (for forward-dynamics Jacobians):
//! [`PlanarArm::mass_matrix_partials`], [`PlanarArm::coriolis_vector_jacobians`],
//! [`PlanarArm::gravity_jacobian`], [`PlanarArm::inverse_dynamics_partials`].

// Index loops mirror the formulas' subscripts (W_jk, H_jk, …); iterator chains would hide them.
#![allow(clippy::needless_range_loop)]

use crate::error::{ConfigError, non_negative, positive};
use crate::integrate::Dynamics;
use crate::math::sin_cos;
use crate::model::links::{LinkDynamics, LinkInput, LinkState, link_derivative, max_stiffness};
use crate::model::plant::VsaPlant;
use crate::model::spring::{LinearSpring, Spring};
use nalgebra::{SMatrix, SVector};

mod derivatives;

/// One rigid link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Distance of the centre of mass from the link's joint (m).
    pub com_m: f64,
    /// Inertia about the centre of mass (kg m²).
    pub inertia_kg_m2: f64,
    /// Joint-to-joint length (m).
    pub length_m: f64,
}

impl Link {
    /// A checked link (all finite; mass, inertia, length `≥ 0`).
    pub fn new(
        mass_kg: f64,
        com_m: f64,
        inertia_kg_m2: f64,
        length_m: f64,
    ) -> Result<Self, ConfigError> {
        non_negative("mass_kg", mass_kg)?;
        crate::error::finite("com_m", com_m)?;
        non_negative("inertia_kg_m2", inertia_kg_m2)?;
        non_negative("length_m", length_m)?;
        Ok(Self {
            mass_kg,
            com_m,
            inertia_kg_m2,
            length_m,
        })
    }
    /// A point mass at the link's end.
    pub const fn point_mass(mass_kg: f64, length_m: f64) -> Self {
        Self {
            mass_kg,
            com_m: length_m,
            inertia_kg_m2: 0.0,
            length_m,
        }
    }
    /// A uniform rod: centre of mass at half length, `I = m l²/12`.
    pub const fn rod(mass_kg: f64, length_m: f64) -> Self {
        Self {
            mass_kg,
            com_m: 0.5 * length_m,
            inertia_kg_m2: mass_kg * length_m * length_m / 12.0,
            length_m,
        }
    }
    /// The D3.2.2 Lyapunov-test base link: a qbmove cube (0.6 kg, centre of mass 0.05 m,
    /// 0.001 kg m² about it, 0.1 m long).
    pub const QBMOVE_CUBE: Self = Self {
        mass_kg: 0.6,
        com_m: 0.05,
        inertia_kg_m2: 0.001,
        length_m: 0.1,
    };
    /// The §2.4.1 link: 0.226 kg at 0.1 m, 0.001 kg m² about the centre of mass.
    pub const PAPER_2_4_1: Self = Self {
        mass_kg: 0.226,
        com_m: 0.1,
        inertia_kg_m2: 0.001,
        length_m: 0.1,
    };
}

/// A planar serial arm with a VSA per joint. See the [module docs](self).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarArm<const N: usize, S> {
    /// The links, base first.
    pub links: [Link; N],
    /// Viscous friction per joint `B = diag(b)` (N m s/rad).
    pub damping_nm_s_per_rad: [f64; N],
    /// The spring of each joint.
    pub springs: [S; N],
    /// Gravity along −y (m/s²); 0 for a horizontal arm.
    pub gravity_m_per_s2: f64,
    /// The direction `q_1 = 0` points in, from +x (rad): `φ_1 = base_angle_rad + q_1`. 0 unless
    /// set by [`Self::with_base_angle_rad`].
    pub base_angle_rad: f64,
    w: [[f64; N]; N],
    wg: [f64; N],
}

impl PlanarArm<2, LinearSpring> {
    /// The two-link arm of D3.2.2's Lyapunov argument (§2.3, eq. (24)-(25)) as this project
    /// tests it: a qbmove cube ([`Link::QBMOVE_CUBE`]) then the §2.4.1 link
    /// ([`Link::PAPER_2_4_1`]), the §2.4.1 linear springs `k ∈ [0.3, 1]` N m/rad and viscous
    /// friction `b = 0.01` N m s/rad in both joints, gravity `gravity_m_per_s2` along −y (0 for
    /// a horizontal arm).
    pub fn paper_two_link(gravity_m_per_s2: f64) -> Result<Self, ConfigError> {
        Self::new(
            [Link::QBMOVE_CUBE, Link::PAPER_2_4_1],
            [0.01; 2],
            [LinearSpring::PAPER_2_4_1; 2],
            gravity_m_per_s2,
        )
    }
}

/// Trigonometry of one configuration, shared by `M`, `C` and `G`.
struct Trig<const N: usize> {
    /// `cos(φ_j − φ_k)`.
    c: [[f64; N]; N],
    /// `sin(φ_j − φ_k)`.
    s: [[f64; N]; N],
    /// `cos φ_j` (only when asked for: gravity is on).
    cos_abs: [f64; N],
    /// `sin φ_j` (with `cos_abs`; only the gravity derivatives read it).
    sin_abs: [f64; N],
}

impl<const N: usize, S: Spring> PlanarArm<N, S> {
    /// A checked arm (damping `≥ 0`, gravity finite).
    pub fn new(
        links: [Link; N],
        damping_nm_s_per_rad: [f64; N],
        springs: [S; N],
        gravity_m_per_s2: f64,
    ) -> Result<Self, ConfigError> {
        for b in damping_nm_s_per_rad {
            non_negative("damping_nm_s_per_rad", b)?;
        }
        for l in links {
            Link::new(l.mass_kg, l.com_m, l.inertia_kg_m2, l.length_m)?;
        }
        crate::error::finite("gravity_m_per_s2", gravity_m_per_s2)?;
        let mut w = [[0.0; N]; N];
        let mut wg = [0.0; N];
        let a = |i: usize, j: usize| {
            if j < i {
                links[j].length_m
            } else {
                links[i].com_m
            }
        };
        for j in 0..N {
            for k in 0..N {
                for (i, link) in links.iter().enumerate().skip(j.max(k)) {
                    w[j][k] += link.mass_kg * a(i, j) * a(i, k);
                }
            }
            for (i, link) in links.iter().enumerate().skip(j) {
                wg[j] += link.mass_kg * a(i, j);
            }
        }
        let arm = Self {
            links,
            damping_nm_s_per_rad,
            springs,
            gravity_m_per_s2,
            base_angle_rad: 0.0,
            w,
            wg,
        };
        // M must be positive definite: every link needs some inertia about its joint.
        let m = arm.mass_matrix(&SVector::zeros());
        if m.cholesky().is_none() {
            return Err(ConfigError::new(
                "inertia_kg_m2",
                links[N - 1].inertia_kg_m2,
                crate::error::Allowed::Positive,
            ));
        }
        positive("inertia_kg_m2", m[(N - 1, N - 1)])?;
        Ok(arm)
    }

    /// The same arm with its base turned by `base_angle_rad` (finite): `q_1 = 0` points at that
    /// angle from +x (see the [module docs](self)).
    pub fn with_base_angle_rad(self, base_angle_rad: f64) -> Result<Self, ConfigError> {
        crate::error::finite("base_angle_rad", base_angle_rad)?;
        Ok(Self {
            base_angle_rad,
            ..self
        })
    }

    #[inline]
    fn trig(&self, q: &SVector<f64, N>) -> Trig<N> {
        self.trig_with(q, self.gravity_m_per_s2 != 0.0)
    }

    /// The `N(N − 1)/2` relative-angle `sin_cos` evaluations, plus `N` absolute ones if
    /// `absolute`.
    #[inline]
    fn trig_with(&self, q: &SVector<f64, N>, absolute: bool) -> Trig<N> {
        let mut phi = [0.0; N];
        let mut acc = self.base_angle_rad;
        for j in 0..N {
            acc += q[j];
            phi[j] = acc;
        }
        let mut c = [[1.0; N]; N];
        let mut s = [[0.0; N]; N];
        for j in 0..N {
            for k in 0..j {
                // φ_j − φ_k = q_{k+1} + … + q_j
                let mut d = 0.0;
                for qi in q.iter().take(j + 1).skip(k + 1) {
                    d += qi;
                }
                let (sn, cs) = sin_cos(d);
                c[j][k] = cs;
                c[k][j] = cs;
                s[j][k] = sn;
                s[k][j] = -sn;
            }
        }
        let mut cos_abs = [0.0; N];
        let mut sin_abs = [0.0; N];
        if absolute {
            for j in 0..N {
                (sin_abs[j], cos_abs[j]) = sin_cos(phi[j]);
            }
        }
        Trig {
            c,
            s,
            cos_abs,
            sin_abs,
        }
    }

    fn mass_matrix_from(&self, t: &Trig<N>) -> SMatrix<f64, N, N> {
        // H in absolute angles, then M = Lᵀ H L: M_kl = Σ_{j ≥ k} Σ_{j' ≥ l} H_jj'.
        let mut h = [[0.0; N]; N];
        for j in 0..N {
            for k in 0..N {
                h[j][k] = self.w[j][k] * t.c[j][k];
            }
            h[j][j] += self.links[j].inertia_kg_m2;
        }
        congruence_lower(&h)
    }

    /// The inertia matrix `M(q)`.
    pub fn mass_matrix(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        self.mass_matrix_from(&self.trig(q))
    }

    /// The Coriolis/centrifugal matrix `C(q, q̇)` (Christoffel-consistent: `Ṁ − 2C` skew).
    pub fn coriolis_matrix(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        let t = self.trig(q);
        let w = abs_rates(qd);
        let mut cphi = [[0.0; N]; N];
        for j in 0..N {
            for k in 0..N {
                cphi[j][k] = self.w[j][k] * t.s[j][k] * w[k];
            }
        }
        congruence_lower(&cphi)
    }

    fn coriolis_vector_from(&self, t: &Trig<N>, qd: &SVector<f64, N>) -> SVector<f64, N> {
        // C q̇ = Lᵀ h with h_j = Σ_k W_jk sin(φ_j − φ_k) φ̇_k².
        let w = abs_rates(qd);
        let mut h = [0.0; N];
        for j in 0..N {
            for k in 0..N {
                h[j] += self.w[j][k] * t.s[j][k] * w[k] * w[k];
            }
        }
        suffix_sums(&h)
    }

    /// `C(q, q̇) q̇`.
    pub fn coriolis_vector(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> SVector<f64, N> {
        self.coriolis_vector_from(&self.trig(q), qd)
    }

    fn gravity_from(&self, t: &Trig<N>) -> SVector<f64, N> {
        if self.gravity_m_per_s2 == 0.0 {
            return SVector::zeros();
        }
        let mut g = [0.0; N];
        for j in 0..N {
            g[j] = self.gravity_m_per_s2 * self.wg[j] * t.cos_abs[j];
        }
        suffix_sums(&g)
    }

    /// The gravity torque `G(q) = ∂U_g/∂q`.
    pub fn gravity(&self, q: &SVector<f64, N>) -> SVector<f64, N> {
        self.gravity_from(&self.trig(q))
    }

    /// Gravitational potential energy `U_g(q)` (J), zero with every link along +x.
    pub fn gravity_energy(&self, q: &SVector<f64, N>) -> f64 {
        if self.gravity_m_per_s2 == 0.0 {
            return 0.0;
        }
        let mut phi = self.base_angle_rad;
        let mut u = 0.0;
        for j in 0..N {
            phi += q[j];
            u += self.gravity_m_per_s2 * self.wg[j] * sin_cos(phi).0;
        }
        u
    }

    /// An upper bound on the fastest natural frequency (rad/s) at configuration `q`, for the
    /// RK4 stability check: `ω² ≤ σ_max / λ_min(M) ≤ σ_max · tr(M⁻¹)`, with `σ_max` the stiffest
    /// spring at the largest input and deflections up to `max_deflection_rad`.
    pub fn max_natural_frequency(&self, q: &SVector<f64, N>, max_deflection_rad: f64) -> f64 {
        let sigma = max_stiffness(&self.springs, max_deflection_rad);
        let trace_inv = match self.mass_matrix(q).cholesky() {
            Some(ch) => ch.inverse().trace(),
            None => f64::INFINITY,
        };
        crate::math::sqrt(sigma * trace_inv)
    }

    /// Kinetic energy `½ q̇ᵀ M(q) q̇` (J).
    pub fn kinetic_energy(&self, x: &LinkState<N>) -> f64 {
        0.5 * (x.qd.transpose() * self.mass_matrix(&x.q) * x.qd)[(0, 0)]
    }
}

/// `φ̇ = L q̇` (prefix sums).
#[inline]
fn abs_rates<const N: usize>(qd: &SVector<f64, N>) -> [f64; N] {
    let mut w = [0.0; N];
    let mut acc = 0.0;
    for j in 0..N {
        acc += qd[j];
        w[j] = acc;
    }
    w
}

/// `Lᵀ v` (suffix sums).
#[inline]
fn suffix_sums<const N: usize>(v: &[f64; N]) -> SVector<f64, N> {
    let mut out = SVector::<f64, N>::zeros();
    let mut acc = 0.0;
    for k in (0..N).rev() {
        acc += v[k];
        out[k] = acc;
    }
    out
}

/// `Lᵀ A L`: `(Lᵀ A L)_kl = Σ_{j ≥ k} Σ_{j' ≥ l} A_jj'`.
#[inline]
fn congruence_lower<const N: usize>(a: &[[f64; N]; N]) -> SMatrix<f64, N, N> {
    // Suffix sums over rows, then over columns.
    let mut rows = [[0.0; N]; N];
    for l in 0..N {
        let mut acc = 0.0;
        for j in (0..N).rev() {
            acc += a[j][l];
            rows[j][l] = acc;
        }
    }
    let mut m = SMatrix::<f64, N, N>::zeros();
    for k in 0..N {
        let mut acc = 0.0;
        for l in (0..N).rev() {
            acc += rows[k][l];
            m[(k, l)] = acc;
        }
    }
    m
}

/// Solve `M y = b` for symmetric positive definite `M` by an unrolled `LDLᵀ` factorization (no
/// square roots; `M` is checked positive definite when the arm is built). A non-positive pivot
/// gives NaN, which the simulator reports as divergence.
#[inline]
fn solve_spd<const N: usize>(m: &SMatrix<f64, N, N>, b: &SVector<f64, N>) -> SVector<f64, N> {
    let mut l = [[0.0; N]; N];
    let mut d = [0.0; N];
    for j in 0..N {
        let mut dj = m[(j, j)];
        for k in 0..j {
            dj -= l[j][k] * l[j][k] * d[k];
        }
        d[j] = dj;
        let inv = 1.0 / dj;
        for i in j + 1..N {
            let mut v = m[(i, j)];
            for k in 0..j {
                v -= l[i][k] * l[j][k] * d[k];
            }
            l[i][j] = v * inv;
        }
    }
    let mut y = [0.0; N];
    for i in 0..N {
        let mut v = b[i];
        for k in 0..i {
            v -= l[i][k] * y[k];
        }
        y[i] = v;
    }
    let mut x = SVector::<f64, N>::zeros();
    for i in (0..N).rev() {
        let mut v = y[i] / d[i];
        for k in i + 1..N {
            v -= l[k][i] * x[k];
        }
        x[i] = v;
    }
    x
}

impl<const N: usize, S: Spring> LinkDynamics<N> for PlanarArm<N, S> {
    type Spring = S;
    #[inline]
    fn spring(&self, i: usize) -> &S {
        &self.springs[i]
    }
    #[inline]
    fn damping_nm_s_per_rad(&self, i: usize) -> f64 {
        self.damping_nm_s_per_rad[i]
    }
    /// Nothing: `M(q)` depends on the configuration.
    type Prepared = ();
    #[inline]
    fn prepare(&self) {}
    /// `q̈ = M⁻¹(τ − C q̇ − G)`, with `M` factored by an unrolled `LDLᵀ`.
    #[inline]
    fn acceleration_prepared(&self, _: &(), x: &LinkState<N>, tau: &[f64; N]) -> SVector<f64, N> {
        let t = self.trig(&x.q);
        let m = self.mass_matrix_from(&t);
        let mut rhs = -self.coriolis_vector_from(&t, &x.qd) - self.gravity_from(&t);
        for i in 0..N {
            rhs[i] += tau[i];
        }
        solve_spd(&m, &rhs)
    }
    fn mass_matrix(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        PlanarArm::mass_matrix(self, q)
    }
    fn inverse_dynamics_partials(
        &self,
        x: &LinkState<N>,
        qdd: &SVector<f64, N>,
    ) -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
        PlanarArm::inverse_dynamics_partials(self, &x.q, &x.qd, qdd)
    }
    /// `Δq̇ = M⁻¹ e_j J` (Cholesky; `M` is positive definite by construction).
    fn velocity_jump(
        &self,
        q: &SVector<f64, N>,
        joint: usize,
        impulse_nms: f64,
    ) -> SVector<f64, N> {
        let mut e = SVector::<f64, N>::zeros();
        e[joint.min(N - 1)] = impulse_nms;
        match PlanarArm::mass_matrix(self, q).cholesky() {
            Some(ch) => ch.solve(&e),
            None => SVector::from_element(f64::NAN),
        }
    }
    fn kinetic_energy(&self, x: &LinkState<N>) -> f64 {
        PlanarArm::kinetic_energy(self, x)
    }
    fn potential_energy(&self, q: &SVector<f64, N>) -> f64 {
        self.gravity_energy(q)
    }
    fn max_natural_frequency(&self, q: &SVector<f64, N>, max_deflection_rad: f64) -> f64 {
        PlanarArm::max_natural_frequency(self, q, max_deflection_rad)
    }
}

impl<const N: usize, S: Spring> Dynamics for PlanarArm<N, S> {
    type State = LinkState<N>;
    type Input = LinkInput<N>;
    /// `q̈ = M⁻¹(−C q̇ − G − τ_e − B q̇ + τ_ext)`.
    #[inline]
    fn derivative(&self, _t_secs: f64, x: &LinkState<N>, u: &LinkInput<N>) -> LinkState<N> {
        link_derivative(self, x, u)
    }
}

/// An arm with its actuators: the one plant type with the arm's body.
pub type ArmPlant<const N: usize, S> = VsaPlant<PlanarArm<N, S>, N>;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::actuation::Actuation;
    use crate::model::joint::JointTarget;
    use crate::model::spring::LinearSpring;
    use nalgebra::{Vector1, Vector2, Vector3};

    fn arm2(g: f64) -> PlanarArm<2, LinearSpring> {
        PlanarArm::new(
            [Link::QBMOVE_CUBE, Link::PAPER_2_4_1],
            [0.01, 0.01],
            [LinearSpring::PAPER_2_4_1; 2],
            g,
        )
        .expect("valid")
    }

    #[test]
    fn one_link_is_the_joint_of_section_2_4_1() {
        let arm = PlanarArm::new(
            [Link::PAPER_2_4_1],
            [0.01],
            [LinearSpring::PAPER_2_4_1],
            0.0,
        )
        .expect("valid");
        let m = arm.mass_matrix(&Vector1::new(0.7));
        assert!((m[(0, 0)] - 0.00326).abs() < 1e-15);
    }

    #[test]
    fn two_link_mass_matrix_matches_the_textbook_form() {
        // M11 = I1 + I2 + m1 c1² + m2 (l1² + c2² + 2 l1 c2 cos q2), M12 = I2 + m2 (c2² + l1 c2 cos q2),
        // M22 = I2 + m2 c2².
        let arm = arm2(0.0);
        let (a, b) = (Link::QBMOVE_CUBE, Link::PAPER_2_4_1);
        let q = Vector2::new(0.3, -1.1);
        let m = arm.mass_matrix(&q);
        let c2 = libm::cos(q[1]);
        let m11 = a.inertia_kg_m2
            + b.inertia_kg_m2
            + a.mass_kg * a.com_m * a.com_m
            + b.mass_kg
                * (a.length_m * a.length_m + b.com_m * b.com_m + 2.0 * a.length_m * b.com_m * c2);
        let m12 = b.inertia_kg_m2 + b.mass_kg * (b.com_m * b.com_m + a.length_m * b.com_m * c2);
        let m22 = b.inertia_kg_m2 + b.mass_kg * b.com_m * b.com_m;
        assert!((m[(0, 0)] - m11).abs() < 1e-15);
        assert!((m[(0, 1)] - m12).abs() < 1e-15 && (m[(1, 0)] - m12).abs() < 1e-15);
        assert!((m[(1, 1)] - m22).abs() < 1e-15);
        // Coriolis vector: h = m2 l1 c2 sin q2 · [−(2 q̇1 q̇2 + q̇2²), q̇1²].
        let qd = Vector2::new(1.3, -0.4);
        let hc = b.mass_kg * a.length_m * b.com_m * libm::sin(q[1]);
        let cv = arm.coriolis_vector(&q, &qd);
        assert!(
            (cv[0] + hc * (2.0 * qd[0] * qd[1] + qd[1] * qd[1])).abs() < 1e-14,
            "{cv}"
        );
        assert!((cv[1] - hc * qd[0] * qd[0]).abs() < 1e-14, "{cv}");
    }

    #[test]
    fn mdot_minus_2c_is_skew_symmetric_for_three_links() {
        let arm = PlanarArm::new(
            [
                Link::QBMOVE_CUBE,
                Link::rod(0.3, 0.2),
                Link::point_mass(0.1, 0.15),
            ],
            [0.01; 3],
            [LinearSpring::PAPER_2_4_1; 3],
            9.81,
        )
        .expect("valid");
        let q = Vector3::new(0.2, -0.7, 1.4);
        let qd = Vector3::new(-1.0, 0.5, 2.0);
        let h = 1e-6;
        let mdot = (arm.mass_matrix(&(q + qd * h)) - arm.mass_matrix(&(q - qd * h))) / (2.0 * h);
        let n = mdot - 2.0 * arm.coriolis_matrix(&q, &qd);
        let skew = n + n.transpose();
        assert!(skew.amax() < 1e-8, "{skew}");
        // And C q̇ equals the Coriolis vector.
        let cv = arm.coriolis_matrix(&q, &qd) * qd;
        assert!((cv - arm.coriolis_vector(&q, &qd)).amax() < 1e-14);
    }

    #[test]
    fn ldlt_solve_matches_cholesky_and_plant_steps_match_plain_rk4() {
        use crate::integrate::rk4_step;
        use crate::model::spring::QbmoveSpring;
        let arm = PlanarArm::new(
            [Link::QBMOVE_CUBE, Link::rod(0.3, 0.2), Link::PAPER_2_4_1],
            [0.01; 3],
            [QbmoveSpring::PAPER_EQ_87; 3],
            9.81,
        )
        .expect("valid");
        let q = Vector3::new(0.3, -1.2, 2.0);
        let m = arm.mass_matrix(&q);
        let b = Vector3::new(1.0, -2.0, 0.5);
        let y = solve_spd(&m, &b);
        let z = m.cholesky().expect("spd").solve(&b);
        assert!((y - z).amax() < 1e-12 * z.amax(), "{y} vs {z}");
        let targets = [JointTarget {
            equilibrium_rad: 0.2,
            stiffness_input: 0.3,
        }; 3];
        let mut plant = ArmPlant::at_rest(
            arm,
            Actuation::INSTANT,
            Actuation::INSTANT,
            [0.0; 3],
            [0.3; 3],
        );
        let u = LinkInput {
            equilibrium_rad: [0.2; 3],
            stiffness_input: [0.3; 3],
            external_torque_nm: [0.0; 3],
        };
        let mut x = plant.x;
        for _ in 0..1000 {
            plant.step(1e-3, &targets, [0.0; 3]);
            x = rk4_step(&arm, 0.0, &x, 1e-3, &[u, u, u]);
        }
        assert!((plant.x.q - x.q).amax() < 1e-10 && (plant.x.qd - x.qd).amax() < 1e-9);
    }

    #[test]
    fn gravity_is_the_gradient_of_the_potential() {
        let arm = PlanarArm::new(
            [Link::QBMOVE_CUBE, Link::rod(0.3, 0.2), Link::PAPER_2_4_1],
            [0.0; 3],
            [LinearSpring::PAPER_2_4_1; 3],
            9.81,
        )
        .expect("valid");
        let q = Vector3::new(0.4, -0.2, 0.9);
        let g = arm.gravity(&q);
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = 1e-6;
            let fd = (arm.gravity_energy(&(q + e)) - arm.gravity_energy(&(q - e))) / 2e-6;
            assert!((g[k] - fd).abs() < 1e-7, "{k}: {} vs {fd}", g[k]);
        }
    }

    #[test]
    fn energy_is_conserved_without_friction() {
        use crate::integrate::rk4_step;
        let arm = PlanarArm::new(
            [Link::QBMOVE_CUBE, Link::PAPER_2_4_1],
            [0.0, 0.0],
            [LinearSpring::PAPER_2_4_1; 2],
            9.81,
        )
        .expect("valid");
        let u = LinkInput {
            equilibrium_rad: [0.0; 2],
            stiffness_input: [1.0, 0.3],
            external_torque_nm: [0.0; 2],
        };
        let energy = |x: &LinkState<2>| {
            arm.kinetic_energy(x)
                + arm.gravity_energy(&x.q)
                + 0.5 * (x.q[0] * x.q[0] * 1.0 + x.q[1] * x.q[1] * 0.3)
        };
        let mut x = LinkState {
            q: Vector2::new(0.5, -0.8),
            qd: Vector2::new(0.0, 2.0),
        };
        let e0 = energy(&x);
        for _ in 0..5000 {
            x = rk4_step(&arm, 0.0, &x, 1e-4, &[u, u, u]);
        }
        assert!(
            (energy(&x) - e0).abs() < 1e-8 * e0.abs().max(1.0),
            "{} vs {e0}",
            energy(&x)
        );
    }

    #[test]
    fn a_turned_base_is_a_shift_of_the_first_angle() {
        let arm = PlanarArm::new(
            [Link::QBMOVE_CUBE, Link::rod(0.3, 0.2), Link::PAPER_2_4_1],
            [0.0; 3],
            [LinearSpring::PAPER_2_4_1; 3],
            9.81,
        )
        .expect("valid");
        let beta = core::f64::consts::FRAC_PI_4;
        let turned = arm.with_base_angle_rad(beta).expect("finite");
        let q = Vector3::new(0.4, -0.2, 0.9);
        let shifted = q + Vector3::new(beta, 0.0, 0.0);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        for k in 0..3 {
            assert!(close(turned.gravity(&q)[k], arm.gravity(&shifted)[k]));
            for m in 0..3 {
                assert!(close(
                    turned.gravity_jacobian(&q)[(k, m)],
                    arm.gravity_jacobian(&shifted)[(k, m)]
                ));
                // Only gravity sees the base: M is that of the unturned arm at q.
                assert!(close(
                    turned.mass_matrix(&q)[(k, m)],
                    arm.mass_matrix(&q)[(k, m)]
                ));
            }
        }
        assert!(close(
            turned.gravity_energy(&q),
            arm.gravity_energy(&shifted)
        ));
        // Upright at q₁ = π/4: no gravity torque on a single link pointing up.
        let one = PlanarArm::new(
            [Link::QBMOVE_CUBE],
            [0.0],
            [LinearSpring::PAPER_2_4_1],
            9.81,
        )
        .expect("valid")
        .with_base_angle_rad(beta)
        .expect("finite");
        assert!(one.gravity(&Vector1::new(beta))[0].abs() < 1e-15);
        assert!(one.gravity(&Vector1::new(0.0))[0] > 0.0);
        assert!(one.gravity(&Vector1::new(2.0 * beta))[0] < 0.0);
        assert!(arm.with_base_angle_rad(f64::NAN).is_err());
    }
}
