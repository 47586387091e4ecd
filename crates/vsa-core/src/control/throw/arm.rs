//! The throwing arm of Braun et al. §VII (issue 14 item 2): a two-link arm in the vertical plane
//! driven by two qbmoves, planned with the box-constrained iLQR ([`super::super::ilqr`]) under
//! the embedded actuation constraints ([`crate::model::embedding`]), and the two arms it is
//! compared with: the same arm with its presets frozen (an SEA), and a rigid arm whose joint
//! speed is bounded by the same motor speed (§VII-C-4, footnote 17: no torque limit).
//!
//! # The body ([`ThrowArm`])
//! Link 1 is `0.10` m long with the elbow cube (`0.6` kg, `0.001` kg m² about its centre) at its
//! end; link 2 is a `0.15` m rod of `0.05` kg with a `0.06` kg ball at its tip. The base is
//! turned by `β = −π/2`, so the arm hangs at `q = 0` and the qbmoves' motor range `±2.876` rad
//! (±15000 ticks) is centred on the hanging configuration. The shoulder is `1.0` m above the
//! floor; the ball leaves the tip at `T` ([`super::BallisticRelease`]).
//!
//! # Which coordinates are embedded, and how the motors' limits are kept
//! Each qbmove has two motors `m₁,₂ = r ± d`. We embed the equilibrium `r` and the preset `d`
//! (Braun's `θ = (r, d)` per joint), each as a range embedding eq. (27)-(29), (39): the servo
//! of bandwidth `α` (eq. (25) with `κ = α`) driven by a command `θ_d = θ_m + Δ v`, `v ∈ [0, 1]`.
//! The plan's inputs are the commands `θ_d` themselves (an affine image of `U`, so the box is
//! the same), and the servo state `(θ, θ̇) = (θ_m + Δ z, Δ ż)` is the canonical state scaled
//! (§VI-C1: with `κ = α` the embedded model is the minimalistic model with `θ_d = σ(v)`,
//! tested in [`crate::model::embedding`]). The planner's model is the core's
//! [`Arm2ServoModel`] with those servos, so the plant that executes the plan is the same plant.
//!
//! - **Ranges.** `d ∈ [0, d_max]` (`d_max = 0.575` rad, 3000 ticks) and
//!   `r ∈ [−(m_max − d_max), m_max − d_max] = ±2.301` rad: then `m₁,₂ = r ± d ∈ ±m_max` for every
//!   state the embedding admits (the commands, and by footnote 14 the servo states).
//! - **Speeds.** A coordinate of bandwidth `α` and range `Δ` moves at most at `αΔ/e` for any
//!   input in `U` (the corrected eq. (40), [`crate::model::embedding::bandwidth_bound`]), so
//!   `|ṁ₁,₂| ≤ |ṙ| + |ḋ| ≤ (α_r Δ_r + α_d Δ_d)/e`. [`Bandwidth::Bound`] splits the motor speed
//!   `ṁ_max = 8` rad/s between the two coordinates (`share` to `d`, the rest to `r`) and takes
//!   each coordinate's bound for its part: the sum is `ṁ_max`, so both motors keep their limit
//!   for every plan. The default share `0.2` gives `α_r = 3.78 s⁻¹` (`6.4` rad/s of `r`) and
//!   `α_d = 7.56 s⁻¹` (`1.6` rad/s of `d`).
//! - [`Bandwidth::PerCoordinate`] gives each coordinate the whole `8` rad/s (the issue's
//!   reading: `α_r = 4.73`, `α_d = 37.8 s⁻¹`, a full preset step reaching 89 % in 0.1 s); the
//!   motors are then only bounded by `16` rad/s, and [`ThrowArm::motor_speed_bound`] says so.
//! - [`Bandwidth::PAPER`] is the paper's own choice above its bound (Figs. 6-7:
//!   `α = 25 s⁻¹` for the equilibrium motors, `15 s⁻¹` for stiffness; footnote 16).
//!
//! # The compared arms
//! - **SEA**: the same model with the preset's box collapsed to one value `d` and the arm
//!   starting at that preset, with the same bandwidths (it is the same arm).
//! - **Rigid** ([`RigidArm`]): the link *is* the motor, `q = m`, each joint a range embedding of
//!   `±m_max` with its speed bound `α = e ṁ_max/(2 m_max) = 3.78 s⁻¹` and no torque limit. Its
//!   state is `(q, q̇)`, so the same [`super::ThrowCost`] applies.
//!
//! # The cost (eq. (48))
//! [`VsaThrowCost`] is `−d + ½∫(w‖F‖² + ε‖u‖²) dt` with `F` the two springs' torques
//! `τ_e(q_i − r_i, d_i)`: its gradient is exact; its Hessian in `x` is the Gauss-Newton
//! `w J_Fᵀ J_F` (the exact one adds `w Σ F_i ∂²F_i`, dropped: it is not positive semidefinite and
//! `w` is small). The default `w = 0`, `ε = 1e-6`. An optional soft limit on the springs'
//! deflections ([`DeflectionPenalty`]) adds `½ρ Σ max(0, |φ_i| − φ_max)² dt`.

use core::f64::consts::{E, FRAC_PI_2};

use nalgebra::{SMatrix, SVector};

use super::super::ilqr::{
    Cost, Dynamics, Ilqr, IlqrError, IlqrProgress, IlqrReport, IlqrWorkspace, ModelDynamics,
    Problem, RunningDerivatives, Stop, control_at, state_at,
};
use super::{BallisticRelease, ThrowCost};
use crate::device::QBMOVE_MOTOR_LIMIT_RAD;
use crate::error::{Allowed, ConfigError, finite, non_negative, positive};
use crate::model::actuation::Actuation;
use crate::model::arm::{Link, PlanarArm};
use crate::model::discrete::{Arm2ServoModel, ModelError};
use crate::model::embedding::{CanonicalState, RangeEmbedding};
use crate::model::spring::{QbmoveSpring, Spring};

/// The qbmove's motor speed limit used throughout (rad/s).
pub const QBMOVE_MOTOR_SPEED_MAX_RAD_PER_SEC: f64 = 8.0;

/// The planner's model of the VSA (and SEA) arm: `x = [q₁, q₂, q̇₁, q̇₂, r₁, ṙ₁, d₁, ḋ₁, r₂, ṙ₂,
/// d₂, ḋ₂]`, `u = [r₁*, d₁*, r₂*, d₂*]`.
pub type VsaThrowModel = Arm2ServoModel<QbmoveSpring>;

/// The two-link qbmove arm and its release (see the [module docs](self)). Every field is
/// configurable; [`ThrowArm::default`] is the arm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThrowArm {
    /// Link 1's length, shoulder to elbow (m); default 0.10.
    pub upper_length_m: f64,
    /// The elbow cube at link 1's end (kg); default 0.6.
    pub elbow_mass_kg: f64,
    /// The elbow cube's inertia about its centre (kg m²); default 0.001.
    pub elbow_inertia_kg_m2: f64,
    /// Link 2's length, elbow to ball (m); default 0.15.
    pub forearm_length_m: f64,
    /// Link 2's rod mass, uniform (kg); default 0.05.
    pub forearm_mass_kg: f64,
    /// The ball at link 2's tip, a point mass (kg); default 0.06.
    pub ball_mass_kg: f64,
    /// Viscous friction per joint (N m s/rad); default 0.
    pub damping_nm_s_per_rad: f64,
    /// Gravity along −y (m/s²); default 9.81.
    pub gravity_m_per_s2: f64,
    /// The direction `q₁ = 0` points along (rad from +x); default `−π/2` (hanging).
    pub base_angle_rad: f64,
    /// The shoulder's height above the floor (m); default 1.0.
    pub shoulder_height_m: f64,
    /// Both joints' spring (its `preset_max_rad` is the preset range); default D3.2.2 eq. (87).
    pub spring: QbmoveSpring,
    /// Each motor's range `±m_max` (rad); default 2.876 (±15000 ticks).
    pub motor_limit_rad: f64,
    /// Each motor's speed limit (rad/s); default 8.
    pub motor_speed_max_rad_per_sec: f64,
}

impl Default for ThrowArm {
    fn default() -> Self {
        Self {
            upper_length_m: 0.10,
            elbow_mass_kg: 0.6,
            elbow_inertia_kg_m2: 0.001,
            forearm_length_m: 0.15,
            forearm_mass_kg: 0.05,
            ball_mass_kg: 0.06,
            damping_nm_s_per_rad: 0.0,
            gravity_m_per_s2: 9.81,
            base_angle_rad: -FRAC_PI_2,
            shoulder_height_m: 1.0,
            spring: QbmoveSpring::PAPER_EQ_87,
            motor_limit_rad: QBMOVE_MOTOR_LIMIT_RAD,
            motor_speed_max_rad_per_sec: QBMOVE_MOTOR_SPEED_MAX_RAD_PER_SEC,
        }
    }
}

/// How the embedded coordinates' bandwidths are chosen (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bandwidth {
    /// The corrected eq. (40) with the motor speed split: `share` (in `[0, 1]`) of it to the
    /// preset, the rest to the equilibrium. Both motors keep their speed limit.
    Bound {
        /// The preset's share of the motor speed; default 0.2.
        preset_speed_share: f64,
    },
    /// The corrected eq. (40) with the whole motor speed for each coordinate (the motors are
    /// bounded by twice their limit only).
    PerCoordinate,
    /// Given bandwidths (s⁻¹), e.g. the paper's [`Bandwidth::PAPER`].
    Fixed {
        /// `α_r`.
        equilibrium_per_sec: f64,
        /// `α_d`.
        preset_per_sec: f64,
    },
}

impl Bandwidth {
    /// The default: the bound with 20 % of the motor speed for the preset.
    pub const DEFAULT: Self = Self::Bound {
        preset_speed_share: 0.2,
    };
    /// Braun et al.'s choice for the DLR arm (Figs. 6-7): 25 s⁻¹ and 15 s⁻¹.
    pub const PAPER: Self = Self::Fixed {
        equilibrium_per_sec: 25.0,
        preset_per_sec: 15.0,
    };
}

impl Default for Bandwidth {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The bandwidths of one arm (s⁻¹).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bandwidths {
    /// The equilibrium's `α_r`.
    pub equilibrium_per_sec: f64,
    /// The preset's `α_d`.
    pub preset_per_sec: f64,
}

/// Which arm is planned.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Variant {
    /// The VSA: both coordinates free, starting at the minimum preset.
    Vsa,
    /// The SEA: the preset frozen at `preset_rad` (and the arm starting there).
    Sea {
        /// The frozen preset (rad).
        preset_rad: f64,
    },
}

impl ThrowArm {
    /// Check every field (the error names it, its value and the allowed range).
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("upper_length_m", self.upper_length_m)?;
        non_negative("elbow_mass_kg", self.elbow_mass_kg)?;
        non_negative("elbow_inertia_kg_m2", self.elbow_inertia_kg_m2)?;
        positive("forearm_length_m", self.forearm_length_m)?;
        non_negative("forearm_mass_kg", self.forearm_mass_kg)?;
        non_negative("ball_mass_kg", self.ball_mass_kg)?;
        if self.forearm_mass_kg + self.ball_mass_kg <= 0.0 {
            return Err(ConfigError::new(
                "ball_mass_kg",
                self.ball_mass_kg,
                Allowed::AtLeast {
                    min: f64::MIN_POSITIVE,
                    reason: "link 2 needs a mass (rod or ball)",
                },
            ));
        }
        non_negative("damping_nm_s_per_rad", self.damping_nm_s_per_rad)?;
        positive("gravity_m_per_s2", self.gravity_m_per_s2)?;
        finite("base_angle_rad", self.base_angle_rad)?;
        finite("shoulder_height_m", self.shoulder_height_m)?;
        QbmoveSpring::new(
            self.spring.a_per_rad,
            self.spring.k_nm,
            self.spring.m_nm_per_rad,
            self.spring.preset_max_rad,
        )?;
        positive("motor_limit_rad", self.motor_limit_rad)?;
        if self.motor_limit_rad <= self.spring.preset_max_rad {
            return Err(ConfigError::new(
                "motor_limit_rad",
                self.motor_limit_rad,
                Allowed::AtLeast {
                    min: self.spring.preset_max_rad,
                    reason: "the motors m = r ± d need room for the preset range",
                },
            ));
        }
        positive(
            "motor_speed_max_rad_per_sec",
            self.motor_speed_max_rad_per_sec,
        )?;
        Ok(())
    }

    /// Link 1 (the elbow cube at its end) and link 2 (rod and ball, lumped).
    pub fn links(&self) -> Result<[Link; 2], ConfigError> {
        self.validate()?;
        let l1 = Link::new(
            self.elbow_mass_kg,
            self.upper_length_m,
            self.elbow_inertia_kg_m2,
            self.upper_length_m,
        )?;
        let (mr, mb, l) = (
            self.forearm_mass_kg,
            self.ball_mass_kg,
            self.forearm_length_m,
        );
        let m = mr + mb;
        let c = (mr * 0.5 * l + mb * l) / m;
        let inertia =
            mr * l * l / 12.0 + mr * (0.5 * l - c) * (0.5 * l - c) + mb * (l - c) * (l - c);
        let l2 = Link::new(m, c, inertia, l)?;
        Ok([l1, l2])
    }

    /// The body with both qbmove springs, base turned to [`ThrowArm::base_angle_rad`].
    pub fn planar_arm(&self) -> Result<PlanarArm<2, QbmoveSpring>, ConfigError> {
        PlanarArm::new(
            self.links()?,
            [self.damping_nm_s_per_rad; 2],
            [self.spring; 2],
            self.gravity_m_per_s2,
        )?
        .with_base_angle_rad(self.base_angle_rad)
    }

    /// The release from the tip.
    pub fn release(&self) -> Result<BallisticRelease<2>, ConfigError> {
        self.validate()?;
        BallisticRelease::new(
            [self.upper_length_m, self.forearm_length_m],
            self.shoulder_height_m,
            self.gravity_m_per_s2,
        )?
        .with_base_angle_rad(self.base_angle_rad)
    }

    /// The equilibrium's range `±(m_max − d_max)` (rad), which keeps `m = r ± d` in range.
    pub fn equilibrium_limit_rad(&self) -> f64 {
        self.motor_limit_rad - self.spring.preset_max_rad
    }

    /// The bandwidths under `bandwidth`. The SEA is the same arm with its preset frozen: it
    /// has the same bandwidths.
    pub fn bandwidths(&self, bandwidth: Bandwidth) -> Result<Bandwidths, ConfigError> {
        self.validate()?;
        let dr = 2.0 * self.equilibrium_limit_rad();
        let dd = self.spring.preset_max_rad;
        let v = self.motor_speed_max_rad_per_sec;
        let (ar, ad) = match bandwidth {
            Bandwidth::Bound { preset_speed_share } => {
                let s = preset_speed_share;
                if !(s > 0.0 && s < 1.0) {
                    return Err(ConfigError::new(
                        "preset_speed_share",
                        s,
                        Allowed::Range { min: 0.0, max: 1.0 },
                    ));
                }
                (E * (1.0 - s) * v / dr, E * s * v / dd)
            }
            Bandwidth::PerCoordinate => (E * v / dr, E * v / dd),
            Bandwidth::Fixed {
                equilibrium_per_sec,
                preset_per_sec,
            } => (
                positive("equilibrium_alpha_per_sec", equilibrium_per_sec)?,
                positive("preset_alpha_per_sec", preset_per_sec)?,
            ),
        };
        Ok(Bandwidths {
            equilibrium_per_sec: ar,
            preset_per_sec: ad,
        })
    }

    /// The largest motor speed any plan with `bw` can reach (rad/s): `(α_r Δ_r + α_d Δ_d)/e`.
    pub fn motor_speed_bound(&self, bw: &Bandwidths) -> f64 {
        let dr = 2.0 * self.equilibrium_limit_rad();
        let dd = self.spring.preset_max_rad;
        (bw.equilibrium_per_sec * dr + bw.preset_per_sec * dd) / E
    }

    /// The planner's model at the control period `h_secs`.
    pub fn vsa_dynamics(
        &self,
        bw: &Bandwidths,
        h_secs: f64,
    ) -> Result<ModelDynamics<VsaThrowModel>, ThrowSetupError> {
        let arm = self.planar_arm()?;
        let model = VsaThrowModel::new(
            arm,
            Actuation::new(Some(bw.equilibrium_per_sec), None)?,
            Actuation::new(Some(bw.preset_per_sec), None)?,
        )
        .map_err(ThrowSetupError::Model)?;
        Ok(ModelDynamics::new(model, h_secs)?)
    }

    /// The command boxes `(lo, hi)` of `variant` (`u = [r₁*, d₁*, r₂*, d₂*]`).
    pub fn vsa_bounds(&self, variant: Variant) -> Result<([f64; 4], [f64; 4]), ConfigError> {
        let r = self.equilibrium_limit_rad();
        let (dlo, dhi) = match variant {
            Variant::Vsa => (0.0, self.spring.preset_max_rad),
            Variant::Sea { preset_rad } => {
                let d = crate::error::in_range(
                    "preset_rad",
                    preset_rad,
                    0.0,
                    self.spring.preset_max_rad,
                )?;
                (d, d)
            }
        };
        Ok(([-r, dlo, -r, dlo], [r, dhi, r, dhi]))
    }

    /// Hanging at rest (`q = 0`, `r = 0`) at the variant's starting preset: the minimum for the
    /// VSA, the frozen one for the SEA.
    pub fn vsa_start(&self, variant: Variant) -> SVector<f64, 12> {
        let d = match variant {
            Variant::Vsa => 0.0,
            Variant::Sea { preset_rad } => preset_rad,
        };
        let mut x = SVector::<f64, 12>::zeros();
        x[6] = d;
        x[10] = d;
        x
    }

    /// The rigid arm with the same motors.
    pub fn rigid(&self, h_secs: f64) -> Result<RigidArm, ConfigError> {
        self.validate()?;
        RigidArm::new(
            self.motor_limit_rad,
            E * self.motor_speed_max_rad_per_sec / (2.0 * self.motor_limit_rad),
            h_secs,
        )
    }

    /// The throwing cost of the VSA/SEA model.
    pub fn vsa_cost(
        &self,
        epsilon: f64,
        effort_weight: f64,
        dt_secs: f64,
    ) -> Result<VsaThrowCost, ConfigError> {
        Ok(VsaThrowCost {
            throw: ThrowCost::new(self.release()?, epsilon, dt_secs)?,
            spring: self.spring,
            effort_weight: non_negative("effort_weight", effort_weight)?,
            deflection: DeflectionPenalty::NONE,
        })
    }
}

/// Why a throwing problem cannot be set up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ThrowSetupError {
    /// A parameter out of range.
    Config(ConfigError),
    /// The model refused its actuation.
    Model(ModelError),
}

impl From<ConfigError> for ThrowSetupError {
    fn from(e: ConfigError) -> Self {
        Self::Config(e)
    }
}

impl core::fmt::Display for ThrowSetupError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Config(e) => write!(f, "{e}"),
            Self::Model(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for ThrowSetupError {}

/// The rigid arm: `q = m`, each joint a range embedding of `±m_max` with bandwidth `α`, stepped
/// exactly under held commands. `x = [q₁, q₂, q̇₁, q̇₂]`, `u = [q₁*, q₂*]` in `±m_max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidArm {
    embedding: RangeEmbedding,
    h_secs: f64,
}

impl RigidArm {
    /// Joints within `±limit_rad`, bandwidth `alpha_per_sec`, control period `h_secs`.
    pub fn new(limit_rad: f64, alpha_per_sec: f64, h_secs: f64) -> Result<Self, ConfigError> {
        Ok(Self {
            embedding: RangeEmbedding::new(-limit_rad, limit_rad, alpha_per_sec)?,
            h_secs: positive("h_secs", h_secs)?,
        })
    }

    /// The joint range `±m_max` (rad).
    pub fn limit_rad(&self) -> f64 {
        self.embedding.theta_max()
    }

    /// The bandwidth (s⁻¹).
    pub fn alpha_per_sec(&self) -> f64 {
        self.embedding.alpha_per_sec()
    }

    /// The command box `(lo, hi)`.
    pub fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        let l = self.limit_rad();
        ([-l; 2], [l; 2])
    }

    fn joint(&self, q: f64, qd: f64, u: f64) -> (f64, f64, [[f64; 2]; 2], [f64; 2]) {
        let e = &self.embedding;
        let w = e.width();
        let s = CanonicalState {
            z: (q - e.theta_min()) / w,
            z_rate: qd / w,
        };
        let st = e.step(&s, (u - e.theta_min()) / w, self.h_secs);
        // (q, q̇) = (θ_m + Δz, Δż): the state Jacobian is the canonical one, the input's is
        // scaled by Δ/Δ.
        (
            e.theta(st.next.z),
            w * st.next.z_rate,
            st.d_state,
            st.d_input,
        )
    }
}

impl Dynamics<4, 2> for RigidArm {
    type Error = ModelError;
    fn step(
        &self,
        _k: usize,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 2>,
    ) -> Result<SVector<f64, 4>, ModelError> {
        check_finite(x.as_slice(), u.as_slice())?;
        let mut out = SVector::<f64, 4>::zeros();
        for i in 0..2 {
            let (q, qd, _, _) = self.joint(x[i], x[2 + i], u[i]);
            out[i] = q;
            out[2 + i] = qd;
        }
        Ok(out)
    }
    fn jacobians(
        &self,
        _k: usize,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 2>,
    ) -> Result<(SMatrix<f64, 4, 4>, SMatrix<f64, 4, 2>), ModelError> {
        check_finite(x.as_slice(), u.as_slice())?;
        let mut a = SMatrix::<f64, 4, 4>::zeros();
        let mut b = SMatrix::<f64, 4, 2>::zeros();
        for i in 0..2 {
            let (_, _, ds, du) = self.joint(x[i], x[2 + i], u[i]);
            // Scaling by Δ on both sides leaves the z-z and ż-ż blocks, and divides/multiplies
            // the cross terms consistently: ∂q⁺/∂q̇ = ∂z⁺/∂ż, ∂q̇⁺/∂q = ∂ż⁺/∂z (all in Δ units).
            a[(i, i)] = ds[0][0];
            a[(i, 2 + i)] = ds[0][1];
            a[(2 + i, i)] = ds[1][0];
            a[(2 + i, 2 + i)] = ds[1][1];
            b[(i, i)] = du[0];
            b[(2 + i, i)] = du[1];
        }
        Ok((a, b))
    }
}

fn check_finite(x: &[f64], u: &[f64]) -> Result<(), ModelError> {
    for (field, v) in [("state", x), ("input", u)] {
        if let Some((index, &value)) = v.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ModelError::NonFinite {
                field,
                index,
                value,
            });
        }
    }
    Ok(())
}

/// Eq. (48) for the VSA/SEA model: [`ThrowCost`] plus the effort `½ w ‖F‖² dt`, `F_i =
/// τ_e(q_i − r_i, d_i)` (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VsaThrowCost {
    /// The release and the `ε` regularization.
    pub throw: ThrowCost<2>,
    /// Both joints' spring.
    pub spring: QbmoveSpring,
    /// `w` (per N² m² s); 0 by default.
    pub effort_weight: f64,
    /// A soft limit on the springs' deflections; none by default.
    pub deflection: DeflectionPenalty,
}

/// A soft limit on the springs' deflections `φ_i = q_i − r_i`, as Braun et al. treat the
/// constraints the embedding cannot hold (§VII-C: "treated as soft-constraints and embedded
/// through penalty terms in the objective functional"): the running cost
/// `½ ρ Σ_i max(0, |φ_i| − φ_max)² dt`, exact gradient and Hessian (piecewise quadratic).
///
/// The qbmove's spring eq. (87) stiffens exponentially with deflection, and nothing in the
/// issue's limits bounds it: a throw planned without this limit reaches deflections of about
/// 0.77 rad and spring torques near 15 N m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeflectionPenalty {
    /// `φ_max` (rad), `> 0`; `+∞` for none.
    pub limit_rad: f64,
    /// `ρ` (per rad² s), `≥ 0`.
    pub weight: f64,
}

impl DeflectionPenalty {
    /// No limit.
    pub const NONE: Self = Self {
        limit_rad: f64::INFINITY,
        weight: 0.0,
    };

    /// The default weight `ρ = 10⁷` per rad² s: a 0.01 rad excess held for 0.1 s costs 50 m of
    /// throw. It has to be that stiff: the spring's torque grows exponentially with the
    /// deflection, so a weak penalty is worth paying (with `ρ = 10⁴` a 0.4 rad limit still let
    /// 0.47-0.8 rad through).
    pub const DEFAULT_WEIGHT: f64 = 1e7;

    /// A checked penalty: `limit_rad > 0` (`+∞` allowed), `weight ≥ 0`.
    pub fn new(limit_rad: f64, weight: f64) -> Result<Self, ConfigError> {
        if limit_rad.is_nan() || limit_rad <= 0.0 {
            return Err(ConfigError::new(
                "deflection_limit_rad",
                limit_rad,
                Allowed::Positive,
            ));
        }
        Ok(Self {
            limit_rad,
            weight: non_negative("deflection_weight", weight)?,
        })
    }

    fn active(&self) -> bool {
        self.weight > 0.0 && self.limit_rad.is_finite()
    }
}

impl VsaThrowCost {
    /// The same cost with a deflection limit.
    pub fn with_deflection_limit(self, deflection: DeflectionPenalty) -> Self {
        Self { deflection, ..self }
    }

    /// `(excess, sign)` of joint `i`'s deflection beyond the limit.
    fn excess(&self, x: &SVector<f64, 12>, i: usize) -> (f64, f64) {
        let phi = x[i] - x[4 + 4 * i];
        let e = phi.abs() - self.deflection.limit_rad;
        if e > 0.0 {
            (e, phi.signum())
        } else {
            (0.0, 0.0)
        }
    }

    /// `F_i` and `∂F_i/∂x` (non-zero at `q_i`, `r_i`, `d_i`).
    fn force(&self, x: &SVector<f64, 12>, i: usize) -> (f64, [(usize, f64); 3]) {
        let (q, r, d) = (x[i], x[4 + 4 * i], x[6 + 4 * i]);
        let (tau, sigma) = self.spring.torque_and_stiffness(q - r, d);
        let dd = self.spring.d_torque_d_input(q - r, d);
        (tau, [(i, sigma), (4 + 4 * i, -sigma), (6 + 4 * i, dd)])
    }
}

impl Cost<12, 4> for VsaThrowCost {
    fn running(&self, k: usize, x: &SVector<f64, 12>, u: &SVector<f64, 4>) -> f64 {
        let mut c = Cost::<12, 4>::running(&self.throw, k, x, u);
        if self.effort_weight != 0.0 {
            for i in 0..2 {
                let (f, _) = self.force(x, i);
                c += 0.5 * self.effort_weight * self.throw.dt_secs * f * f;
            }
        }
        if self.deflection.active() {
            for i in 0..2 {
                let (e, _) = self.excess(x, i);
                c += 0.5 * self.deflection.weight * self.throw.dt_secs * e * e;
            }
        }
        c
    }
    fn running_derivatives(
        &self,
        k: usize,
        x: &SVector<f64, 12>,
        u: &SVector<f64, 4>,
    ) -> RunningDerivatives<12, 4> {
        let mut d = Cost::<12, 4>::running_derivatives(&self.throw, k, x, u);
        if self.effort_weight != 0.0 {
            let w = self.effort_weight * self.throw.dt_secs;
            for i in 0..2 {
                let (f, j) = self.force(x, i);
                for &(a, ja) in &j {
                    d.l_x[a] += w * f * ja;
                    for &(b, jb) in &j {
                        d.l_xx[(a, b)] += w * ja * jb;
                    }
                }
            }
        }
        if self.deflection.active() {
            let w = self.deflection.weight * self.throw.dt_secs;
            for i in 0..2 {
                let (e, sign) = self.excess(x, i);
                if e > 0.0 {
                    let (q, r) = (i, 4 + 4 * i);
                    d.l_x[q] += w * e * sign;
                    d.l_x[r] -= w * e * sign;
                    d.l_xx[(q, q)] += w;
                    d.l_xx[(r, r)] += w;
                    d.l_xx[(q, r)] -= w;
                    d.l_xx[(r, q)] -= w;
                }
            }
        }
        d
    }
    fn terminal(&self, x: &SVector<f64, 12>) -> f64 {
        Cost::<12, 4>::terminal(&self.throw, x)
    }
    fn terminal_derivatives(
        &self,
        x: &SVector<f64, 12>,
    ) -> (SVector<f64, 12>, SMatrix<f64, 12, 12>) {
        Cost::<12, 4>::terminal_derivatives(&self.throw, x)
    }
}

// ---------------------------------------------------------------------------------------------
// Planning: a multi-start iLQR in caller buffers

/// The shape of a starting guess's equilibrium commands (both joints alike).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Guess {
    /// Hold the hanging equilibrium, `r* = 0`.
    Hold,
    /// Swing forward at once, `r* = +r_max`.
    Forward,
    /// Swing back for the first half of the horizon, then forward (`∓r_max`).
    BackThenForward,
}

/// Every [`Guess`].
pub const GUESSES: [Guess; 3] = [Guess::Hold, Guess::Forward, Guess::BackThenForward];

/// Where the returned plan started.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    /// A [`Guess`] with the preset command held at `preset_rad` (the rigid arm: 0).
    Guess {
        /// The equilibrium pattern.
        guess: Guess,
        /// The preset command (rad).
        preset_rad: f64,
    },
    /// The caller's warm start.
    Warm,
}

/// One throwing problem: the arm, its bandwidths, which variant, the horizon and eq. (48)'s
/// weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThrowProblem {
    /// The arm.
    pub arm: ThrowArm,
    /// The embedded coordinates' bandwidths ([`ThrowArm::bandwidths`]).
    pub bandwidths: Bandwidths,
    /// VSA or SEA (the rigid arm is [`plan_rigid`]).
    pub variant: Variant,
    /// `T` (s), `> 0`; the 1 s.
    pub horizon_secs: f64,
    /// Control periods in `T`, `≥ 1`.
    pub steps: usize,
    /// `ε`; the issue's `1e-6`.
    pub epsilon: f64,
    /// `w`; the 0.
    pub effort_weight: f64,
    /// A soft deflection limit ([`DeflectionPenalty::NONE`] by default).
    pub deflection: DeflectionPenalty,
}

impl ThrowProblem {
    /// The control period `T/steps` (s).
    pub fn h_secs(&self) -> f64 {
        self.horizon_secs / self.steps as f64
    }

    fn check(&self) -> Result<(), ConfigError> {
        positive("horizon_secs", self.horizon_secs)?;
        if self.steps == 0 {
            return Err(ConfigError::new(
                "steps",
                0.0,
                Allowed::AtLeast {
                    min: 1.0,
                    reason: "a plan needs a control period",
                },
            ));
        }
        Ok(())
    }
}

/// The best plan of a multi-start ([`plan_vsa`], [`plan_rigid`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThrowPlanReport {
    /// The distance of the planned release (m), signed, forward positive.
    pub distance_m: f64,
    /// The iLQR's report of that start.
    pub report: IlqrReport<ModelError>,
    /// Which start it was.
    pub start: Start,
    /// Starts tried.
    pub starts: usize,
    /// Iterations summed over every start.
    pub total_iterations: usize,
    /// Starts whose plan failed the refinement check ([`FIDELITY_TOLERANCE`]).
    pub rejected: usize,
    /// The returned plan's distance with the link integrated at a quarter of the control
    /// period ([`REFINEMENT`] substeps, the same held commands).
    pub refined_distance_m: f64,
}

/// Substeps per control period of the refinement check.
pub const REFINEMENT: usize = 4;

/// A start's plan is kept only if its distance with the link integrated at `h/`[`REFINEMENT`]
/// differs from the planned one by at most this, relative (to `max(|d|, 1 m)`).
pub const FIDELITY_TOLERANCE: f64 = 0.01;

/// Why planning failed before any plan existed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ThrowError {
    /// The setup.
    Setup(ThrowSetupError),
    /// The solver refused the problem (buffers, boxes).
    Solver(IlqrError),
    /// No start gave a finite distance.
    NoFinitePlan,
    /// Every start's plan failed the refinement check: the control period is too long for the
    /// springs' stiffness along the plan (more steps are needed).
    NoAccuratePlan {
        /// How many were rejected.
        rejected: usize,
    },
}

impl From<ThrowSetupError> for ThrowError {
    fn from(e: ThrowSetupError) -> Self {
        Self::Setup(e)
    }
}

impl From<ConfigError> for ThrowError {
    fn from(e: ConfigError) -> Self {
        Self::Setup(ThrowSetupError::Config(e))
    }
}

impl From<IlqrError> for ThrowError {
    fn from(e: IlqrError) -> Self {
        Self::Solver(e)
    }
}

impl core::fmt::Display for ThrowError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Setup(e) => write!(f, "{e}"),
            Self::Solver(e) => write!(f, "{e}"),
            Self::NoFinitePlan => write!(f, "no start gave a finite throwing distance"),
            Self::NoAccuratePlan { rejected } => write!(
                f,
                "all {rejected} plans change by more than {}% when the link is integrated at a \
                 quarter of the control period: increase `steps`",
                FIDELITY_TOLERANCE * 100.0
            ),
        }
    }
}

impl core::error::Error for ThrowError {}

/// What a planner reports while it runs ([`Progress`]).
#[derive(Clone, Copy, Debug)]
pub enum PlanEvent<'a> {
    /// One iLQR iteration of start `start_index`.
    Iteration {
        /// The start (0-based, in the order tried).
        start_index: usize,
        /// The iteration.
        progress: &'a IlqrProgress,
    },
    /// A start finished.
    Start {
        /// The start (0-based).
        index: usize,
        /// Which it was.
        start: &'a Start,
        /// Its iLQR report.
        report: &'a IlqrReport<ModelError>,
        /// Its planned distance (m); NaN if it has no trajectory.
        distance_m: f64,
        /// The distance of its commands simulated with the step refined (m): a start whose
        /// two distances differ by more than [`FIDELITY_TOLERANCE`] exploits the integrator's
        /// error and cannot be the best.
        refined_distance_m: f64,
        /// Whether it passed that check.
        accurate: bool,
    },
}

/// A progress callback: every iteration of every start, and each start's end.
pub type Progress<'a> = &'a mut dyn FnMut(PlanEvent<'_>);

#[allow(clippy::too_many_arguments)]
fn multistart<D, C, const NX: usize, const NU: usize>(
    dynamics: &D,
    cost: &C,
    x0: SVector<f64, NX>,
    lo: &[f64],
    hi: &[f64],
    n: usize,
    opts: &Ilqr,
    starts: &[Start],
    warm: Option<&[f64]>,
    fill: &dyn Fn(&Start, usize, &mut [f64]),
    distance: &dyn Fn(&SVector<f64, NX>) -> f64,
    verify: &dyn Fn(&[f64]) -> f64,
    ws: &mut IlqrWorkspace<'_>,
    best_x: &mut [f64],
    best_u: &mut [f64],
    progress: Option<Progress<'_>>,
) -> Result<ThrowPlanReport, ThrowError>
where
    D: Dynamics<NX, NU, Error = ModelError>,
    C: Cost<NX, NU>,
{
    let (nx, nu) = ((n + 1) * NX, n * NU);
    for (field, len, need) in [("best_x", best_x.len(), nx), ("best_u", best_u.len(), nu)] {
        if len < need {
            return Err(ThrowError::Solver(IlqrError::BufferTooShort {
                field,
                required: need,
                available: len,
            }));
        }
    }
    if let Some(w) = warm
        && w.len() < nu
    {
        return Err(ThrowError::Solver(IlqrError::BufferTooShort {
            field: "warm",
            required: nu,
            available: w.len(),
        }));
    }
    let mut progress = progress;
    let mut best: Option<ThrowPlanReport> = None;
    let mut total = 0;
    let mut rejected = 0;
    let count = starts.len() + usize::from(warm.is_some());
    for i in 0..count {
        let start = if i < starts.len() {
            starts[i]
        } else {
            Start::Warm
        };
        match (&start, warm) {
            (Start::Warm, Some(w)) => ws.u[..nu].copy_from_slice(&w[..nu]),
            _ => {
                for k in 0..n {
                    fill(&start, k, &mut ws.u[k * NU..(k + 1) * NU]);
                }
            }
        }
        ws.feedforward[..nu].fill(0.0);
        let problem = Problem {
            dynamics,
            cost,
            x0,
            u_lo: lo,
            u_hi: hi,
            horizon: n,
        };
        let report = opts.solve_observed(&problem, ws, &mut |p| {
            if let Some(cb) = progress.as_mut() {
                cb(PlanEvent::Iteration {
                    start_index: i,
                    progress: p,
                });
            }
        })?;
        total += report.iterations;
        // A nominal rollout that never completed leaves no trajectory to measure.
        let no_trajectory = report.iterations == 0
            && matches!(
                report.stop,
                Stop::NonFinite { .. } | Stop::Model { .. } | Stop::Diverged { .. }
            );
        let d = if no_trajectory {
            f64::NAN
        } else {
            distance(&state_at::<NX>(ws.x, n))
        };
        // The plan must hold when its step is refined: a plan that exploits the integrator's
        // error at the control period (a stiff spring at a large deflection) is rejected.
        let fine = verify(&ws.u[..nu]);
        let accurate = (fine - d).abs() <= FIDELITY_TOLERANCE * d.abs().max(1.0);
        if !accurate {
            rejected += 1;
        }
        if let Some(p) = progress.as_mut() {
            p(PlanEvent::Start {
                index: i,
                start: &start,
                report: &report,
                distance_m: d,
                refined_distance_m: fine,
                accurate,
            });
        }
        if d.is_finite() && accurate && best.as_ref().is_none_or(|b| d > b.distance_m) {
            best_x[..nx].copy_from_slice(&ws.x[..nx]);
            best_u[..nu].copy_from_slice(&ws.u[..nu]);
            best = Some(ThrowPlanReport {
                distance_m: d,
                report,
                start,
                starts: count,
                total_iterations: 0,
                rejected: 0,
                refined_distance_m: fine,
            });
        }
    }
    let mut best = best.ok_or(if rejected > 0 {
        ThrowError::NoAccuratePlan { rejected }
    } else {
        ThrowError::NoFinitePlan
    })?;
    best.total_iterations = total;
    best.rejected = rejected;
    Ok(best)
}

fn pattern(guess: Guess, limit: f64, k: usize, n: usize) -> f64 {
    match guess {
        Guess::Hold => 0.0,
        Guess::Forward => limit,
        Guess::BackThenForward => {
            if 2 * k < n {
                -limit
            } else {
                limit
            }
        }
    }
}

/// The VSA's (or SEA's) best plan over the starts: each [`Guess`] with the preset command at
/// each of `preset_guesses_rad` (clamped into the variant's box; the SEA's is one value), and
/// `warm` if given. The best trajectory (`(steps+1)·12` states, `steps·4` commands) is left in
/// `best_x`, `best_u`; `ws` is scratch of the same horizon.
///
/// The VSA needs a preset guess above 0: at `d = 0` the qbmove's torque does not depend on
/// `d` (`∂τ_e/∂d = 0`, the rank condition eq. (19) is 0 there), so a plan that never leaves
/// the minimum preset is a stationary point.
#[allow(clippy::too_many_arguments)]
pub fn plan_vsa(
    problem: &ThrowProblem,
    opts: &Ilqr,
    preset_guesses_rad: &[f64],
    warm: Option<&[f64]>,
    ws: &mut IlqrWorkspace<'_>,
    best_x: &mut [f64],
    best_u: &mut [f64],
    progress: Option<Progress<'_>>,
) -> Result<ThrowPlanReport, ThrowError> {
    problem.check()?;
    let arm = &problem.arm;
    let h = problem.h_secs();
    let dynamics = arm.vsa_dynamics(&problem.bandwidths, h)?;
    let cost = arm
        .vsa_cost(problem.epsilon, problem.effort_weight, h)?
        .with_deflection_limit(problem.deflection);
    let (lo, hi) = arm.vsa_bounds(problem.variant)?;
    let release = arm.release()?;
    let mut starts = [Start::Warm; 3 * MAX_PRESET_GUESSES];
    let mut count = 0;
    let presets: &[f64] = match problem.variant {
        Variant::Sea { .. } => &[0.0],
        Variant::Vsa => preset_guesses_rad,
    };
    for &p in presets.iter().take(MAX_PRESET_GUESSES) {
        for g in GUESSES {
            starts[count] = Start::Guess {
                guess: g,
                preset_rad: p.clamp(lo[1], hi[1]),
            };
            count += 1;
        }
    }
    let r = arm.equilibrium_limit_rad();
    let n = problem.steps;
    multistart(
        &dynamics,
        &cost,
        arm.vsa_start(problem.variant),
        &lo,
        &hi,
        n,
        opts,
        &starts[..count],
        warm,
        &|s, k, out| {
            if let Start::Guess { guess, preset_rad } = s {
                let rr = pattern(*guess, r, k, n);
                out.copy_from_slice(&[rr, *preset_rad, rr, *preset_rad]);
            }
        },
        &|x: &SVector<f64, 12>| release.distance(&[x[0], x[1]], &[x[2], x[3]]),
        &|u: &[f64]| {
            let mut x = arm.vsa_start(problem.variant);
            let hs = h / REFINEMENT as f64;
            for k in 0..n {
                let uk = control_at::<4>(u, k);
                for _ in 0..REFINEMENT {
                    match dynamics.model.step(&x, &uk, hs) {
                        Ok(next) => x = next,
                        Err(_) => return f64::NAN,
                    }
                }
            }
            release.distance(&[x[0], x[1]], &[x[2], x[3]])
        },
        ws,
        best_x,
        best_u,
        progress,
    )
}

/// The most preset guesses [`plan_vsa`] uses.
pub const MAX_PRESET_GUESSES: usize = 4;

/// The rigid arm's best plan over every [`Guess`] (and `warm`), as [`plan_vsa`] (`4` states,
/// `2` commands per step).
#[allow(clippy::too_many_arguments)]
pub fn plan_rigid(
    problem: &ThrowProblem,
    opts: &Ilqr,
    warm: Option<&[f64]>,
    ws: &mut IlqrWorkspace<'_>,
    best_x: &mut [f64],
    best_u: &mut [f64],
    progress: Option<Progress<'_>>,
) -> Result<ThrowPlanReport, ThrowError> {
    problem.check()?;
    let arm = &problem.arm;
    let h = problem.h_secs();
    let rigid = arm.rigid(h)?;
    let (lo, hi) = rigid.bounds();
    let release = arm.release()?;
    let cost = ThrowCost::new(release, problem.epsilon, h)?;
    let starts = GUESSES.map(|guess| Start::Guess {
        guess,
        preset_rad: 0.0,
    });
    let l = rigid.limit_rad();
    let n = problem.steps;
    multistart(
        &rigid,
        &cost,
        SVector::<f64, 4>::zeros(),
        &lo,
        &hi,
        n,
        opts,
        &starts,
        warm,
        &|s, k, out| {
            if let Start::Guess { guess, .. } = s {
                let q = pattern(*guess, l, k, n);
                out.copy_from_slice(&[q, q]);
            }
        },
        &|x: &SVector<f64, 4>| release.distance(&[x[0], x[1]], &[x[2], x[3]]),
        // The rigid arm's step is exact: nothing to refine.
        &|u: &[f64]| {
            let mut x = SVector::<f64, 4>::zeros();
            for k in 0..n {
                match rigid.step(k, &x, &control_at::<2>(u, k)) {
                    Ok(next) => x = next,
                    Err(_) => return f64::NAN,
                }
            }
            release.distance(&[x[0], x[1]], &[x[2], x[3]])
        },
        ws,
        best_x,
        best_u,
        progress,
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;
