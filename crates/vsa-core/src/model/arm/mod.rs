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
//!
//! # Derivatives
//! Exact `∂M/∂q`, `∂(C q̇)/∂(q, q̇)`, `∂G/∂q` and the partials of the inverse-dynamics bias
//! `M a + C q̇ + G` (for forward-dynamics Jacobians):
//! [`PlanarArm::mass_matrix_partials`], [`PlanarArm::coriolis_vector_jacobians`],
//! [`PlanarArm::gravity_jacobian`], [`PlanarArm::inverse_dynamics_partials`].

// Index loops mirror the formulas' subscripts (W_jk, H_jk, …); iterator chains would hide them.
#![allow(clippy::needless_range_loop)]

use crate::disturbance::{DisturbanceKind, Impact};
use crate::error::{ConfigError, non_negative, positive};
use crate::hal::JointState;
use crate::integrate::{Dynamics, Located, OdeState, rk4_step, rk4_step_located};
use crate::math::sin_cos;
use crate::model::actuation::{Actuation, ActuatorState};
use crate::model::joint::JointTarget;
use crate::model::spring::Spring;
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

/// Joint-space state of an `N`-link arm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState<const N: usize> {
    /// Joint angles `q` (rad).
    pub q: SVector<f64, N>,
    /// Joint velocities `q̇` (rad/s).
    pub qd: SVector<f64, N>,
}

impl<const N: usize> OdeState for ArmState<N> {
    #[inline]
    fn add_scaled(&self, h: f64, d: &Self) -> Self {
        Self {
            q: self.q.add_scaled(h, &d.q),
            qd: self.qd.add_scaled(h, &d.qd),
        }
    }
    fn is_finite(&self) -> bool {
        OdeState::is_finite(&self.q) && OdeState::is_finite(&self.qd)
    }
}

/// What the link dynamics see over a step, per joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmInput<const N: usize> {
    /// Equilibria `r` (rad).
    pub equilibrium_rad: [f64; N],
    /// Stiffness inputs `u`.
    pub stiffness_input: [f64; N],
    /// External joint torques (N m).
    pub external_torque_nm: [f64; N],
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
    w: [[f64; N]; N],
    wg: [f64; N],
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

    #[inline]
    fn trig(&self, q: &SVector<f64, N>) -> Trig<N> {
        self.trig_with(q, self.gravity_m_per_s2 != 0.0)
    }

    /// The `N(N − 1)/2` relative-angle `sin_cos` evaluations, plus `N` absolute ones if
    /// `absolute`.
    #[inline]
    fn trig_with(&self, q: &SVector<f64, N>, absolute: bool) -> Trig<N> {
        let mut phi = [0.0; N];
        let mut acc = 0.0;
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
        let mut phi = 0.0;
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
        let mut sigma: f64 = 0.0;
        for s in &self.springs {
            let u = s.input_range().max;
            sigma = sigma
                .max(s.stiffness(max_deflection_rad, u))
                .max(s.stiffness(0.0, u));
        }
        let trace_inv = match self.mass_matrix(q).cholesky() {
            Some(ch) => ch.inverse().trace(),
            None => f64::INFINITY,
        };
        crate::math::sqrt(sigma * trace_inv)
    }

    /// Kinetic energy `½ q̇ᵀ M(q) q̇` (J).
    pub fn kinetic_energy(&self, x: &ArmState<N>) -> f64 {
        0.5 * (x.qd.transpose() * self.mass_matrix(&x.q) * x.qd)[(0, 0)]
    }
}

/// An arm with its actuators: the plant simulators step (the N-joint twin of
/// [`crate::model::joint::JointPlant`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmPlant<const N: usize, S> {
    /// The arm.
    pub arm: PlanarArm<N, S>,
    /// How each equilibrium follows its command.
    pub equilibrium_actuation: Actuation,
    /// How each stiffness input follows its command.
    pub stiffness_actuation: Actuation,
    /// Simulated time (s).
    pub t_secs: f64,
    /// Joint state.
    pub x: ArmState<N>,
    /// Equilibrium actuators.
    pub equilibrium: [ActuatorState; N],
    /// Stiffness actuators.
    pub stiffness: [ActuatorState; N],
}

impl<const N: usize, S: Spring> ArmPlant<N, S> {
    /// At rest at `q = r = equilibrium_rad`, time 0.
    pub fn at_rest(
        arm: PlanarArm<N, S>,
        equilibrium_actuation: Actuation,
        stiffness_actuation: Actuation,
        equilibrium_rad: [f64; N],
        stiffness_input: [f64; N],
    ) -> Self {
        let mut stiffness = [ActuatorState::at_rest(0.0); N];
        let mut equilibrium = [ActuatorState::at_rest(0.0); N];
        for i in 0..N {
            stiffness[i] =
                ActuatorState::at_rest(arm.springs[i].input_range().clamp(stiffness_input[i]));
            equilibrium[i] = ActuatorState::at_rest(equilibrium_rad[i]);
        }
        Self {
            arm,
            equilibrium_actuation,
            stiffness_actuation,
            t_secs: 0.0,
            x: ArmState {
                q: SVector::from(equilibrium_rad),
                qd: SVector::zeros(),
            },
            equilibrium,
            stiffness,
        }
    }

    /// Deflection of joint `i`, `q_i − r_i` (rad).
    pub fn deflection_rad(&self, i: usize) -> f64 {
        self.x.q[i] - self.equilibrium[i].value
    }

    /// `T + U_g + Σ U_spring` (J).
    pub fn energy_j(&self) -> f64 {
        let mut e = self.arm.kinetic_energy(&self.x) + self.arm.gravity_energy(&self.x.q);
        for i in 0..N {
            e += self.arm.springs[i].energy(self.deflection_rad(i), self.stiffness[i].value);
        }
        e
    }

    /// Measured states at `stamp_ns` into `out` (length `N`).
    pub fn measure(&self, stamp_ns: u64, out: &mut [JointState]) {
        for (i, o) in out.iter_mut().enumerate().take(N) {
            let r = self.equilibrium[i].value;
            let u = self.stiffness[i].value;
            let d = self.arm.springs[i].preset_rad(u);
            *o = JointState {
                stamp_ns,
                shaft_rad: self.x.q[i],
                shaft_rad_per_sec: self.x.qd[i],
                motor_1_rad: r + d,
                motor_2_rad: r - d,
                currents_a: [0.0; 2],
                stiffness_nm_per_rad: self.arm.springs[i].stiffness(self.deflection_rad(i), u),
            };
        }
    }

    /// Apply the instantaneous part of `impact` on its joint (an impulse: `Δq̇ = M⁻¹ e_j J`; a
    /// release: `q_j = r_j + q0`, all velocities zero).
    pub fn apply_jump(&mut self, impact: &Impact) {
        let j = impact.joint.min(N - 1);
        match impact.kind {
            DisturbanceKind::Impulse { impulse_nms } => {
                let mut e = SVector::<f64, N>::zeros();
                e[j] = impulse_nms;
                if let Some(ch) = self.arm.mass_matrix(&self.x.q).cholesky() {
                    self.x.qd += ch.solve(&e);
                }
            }
            DisturbanceKind::Release { deflection_rad } => {
                self.x.q[j] = self.equilibrium[j].value + deflection_rad;
                self.x.qd = SVector::zeros();
            }
            DisturbanceKind::None | DisturbanceKind::Pulse { .. } => {}
        }
    }

    /// Advance by `h_secs` with RK4, the actuators following `targets`, under constant external
    /// torques.
    pub fn step(&mut self, h_secs: f64, targets: &[JointTarget; N], external_torque_nm: [f64; N]) {
        let mut u = [PreparedArmInput {
            r: [0.0; N],
            c: [0.0; N],
            tau: external_torque_nm,
        }; 3];
        for i in 0..N {
            let spring = &self.arm.springs[i];
            let range = spring.input_range();
            let r = self.equilibrium[i].advance(
                &self.equilibrium_actuation,
                targets[i].equilibrium_rad,
                h_secs,
            );
            let s = self.stiffness[i].advance(
                &self.stiffness_actuation,
                range.clamp(targets[i].stiffness_input),
                h_secs,
            );
            let mut prev: Option<(f64, f64)> = None;
            for k in 0..3 {
                u[k].r[i] = r[k];
                // The coefficient once per distinct input sample (a held input: once).
                let c = match prev {
                    Some((sp, cp)) if sp == s[k] => cp,
                    _ => spring.torque_coefficient(range.clamp(s[k])),
                };
                prev = Some((s[k], c));
                u[k].c[i] = c;
            }
        }
        self.x = rk4_step(&PreparedArm(&self.arm), self.t_secs, &self.x, h_secs, &u);
        self.t_secs += h_secs;
    }

    /// Integrate to `t_end_secs` in steps of at most `max_step_secs`, splitting at the impact's
    /// breakpoints and applying its jumps (the twin of
    /// [`JointPlant::advance_to`](crate::model::joint::JointPlant::advance_to)).
    pub fn advance_to(
        &mut self,
        t_end_secs: f64,
        max_step_secs: f64,
        targets: &[JointTarget; N],
        impact: &Impact,
    ) {
        impact.for_each_substep(self.t_secs, t_end_secs, max_step_secs, |t0, t1, jump| {
            if jump {
                self.apply_jump(impact);
            }
            let mut tau = [0.0; N];
            for (i, t) in tau.iter_mut().enumerate() {
                *t = impact.torque_nm(i, t0);
            }
            self.step(t1 - t0, targets, tau);
            self.t_secs = t1;
        });
    }

    /// One step with instantaneous actuation at `targets` (the actuator states are set to the
    /// targets, whatever the configured actuation), no external torque, stopped just past the
    /// first change of `mode(x)` ([`crate::integrate::rk4_step_located`]; see its notes on
    /// sliding). Returns the time taken and whether
    /// a mode change ended the step.
    pub fn step_located<M: PartialEq>(
        &mut self,
        h_secs: f64,
        targets: &[JointTarget; N],
        mode: impl Fn(&ArmState<N>) -> M,
    ) -> (f64, bool) {
        let mut u = ArmInput {
            equilibrium_rad: [0.0; N],
            stiffness_input: [0.0; N],
            external_torque_nm: [0.0; N],
        };
        for i in 0..N {
            let s = self.arm.springs[i]
                .input_range()
                .clamp(targets[i].stiffness_input);
            self.equilibrium[i] = ActuatorState::at_rest(targets[i].equilibrium_rad);
            self.stiffness[i] = ActuatorState::at_rest(s);
            u.equilibrium_rad[i] = targets[i].equilibrium_rad;
            u.stiffness_input[i] = s;
        }
        let Located {
            state,
            taken_secs,
            event,
        } = rk4_step_located(&self.arm, self.t_secs, &self.x, h_secs, &u, mode);
        self.x = state;
        self.t_secs += taken_secs;
        (taken_secs, event)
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

impl<const N: usize, S: Spring> PlanarArm<N, S> {
    /// `q̈ = M⁻¹(−C q̇ − G − τ_e − B q̇ + τ_ext)` with each spring's torque coefficient given.
    #[inline]
    fn acceleration(
        &self,
        x: &ArmState<N>,
        equilibrium_rad: &[f64; N],
        coefficient: &[f64; N],
        external_torque_nm: &[f64; N],
    ) -> SVector<f64, N> {
        let t = self.trig(&x.q);
        let m = self.mass_matrix_from(&t);
        let mut rhs = -self.coriolis_vector_from(&t, &x.qd) - self.gravity_from(&t);
        for i in 0..N {
            let tau = self.springs[i].torque_with(x.q[i] - equilibrium_rad[i], coefficient[i]);
            rhs[i] += external_torque_nm[i] - tau - self.damping_nm_s_per_rad[i] * x.qd[i];
        }
        solve_spd(&m, &rhs)
    }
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

impl<const N: usize, S: Spring> Dynamics for PlanarArm<N, S> {
    type State = ArmState<N>;
    type Input = ArmInput<N>;
    /// `q̈ = M⁻¹(−C q̇ − G − τ_e − B q̇ + τ_ext)`.
    #[inline]
    fn derivative(&self, _t_secs: f64, x: &ArmState<N>, u: &ArmInput<N>) -> ArmState<N> {
        let mut c = [0.0; N];
        for i in 0..N {
            c[i] = self.springs[i].torque_coefficient(u.stiffness_input[i]);
        }
        ArmState {
            q: x.qd,
            qd: self.acceleration(x, &u.equilibrium_rad, &c, &u.external_torque_nm),
        }
    }
}

/// The arm with the springs' torque coefficients computed once per step: what
/// [`ArmPlant::step`] integrates (the same equations as `PlanarArm`'s [`Dynamics`] impl).
struct PreparedArm<'a, const N: usize, S>(&'a PlanarArm<N, S>);

#[derive(Clone, Copy)]
struct PreparedArmInput<const N: usize> {
    r: [f64; N],
    c: [f64; N],
    tau: [f64; N],
}

impl<const N: usize, S: Spring> Dynamics for PreparedArm<'_, N, S> {
    type State = ArmState<N>;
    type Input = PreparedArmInput<N>;
    #[inline]
    fn derivative(&self, _t_secs: f64, x: &ArmState<N>, u: &PreparedArmInput<N>) -> ArmState<N> {
        ArmState {
            q: x.qd,
            qd: self.0.acceleration(x, &u.r, &u.c, &u.tau),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::actuation::Actuation;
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
        let u = ArmInput {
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
        let u = ArmInput {
            equilibrium_rad: [0.0; 2],
            stiffness_input: [1.0, 0.3],
            external_torque_nm: [0.0; 2],
        };
        let energy = |x: &ArmState<2>| {
            arm.kinetic_energy(x)
                + arm.gravity_energy(&x.q)
                + 0.5 * (x.q[0] * x.q[0] * 1.0 + x.q[1] * x.q[1] * 0.3)
        };
        let mut x = ArmState {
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
}
