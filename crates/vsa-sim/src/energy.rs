//! Torque-driven plants for the energy experiments of D3.2.2 §3: a link (or an N-link planar
//! arm) actuated by a motor through a series spring (SEA) or with a spring in parallel (PEA),
//! tracking a periodic trajectory, with the motor effort measured.
//!
//! # The plants
//! - **SEA** (eq. (27)-(28); eq. (62) for one joint): `M(q)q̈ + C(q, q̇)q̇ + G(q) + B q̇ =
//!   K(θ − q)` on the link side, `J_m θ̈ + K(θ − q) = τ` on the motor side.
//! - **PEA** (eq. (26); eq. (63) for one joint): `M(q)q̈ + C(q, q̇)q̇ + G(q) + B q̇ +
//!   K(q − q_e) = τ`.
//!
//! `M`, `C`, `G` are the core's `PlanarArm` (one link: `M = mL² + I`, `G = mgL cos q`).
//!
//! # The controller
//! Each motor torque is the model's feed-forward plus a PD:
//! - SEA: `τ = J_m(f̈/K + q̈_d) + f` (eq. (44)) `+ k_p(θ_d − θ) + k_d(θ̇_d − θ̇)`, with
//!   `θ_d = f/K + q_d`, `θ̇_d = ḟ/K + q̇_d` (eq. (41)-(42));
//! - PEA: `τ = f + K(q_d − q_e)` (eq. (26)) `+ k_p(q_d − q) + k_d(q̇_d − q̇)`;
//!
//! where `f, ḟ, f̈` are the link-side inverse dynamics along `q_d` and their time
//! derivatives, given by the caller with the trajectory ([`Desired`]). The default gains
//! ([`Gains::default`]) are `k_p = 1 N m/rad`, `k_d = 0.05 N m s/rad`: with the plant started on
//! the trajectory (the state at `t = 0` is the desired one) the PD only corrects integration
//! error, so the measured effort is the feed-forward's.
//!
//! # What is measured ([`Effort`])
//! Over the last of the simulated cycles: `J₁ = Σ_j ∫(τ_j θ̇_j)² dt`, `J₂ = Σ_j ∫τ_j² dt`
//! (eq. (36)-(37); for the PEA `θ̇ = q̇`), and the RMS motor current of eq. (64),
//! `I_RMS,j = √((1/T)∫(τ_j/K_I)² dt)` with the torque constant `K_I` (18.4 mN m/A in §3.6.3).
//! The integration is classical RK4 with the torque held over each step (the controller runs
//! at the integration rate), the integrals by the rectangle rule over the periodic grid.

use vsa_core::ConfigError;
use vsa_core::control::energy::optimal::sea_nonlinear_motor;
use vsa_core::error::{finite, non_negative, positive};
use vsa_core::model::arm::PlanarArm;
use vsa_core::model::spring::{LinearSpring, QbmoveSpring, Spring};

use nalgebra::SVector;

/// How the motor drives the link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Actuation<const N: usize> {
    /// A series spring of stiffness `stiffness_nm_per_rad` (each `> 0`) between the motor,
    /// of rotor inertia `motor_inertia_kg_m2`, and the link.
    Sea {
        /// `K_j` (N m/rad).
        stiffness_nm_per_rad: [f64; N],
        /// `J_m,j` (kg m²).
        motor_inertia_kg_m2: [f64; N],
    },
    /// A parallel spring of stiffness `stiffness_nm_per_rad` (each `≥ 0`) relaxed at
    /// `preload_rad`, the motor on the link.
    Pea {
        /// `K_j` (N m/rad).
        stiffness_nm_per_rad: [f64; N],
        /// `q_e,j` (rad).
        preload_rad: [f64; N],
    },
    /// A qbmove (D3.2.2 eq. (87)) in series at the constant preset `preset_rad`: the link
    /// feels `−τ_e(q − θ, d)`, the motor `τ + τ_e(q − θ, d)`.
    SeaQbmove {
        /// The spring.
        spring: QbmoveSpring,
        /// `d_j` (rad), within `[0, spring.preset_max_rad]`.
        preset_rad: [f64; N],
        /// `J_m,j` (kg m²).
        motor_inertia_kg_m2: [f64; N],
    },
    /// A qbmove in parallel at the constant preset `preset_rad`, relaxed at `preload_rad`:
    /// the link feels `τ − τ_e(q − q_e, d)` (eq. (54)).
    PeaQbmove {
        /// The spring.
        spring: QbmoveSpring,
        /// `d_j` (rad), within `[0, spring.preset_max_rad]`.
        preset_rad: [f64; N],
        /// `q_e,j` (rad).
        preload_rad: [f64; N],
    },
}

impl<const N: usize> Actuation<N> {
    /// The motor is a separate body (a series spring).
    fn series(&self) -> bool {
        matches!(self, Self::Sea { .. } | Self::SeaQbmove { .. })
    }
}

/// The tracking PD of the [module docs](self) (on the motor for the SEA, on the link for the
/// PEA).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// `k_p` (N m/rad).
    pub kp_nm_per_rad: f64,
    /// `k_d` (N m s/rad).
    pub kd_nm_s_per_rad: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Self {
            kp_nm_per_rad: 1.0,
            kd_nm_s_per_rad: 0.05,
        }
    }
}

/// One joint's desired motion at one instant, with the link-side inverse dynamics along it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Desired {
    /// `q_d` (rad).
    pub q_rad: f64,
    /// `q̇_d` (rad/s).
    pub qd_rad_per_sec: f64,
    /// `q̈_d` (rad/s²).
    pub qdd_rad_per_s2: f64,
    /// `f = M q̈_d + C q̇_d + G + B q̇_d` (N m).
    pub f_nm: f64,
    /// `ḟ` (N m/s).
    pub fd_nm_per_sec: f64,
    /// `f̈` (N m/s²).
    pub fdd_nm_per_s2: f64,
}

/// The motor effort measured over one cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Effort<const N: usize> {
    /// `J₁` per joint (W² s).
    pub j1: [f64; N],
    /// `J₂` per joint (N² m² s).
    pub j2: [f64; N],
    /// `I_RMS` per joint (A), eq. (64).
    pub rms_current_a: [f64; N],
    /// The largest `|q_d − q|` over the measured cycle (rad).
    pub max_tracking_error_rad: f64,
}

/// The torque constant of §3.6.3 (N m/A): 18.4 mN m/A.
pub const TORQUE_CONSTANT_NM_PER_A: f64 = 18.4e-3;

/// The simulation's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Run {
    /// The trajectory's period `T` (s).
    pub period_secs: f64,
    /// Cycles simulated; the last is measured.
    pub cycles: u32,
    /// RK4 steps per cycle.
    pub steps_per_cycle: u32,
    /// The PD.
    pub gains: Gains,
    /// The motor's torque constant `K_I` (N m/A).
    pub torque_constant_nm_per_a: f64,
}

impl Run {
    fn validate(&self) -> Result<(), ConfigError> {
        positive("period_secs", self.period_secs)?;
        positive("cycles", f64::from(self.cycles))?;
        if self.steps_per_cycle < 16 {
            return Err(ConfigError::new(
                "steps_per_cycle",
                f64::from(self.steps_per_cycle),
                vsa_core::error::Allowed::AtLeast {
                    min: 16.0,
                    reason: "the cycle must be resolved",
                },
            ));
        }
        non_negative("kp_nm_per_rad", self.gains.kp_nm_per_rad)?;
        non_negative("kd_nm_s_per_rad", self.gains.kd_nm_s_per_rad)?;
        positive("torque_constant_nm_per_a", self.torque_constant_nm_per_a)?;
        Ok(())
    }
}

/// `(θ_d, θ̇_d, τ_ff, q_d, q̇_d)` per joint at one instant.
type Reference<const N: usize> = ([f64; N], [f64; N], [f64; N], [f64; N], [f64; N]);

/// The state: link `q, q̇` and, for the SEA, motor `θ, θ̇`.
#[derive(Clone, Copy, Debug)]
struct State<const N: usize> {
    q: SVector<f64, N>,
    qd: SVector<f64, N>,
    th: SVector<f64, N>,
    thd: SVector<f64, N>,
}

impl<const N: usize> State<N> {
    fn axpy(&self, h: f64, d: &State<N>) -> State<N> {
        State {
            q: self.q + d.q * h,
            qd: self.qd + d.qd * h,
            th: self.th + d.th * h,
            thd: self.thd + d.thd * h,
        }
    }
}

fn derivative<const N: usize>(
    arm: &PlanarArm<N, LinearSpring>,
    act: &Actuation<N>,
    x: &State<N>,
    tau: &[f64; N],
) -> State<N> {
    let m = arm.mass_matrix(&x.q);
    let bias = arm.coriolis_vector(&x.q, &x.qd) + arm.gravity(&x.q);
    let mut rhs = -bias;
    for j in 0..N {
        rhs[j] -= arm.damping_nm_s_per_rad[j] * x.qd[j];
    }
    let mut thdd = SVector::<f64, N>::zeros();
    match act {
        Actuation::Sea {
            stiffness_nm_per_rad: k,
            motor_inertia_kg_m2: jm,
        } => {
            for j in 0..N {
                let spring = k[j] * (x.th[j] - x.q[j]);
                rhs[j] += spring;
                thdd[j] = (tau[j] - spring) / jm[j];
            }
        }
        Actuation::Pea {
            stiffness_nm_per_rad: k,
            preload_rad: qe,
        } => {
            for j in 0..N {
                rhs[j] += tau[j] - k[j] * (x.q[j] - qe[j]);
            }
        }
        Actuation::SeaQbmove {
            spring,
            preset_rad: d,
            motor_inertia_kg_m2: jm,
        } => {
            for j in 0..N {
                let tau_e = spring.torque(x.q[j] - x.th[j], d[j]);
                rhs[j] -= tau_e;
                thdd[j] = (tau[j] + tau_e) / jm[j];
            }
        }
        Actuation::PeaQbmove {
            spring,
            preset_rad: d,
            preload_rad: qe,
        } => {
            for j in 0..N {
                rhs[j] += tau[j] - spring.torque(x.q[j] - qe[j], d[j]);
            }
        }
    }
    let qdd = m.cholesky().map_or(SVector::zeros(), |c| c.solve(&rhs));
    let (th, thd) = if act.series() {
        (x.thd, thdd)
    } else {
        (x.qd, qdd)
    };
    State {
        q: x.qd,
        qd: qdd,
        th,
        thd,
    }
}

/// A qbmove preset within `[0, preset_max_rad]`.
fn check_preset(spring: &QbmoveSpring, preset_rad: f64) -> Result<(), ConfigError> {
    if !(0.0..=spring.preset_max_rad).contains(&preset_rad) {
        return Err(ConfigError::new(
            "preset_rad",
            preset_rad,
            vsa_core::error::Allowed::Range {
                min: 0.0,
                max: spring.preset_max_rad,
            },
        ));
    }
    Ok(())
}

/// Simulate `arm` (its links, damping and gravity; its springs are not used) actuated as
/// `actuation`, tracking `desired(t)` (every joint's [`Desired`] at `t`), started on the
/// trajectory, and measure the effort over the last cycle (see the [module docs](self)).
/// Errors name the field: the run's settings, a SEA stiffness or motor inertia not `> 0`, a
/// PEA stiffness `< 0`, a non-finite pre-load, or a simulation that stops being finite.
pub fn track<const N: usize>(
    arm: &PlanarArm<N, LinearSpring>,
    actuation: &Actuation<N>,
    run: &Run,
    desired: impl Fn(f64) -> [Desired; N],
) -> Result<Effort<N>, ConfigError> {
    track_observed(arm, actuation, run, desired, |_| {})
}

/// The state and the motor's effort at one step of the measured (last) cycle, as
/// [`track_observed`] hands it out: the values the step starts from, with the torque held
/// over it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackSample<const N: usize> {
    /// The step's index in the run (from 0, the steps of every cycle counted): the control
    /// tick's index, the torque being computed once per step and held over it.
    pub step: u32,
    /// The step's length `h = period / steps_per_cycle` (s): the time from one tick's start to
    /// the next's on the simulated clock.
    pub step_secs: f64,
    /// The step's start from the measured cycle's start (s).
    pub t_secs: f64,
    /// `q_d` (rad).
    pub desired_rad: [f64; N],
    /// `q` (rad).
    pub position_rad: [f64; N],
    /// `q̇` (rad/s).
    pub velocity_rad_per_sec: [f64; N],
    /// `θ` (rad); for the PEA the link's `q`.
    pub motor_position_rad: [f64; N],
    /// `θ̇` (rad/s); for the PEA the link's `q̇`.
    pub motor_velocity_rad_per_sec: [f64; N],
    /// `τ` (N m).
    pub motor_torque_nm: [f64; N],
}

/// [`track`], handing every step of the measured cycle to `observe` (for a log or a plot).
pub fn track_observed<const N: usize>(
    arm: &PlanarArm<N, LinearSpring>,
    actuation: &Actuation<N>,
    run: &Run,
    desired: impl Fn(f64) -> [Desired; N],
    mut observe: impl FnMut(&TrackSample<N>),
) -> Result<Effort<N>, ConfigError> {
    run.validate()?;
    match actuation {
        Actuation::Sea {
            stiffness_nm_per_rad: k,
            motor_inertia_kg_m2: jm,
        } => {
            for j in 0..N {
                positive("stiffness_nm_per_rad", k[j])?;
                positive("motor_inertia_kg_m2", jm[j])?;
            }
        }
        Actuation::Pea {
            stiffness_nm_per_rad: k,
            preload_rad: qe,
        } => {
            for j in 0..N {
                non_negative("stiffness_nm_per_rad", k[j])?;
                finite("preload_rad", qe[j])?;
            }
        }
        Actuation::SeaQbmove {
            spring,
            preset_rad: d,
            motor_inertia_kg_m2: jm,
        } => {
            for j in 0..N {
                check_preset(spring, d[j])?;
                positive("motor_inertia_kg_m2", jm[j])?;
            }
        }
        Actuation::PeaQbmove {
            spring,
            preset_rad: d,
            preload_rad: qe,
        } => {
            for j in 0..N {
                check_preset(spring, d[j])?;
                finite("preload_rad", qe[j])?;
            }
        }
    }
    let h = run.period_secs / f64::from(run.steps_per_cycle);
    // The motor's desired state (θ_d, θ̇_d) and the feed-forward torque at t.
    // Returns (θ_d, θ̇_d, τ_ff, q_d, q̇_d).
    let reference = |t: f64| -> Result<Reference<N>, ConfigError> {
        let d = desired(t);
        let (mut thd, mut thdd, mut ff, mut q_d, mut qdot_d) =
            ([0.0; N], [0.0; N], [0.0; N], [0.0; N], [0.0; N]);
        for j in 0..N {
            q_d[j] = d[j].q_rad;
            qdot_d[j] = d[j].qd_rad_per_sec;
            match actuation {
                Actuation::Sea {
                    stiffness_nm_per_rad: k,
                    motor_inertia_kg_m2: jm,
                } => {
                    thd[j] = d[j].f_nm / k[j] + d[j].q_rad;
                    thdd[j] = d[j].fd_nm_per_sec / k[j] + d[j].qd_rad_per_sec;
                    ff[j] = jm[j] * (d[j].fdd_nm_per_s2 / k[j] + d[j].qdd_rad_per_s2) + d[j].f_nm;
                }
                Actuation::Pea {
                    stiffness_nm_per_rad: k,
                    preload_rad: qe,
                } => {
                    thd[j] = d[j].q_rad;
                    thdd[j] = d[j].qd_rad_per_sec;
                    ff[j] = d[j].f_nm + k[j] * (d[j].q_rad - qe[j]);
                }
                Actuation::SeaQbmove {
                    spring,
                    preset_rad: p,
                    motor_inertia_kg_m2: jm,
                } => {
                    // θ from τ_e(q − θ) = −f, and its derivatives (Remark 4, eq. (52)).
                    let th = sea_nonlinear_motor(
                        spring,
                        p[j],
                        [d[j].q_rad, d[j].qd_rad_per_sec, d[j].qdd_rad_per_s2],
                        [d[j].f_nm, d[j].fd_nm_per_sec, d[j].fdd_nm_per_s2],
                    )?;
                    thd[j] = th[0];
                    thdd[j] = th[1];
                    ff[j] = jm[j] * th[2] + d[j].f_nm;
                }
                Actuation::PeaQbmove {
                    spring,
                    preset_rad: p,
                    preload_rad: qe,
                } => {
                    thd[j] = d[j].q_rad;
                    thdd[j] = d[j].qd_rad_per_sec;
                    ff[j] = d[j].f_nm + spring.torque(d[j].q_rad - qe[j], p[j]);
                }
            }
        }
        Ok((thd, thdd, ff, q_d, qdot_d))
    };
    let (th0, thd0, _, q0, qd0) = reference(0.0)?;
    let mut x = State {
        q: SVector::from(q0),
        qd: SVector::from(qd0),
        th: SVector::from(th0),
        thd: SVector::from(thd0),
    };
    let mut effort = Effort {
        j1: [0.0; N],
        j2: [0.0; N],
        rms_current_a: [0.0; N],
        max_tracking_error_rad: 0.0,
    };
    let total = run.steps_per_cycle * run.cycles;
    let measure_from = run.steps_per_cycle * (run.cycles - 1);
    for step in 0..total {
        let t = f64::from(step) * h;
        let (th_ref, thd_ref, _, q_ref, _) = reference(t)?;
        // The feed-forward held over the step is the one at its midpoint: a zero-order hold
        // sampled at the step's start lags by h/2, which the PD would then have to correct.
        let (_, _, ff, _, _) = reference(t + 0.5 * h)?;
        let mut tau = [0.0; N];
        for j in 0..N {
            tau[j] = ff[j]
                + run.gains.kp_nm_per_rad * (th_ref[j] - x.th[j])
                + run.gains.kd_nm_s_per_rad * (thd_ref[j] - x.thd[j]);
        }
        if step >= measure_from {
            observe(&TrackSample {
                step,
                step_secs: h,
                t_secs: f64::from(step - measure_from) * h,
                desired_rad: q_ref,
                position_rad: core::array::from_fn(|j| x.q[j]),
                velocity_rad_per_sec: core::array::from_fn(|j| x.qd[j]),
                motor_position_rad: core::array::from_fn(|j| {
                    if actuation.series() { x.th[j] } else { x.q[j] }
                }),
                motor_velocity_rad_per_sec: core::array::from_fn(|j| x.thd[j]),
                motor_torque_nm: tau,
            });
            for j in 0..N {
                // θ̇ of the motor: for the PEA, the link's.
                let w = x.thd[j];
                effort.j1[j] += (tau[j] * w).powi(2) * h;
                effort.j2[j] += tau[j] * tau[j] * h;
                effort.max_tracking_error_rad =
                    effort.max_tracking_error_rad.max((q_ref[j] - x.q[j]).abs());
            }
        }
        let k1 = derivative(arm, actuation, &x, &tau);
        let k2 = derivative(arm, actuation, &x.axpy(0.5 * h, &k1), &tau);
        let k3 = derivative(arm, actuation, &x.axpy(0.5 * h, &k2), &tau);
        let k4 = derivative(arm, actuation, &x.axpy(h, &k3), &tau);
        x = State {
            q: x.q + (k1.q + k2.q * 2.0 + k3.q * 2.0 + k4.q) * (h / 6.0),
            qd: x.qd + (k1.qd + k2.qd * 2.0 + k3.qd * 2.0 + k4.qd) * (h / 6.0),
            th: x.th + (k1.th + k2.th * 2.0 + k3.th * 2.0 + k4.th) * (h / 6.0),
            thd: x.thd + (k1.thd + k2.thd * 2.0 + k3.thd * 2.0 + k4.thd) * (h / 6.0),
        };
        if !(x
            .q
            .iter()
            .chain(x.qd.iter())
            .chain(x.th.iter())
            .chain(x.thd.iter()))
        .all(|v| v.is_finite())
        {
            return Err(ConfigError::new(
                "simulation",
                t,
                vsa_core::error::Allowed::Finite,
            ));
        }
    }
    for j in 0..N {
        let ki = run.torque_constant_nm_per_a;
        effort.rms_current_a[j] = (effort.j2[j] / (ki * ki) / run.period_secs).sqrt();
    }
    Ok(effort)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use vsa_core::model::arm::Link;

    /// One joint, `q = B + A sin ωt`: the desired motion and its inverse dynamics (eq. (62)).
    fn one_joint(
        m_kg: f64,
        l_m: f64,
        inertia: f64,
        c: f64,
        g: f64,
        (a, b, w): (f64, f64, f64),
    ) -> (PlanarArm<1, LinearSpring>, impl Fn(f64) -> [Desired; 1]) {
        let arm = PlanarArm::new(
            [Link {
                mass_kg: m_kg,
                com_m: l_m,
                inertia_kg_m2: inertia,
                length_m: l_m,
            }],
            [c],
            [LinearSpring::PAPER_2_4_1],
            g,
        )
        .unwrap();
        let mm = inertia + m_kg * l_m * l_m;
        let mgl = m_kg * g * l_m;
        let desired = move |t: f64| {
            let (s, co) = (w * t).sin_cos();
            let q = b + a * s;
            let (v, acc, jerk, snap) = (
                a * w * co,
                -a * w * w * s,
                -a * w.powi(3) * co,
                a * w.powi(4) * s,
            );
            [Desired {
                q_rad: q,
                qd_rad_per_sec: v,
                qdd_rad_per_s2: acc,
                f_nm: mm * acc + c * v + mgl * q.cos(),
                fd_nm_per_sec: mm * jerk + c * acc - mgl * q.sin() * v,
                fdd_nm_per_s2: mm * snap + c * jerk - mgl * (q.cos() * v * v + q.sin() * acc),
            }]
        };
        (arm, desired)
    }

    fn run(w: f64) -> Run {
        Run {
            period_secs: core::f64::consts::TAU / w,
            cycles: 3,
            steps_per_cycle: 4000,
            gains: Gains::default(),
            torque_constant_nm_per_a: TORQUE_CONSTANT_NM_PER_A,
        }
    }

    #[test]
    fn a_qbmove_in_series_or_in_parallel_measures_the_cores_nonlinear_cost() {
        use vsa_core::control::energy::optimal::{
            Cost, CycleSamples, pea_nonlinear_cost, sea_nonlinear_cost,
        };
        let (a, b, w) = (0.3, 0.0, 8.0);
        let (arm, desired) = one_joint(1.0, 0.3, 0.0, 0.0, 0.0, (a, b, w));
        let r = run(w);
        let jm = 1e-5;
        let spring = QbmoveSpring::PAPER_EQ_87;
        let n = 4000;
        let dt = r.period_secs / n as f64;
        let d: std::vec::Vec<Desired> = (0..n).map(|i| desired(i as f64 * dt)[0]).collect();
        let col = |g: fn(&Desired) -> f64| d.iter().map(g).collect::<std::vec::Vec<_>>();
        let (q, qd, qdd) = (
            col(|d| d.q_rad),
            col(|d| d.qd_rad_per_sec),
            col(|d| d.qdd_rad_per_s2),
        );
        let (f, fd, fdd) = (
            col(|d| d.f_nm),
            col(|d| d.fd_nm_per_sec),
            col(|d| d.fdd_nm_per_s2),
        );
        let cycle = CycleSamples {
            q_rad: &q,
            q_dot_rad_per_sec: &qd,
            q_ddot_rad_per_sec2: &qdd,
            f_nm: &f,
            f_dot_nm_per_sec: &fd,
            f_ddot_nm_per_sec2: &fdd,
            dt_secs: dt,
        };
        for p in [0.0, 0.3, spring.preset_max_rad] {
            let sea = Actuation::SeaQbmove {
                spring,
                preset_rad: [p],
                motor_inertia_kg_m2: [jm],
            };
            let e = track(&arm, &sea, &r, &desired).unwrap();
            for (cost, measured) in [
                (Cost::SquaredPower, e.j1[0]),
                (Cost::SquaredTorque, e.j2[0]),
            ] {
                let c = sea_nonlinear_cost(&spring, p, &cycle, jm, cost).unwrap();
                assert!(
                    (measured - c).abs() <= 1e-2 * c,
                    "SEA d = {p}: {measured} vs {c}"
                );
            }
            let pea = Actuation::PeaQbmove {
                spring,
                preset_rad: [p],
                preload_rad: [0.05],
            };
            let e = track(&arm, &pea, &r, &desired).unwrap();
            for (cost, measured) in [
                (Cost::SquaredPower, e.j1[0]),
                (Cost::SquaredTorque, e.j2[0]),
            ] {
                let c = pea_nonlinear_cost(&spring, p, 0.05, &cycle, cost).unwrap();
                assert!(
                    (measured - c).abs() <= 1e-2 * c,
                    "PEA d = {p}: {measured} vs {c}"
                );
            }
        }
        // A preset outside the device's range is refused, naming it.
        let bad = Actuation::SeaQbmove {
            spring,
            preset_rad: [0.7],
            motor_inertia_kg_m2: [jm],
        };
        assert_eq!(
            track(&arm, &bad, &r, &desired).unwrap_err().field,
            "preset_rad"
        );
    }

    #[test]
    fn measured_effort_is_the_computed_one_for_a_sea_and_a_pea() {
        let (a, b, w) = (0.6, 0.2, 4.5);
        let (arm, desired) = one_joint(0.135, 0.1, 1e-5, 0.002, 9.81, (a, b, w));
        let r = run(w);
        let jm = 1e-5;
        for k in [0.05, 0.5, 5.0] {
            let sea = Actuation::Sea {
                stiffness_nm_per_rad: [k],
                motor_inertia_kg_m2: [jm],
            };
            let e = track(&arm, &sea, &r, &desired).unwrap();
            // The computed cost: θ̇ = ḟ/K + q̇, τ = J_m(f̈/K + q̈) + f (eq. (42), (44)).
            let n = 20_000;
            let dt = r.period_secs / n as f64;
            let (mut j1, mut j2) = (0.0, 0.0);
            for i in 0..n {
                let d = desired(i as f64 * dt)[0];
                let thd = d.fd_nm_per_sec / k + d.qd_rad_per_sec;
                let tau = jm * (d.fdd_nm_per_s2 / k + d.qdd_rad_per_s2) + d.f_nm;
                j1 += (tau * thd).powi(2) * dt;
                j2 += tau * tau * dt;
            }
            assert!(
                (e.j1[0] - j1).abs() <= 0.05 * j1,
                "K = {k}: J1 {} vs {j1}",
                e.j1[0]
            );
            assert!(
                (e.j2[0] - j2).abs() <= 0.05 * j2,
                "K = {k}: J2 {} vs {j2}",
                e.j2[0]
            );
            assert!(e.max_tracking_error_rad < 0.02, "{e:?}");
            let irms = (j2 / r.period_secs).sqrt() / TORQUE_CONSTANT_NM_PER_A;
            assert!((e.rms_current_a[0] - irms).abs() <= 0.05 * irms);
        }
        for (k, qe) in [(0.0, 0.0), (0.2, 0.3)] {
            let pea = Actuation::Pea {
                stiffness_nm_per_rad: [k],
                preload_rad: [qe],
            };
            let e = track(&arm, &pea, &r, &desired).unwrap();
            let n = 20_000;
            let dt = r.period_secs / n as f64;
            let (mut j1, mut j2) = (0.0, 0.0);
            for i in 0..n {
                let d = desired(i as f64 * dt)[0];
                let tau = d.f_nm + k * (d.q_rad - qe);
                j1 += (tau * d.qd_rad_per_sec).powi(2) * dt;
                j2 += tau * tau * dt;
            }
            assert!(
                (e.j1[0] - j1).abs() <= 0.05 * j1,
                "PEA {k}: J1 {} vs {j1}",
                e.j1[0]
            );
            assert!(
                (e.j2[0] - j2).abs() <= 0.05 * j2,
                "PEA {k}: J2 {} vs {j2}",
                e.j2[0]
            );
        }
    }

    #[test]
    fn the_resonant_pea_spring_saves_torque() {
        // No gravity, no damping: K = ω²M cancels the inertial torque (§3.4.1, B = 0).
        let (a, b, w) = (0.5, 0.0, 4.5);
        let (arm, desired) = one_joint(0.135, 0.1, 1e-5, 0.0, 0.0, (a, b, w));
        let mm = 1e-5 + 0.135 * 0.01;
        let r = run(w);
        let none = track(
            &arm,
            &Actuation::Pea {
                stiffness_nm_per_rad: [0.0],
                preload_rad: [0.0],
            },
            &r,
            &desired,
        )
        .unwrap();
        let tuned = track(
            &arm,
            &Actuation::Pea {
                stiffness_nm_per_rad: [w * w * mm],
                preload_rad: [0.0],
            },
            &r,
            &desired,
        )
        .unwrap();
        assert!(tuned.j2[0] < 1e-6 * none.j2[0], "{tuned:?} vs {none:?}");
    }

    #[test]
    fn bad_settings_name_the_field() {
        let (arm, desired) = one_joint(0.1, 0.1, 1e-5, 0.0, 9.81, (0.3, 0.0, 2.0));
        let mut r = run(2.0);
        let sea = Actuation::Sea {
            stiffness_nm_per_rad: [0.0],
            motor_inertia_kg_m2: [1e-5],
        };
        assert_eq!(
            track(&arm, &sea, &r, &desired).unwrap_err().field,
            "stiffness_nm_per_rad"
        );
        r.steps_per_cycle = 4;
        let pea = Actuation::Pea {
            stiffness_nm_per_rad: [0.1],
            preload_rad: [0.0],
        };
        assert_eq!(
            track(&arm, &pea, &r, &desired).unwrap_err().field,
            "steps_per_cycle"
        );
    }
}
