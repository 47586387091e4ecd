//! The plan of each kick model, from the core's planners (`vsa_core::control::kick`), in one
//! shape the playback and the log use: the inputs `θ(t)`, `k(t)` at any time, the predicted
//! link state where the planner has a closed form, and the switch instants with their levels.

use serde::Serialize;
use vsa_core::control::kick::KickError;
use vsa_core::control::kick::check::{self, Policy, Relaxation};
use vsa_core::control::kick::constrained::{
    self, ConstrainedSeaError, ConstrainedSeaParams, ConstrainedSeaPlan, MotorLimits,
};
use vsa_core::control::kick::hammer::{HammerPrediction, HammerSetup};
use vsa_core::control::kick::sea::{self, SeaKickParams, SeaKickPlan, SeaModel};
use vsa_core::control::kick::vsa::{self, VsaKickParams, VsaKickPlan, VsaKickStructure};
use vsa_log::KickInput;

use super::config::{KickModel, Resolved};

/// Why no plan came out.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// A kick planner's error (no switching time in (0, T), a parameter out of range, …).
    #[error("{model}: {source}")]
    Kick {
        /// The model.
        model: &'static str,
        /// The planner's error.
        source: KickError,
    },
    /// The constrained SEA's.
    #[error("sea-constrained: {0}")]
    Constrained(ConstrainedSeaError),
    /// The hammer's prediction refused its parameters.
    #[error("hammer: {0}")]
    Hammer(vsa_core::ConfigError),
}

impl PlanError {
    /// Whether the error is a parameter out of range (a usage error) rather than a problem
    /// without a solution.
    pub fn is_config(&self) -> bool {
        matches!(
            self,
            PlanError::Kick {
                source: KickError::Config(_),
                ..
            } | PlanError::Constrained(ConstrainedSeaError::Config(_))
                | PlanError::Hammer(_)
        )
    }
}

/// The planner's result, by model.
#[derive(Clone, Debug)]
pub enum Schedule {
    /// Table I (P), (S) or (A): one switch of the motor input.
    Sea(SeaKickPlan),
    /// Theorem 1 (`--one-switch`).
    Theorem1(VsaKickPlan),
    /// The best policy found with `θ` and `k` free (relaxation (b)).
    Free(Policy),
    /// §III-B: the best motion of the class.
    Constrained {
        /// The plan.
        plan: Box<ConstrainedSeaPlan>,
        /// `ω = √(k/m)` (rad/s).
        omega_rad_per_sec: f64,
    },
    /// The closed-loop hammer and its closed-form prediction.
    Hammer(HammerPrediction),
}

/// One switch of a plan's input.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PlannedSwitch {
    /// When (s).
    pub at_secs: f64,
    /// Which input.
    #[serde(serialize_with = "input_name")]
    pub input: KickInput,
    /// The level before (the input's unit: rad, rad/s, rad/s² or N m/rad).
    pub from: f64,
    /// The level after.
    pub to: f64,
}

fn input_name<S: serde::Serializer>(i: &KickInput, s: S) -> Result<S::Ok, S::Error> {
    i.serialize(s)
}

/// The plan's inputs and predicted link state at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanPoint {
    /// `θ` (rad).
    pub motor_rad: f64,
    /// `θ̇` (rad/s), where the model has it.
    pub motor_rad_per_sec: Option<f64>,
    /// `θ̈` (rad/s²), where the model has it.
    pub motor_rad_per_sec2: Option<f64>,
    /// `k` (N m/rad).
    pub stiffness_nm_per_rad: f64,
    /// The predicted `(q, q̇)` (rad, rad/s), where the planner has a closed form.
    pub link: Option<(f64, f64)>,
}

/// A plan in the playback's shape.
#[derive(Clone, Debug)]
pub struct KickPlan {
    /// The model.
    pub model: KickModel,
    /// What the planner returned.
    pub schedule: Schedule,
    /// The switching structure, in words.
    pub structure: String,
    /// `T` (s); the hammer: its predicted hit time.
    pub terminal_time_secs: f64,
    /// `q̇(T)` of the plan (rad/s).
    pub final_speed_rad_per_sec: f64,
    /// `q(T)` of the plan (rad): 0 up to the planner's tolerance.
    pub final_position_rad: f64,
    /// Theorem 1's speed at the same `T` (rad/s), for `vsa` (to compare the free policy with).
    pub theorem_1_speed_rad_per_sec: Option<f64>,
    /// The switches, in time order.
    pub switches: Vec<PlannedSwitch>,
    /// `θ_max` (rad).
    pub theta_max_rad: f64,
    /// `k_min`, `k_max` (N m/rad).
    pub stiffness_range_nm_per_rad: (f64, f64),
    /// The SEA models' constant stiffness (N m/rad).
    pub sea_stiffness_nm_per_rad: f64,
}

fn secs(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|t| format!("{t:.4}")).collect();
    format!("[{}]", parts.join(", "))
}

fn level(x: f64, r: &Resolved) -> &'static str {
    if x == r.config.k_max_nm_per_rad {
        "k_max"
    } else {
        "k_min"
    }
}

impl KickPlan {
    /// Plan `r.config.model` (the core's planners; `vsa` without `--one-switch` runs the
    /// multi-start search of [`check::search`], about a second).
    pub fn new(r: &Resolved) -> Result<Self, PlanError> {
        let c = &r.config;
        let model = c.model;
        let kick = |source: KickError| PlanError::Kick {
            model: model.name(),
            source,
        };
        let k_sea = r.sea_stiffness_nm_per_rad;
        let t = c.terminal_time_secs;
        let vsa_params = VsaKickParams {
            inertia_kg_m2: c.inertia_kg_m2,
            theta_max_rad: c.theta_max_rad,
            k_min_nm_per_rad: c.k_min_nm_per_rad,
            k_max_nm_per_rad: c.k_max_nm_per_rad,
            terminal_time_secs: t,
        };
        let mut plan = KickPlan {
            model,
            schedule: Schedule::Hammer(HammerPrediction {
                soften_at_secs: 0.0,
                throw_at_secs: 0.0,
                backswing_rad: 0.0,
                hit_at_secs: 0.0,
                hit_speed_rad_per_sec: 0.0,
            }),
            structure: String::new(),
            terminal_time_secs: t,
            final_speed_rad_per_sec: 0.0,
            final_position_rad: 0.0,
            theorem_1_speed_rad_per_sec: None,
            switches: Vec::new(),
            theta_max_rad: c.theta_max_rad,
            stiffness_range_nm_per_rad: (c.k_min_nm_per_rad, c.k_max_nm_per_rad),
            sea_stiffness_nm_per_rad: k_sea,
        };
        match model {
            KickModel::SeaPosition | KickModel::SeaSpeed | KickModel::SeaAccel => {
                let (m, u_max, input) = match model {
                    KickModel::SeaPosition => (
                        SeaModel::Position,
                        c.theta_max_rad,
                        KickInput::MotorPosition,
                    ),
                    KickModel::SeaSpeed => (
                        SeaModel::Speed,
                        c.motor_speed_max_rad_per_sec,
                        KickInput::MotorSpeed,
                    ),
                    _ => (
                        SeaModel::Acceleration,
                        c.motor_accel_max_rad_per_sec2,
                        KickInput::MotorAcceleration,
                    ),
                };
                let p = sea::plan(&SeaKickParams {
                    model: m,
                    stiffness_nm_per_rad: k_sea,
                    inertia_kg_m2: c.inertia_kg_m2,
                    final_time_secs: t,
                    u_max,
                })
                .map_err(kick)?;
                let (q, _) = p.link_state(t);
                plan.final_speed_rad_per_sec = p.final_speed_rad_per_sec;
                plan.final_position_rad = q;
                plan.switches.push(PlannedSwitch {
                    at_secs: p.t1_secs,
                    input,
                    from: p.u_before,
                    to: p.u_after,
                });
                plan.structure = format!(
                    "Table I ({}): u = −{u_max:.4} {unit} until t₁ = {:.4} s, then +{u_max:.4} \
                     {unit} (ω = {:.4} rad/s, k = {k_sea} N m/rad)",
                    match m {
                        SeaModel::Position => "P",
                        SeaModel::Speed => "S",
                        SeaModel::Acceleration => "A",
                    },
                    p.t1_secs,
                    p.omega_rad_per_sec,
                    unit = m.u_max_unit(),
                );
                plan.schedule = Schedule::Sea(p);
            }
            KickModel::SeaConstrained => {
                let limits = MotorLimits {
                    theta_max_rad: c.theta_max_rad,
                    theta_dot_max_rad_per_sec: c.motor_speed_max_rad_per_sec,
                    theta_ddot_max_rad_per_sec2: c.motor_accel_max_rad_per_sec2,
                };
                let w = (k_sea / c.inertia_kg_m2).sqrt();
                let p = constrained::plan_with_reversals(
                    &ConstrainedSeaParams::new(w, t, &limits),
                    c.reversals,
                )
                .map_err(PlanError::Constrained)?;
                plan.final_speed_rad_per_sec = p.final_speed_rad_per_sec;
                plan.final_position_rad = p.final_position_rad;
                let ev = p.events();
                for pair in ev.windows(2) {
                    let (a, b) = (pair[0], pair[1]);
                    if a.acceleration_rad_per_sec2 != b.acceleration_rad_per_sec2 {
                        plan.switches.push(PlannedSwitch {
                            at_secs: b.start_secs,
                            input: KickInput::MotorAcceleration,
                            from: a.acceleration_rad_per_sec2,
                            to: b.acceleration_rad_per_sec2,
                        });
                    }
                }
                let turns: Vec<String> = p.turn_positions_rad[..p.reversals]
                    .iter()
                    .map(|x| format!("{x:.4}"))
                    .collect();
                plan.structure = format!(
                    "§III-B, {} reversal(s) of the motor (bang, saturate, bang): turn at [{}] rad, \
                     dwell {:.4} s, throw to +θ_max; θ̈ switches at {} s (ω = {w:.4} rad/s)",
                    p.reversals,
                    turns.join(", "),
                    p.dwell_secs,
                    secs(&plan.switches.iter().map(|s| s.at_secs).collect::<Vec<_>>()),
                );
                plan.schedule = Schedule::Constrained {
                    plan: Box::new(p),
                    omega_rad_per_sec: w,
                };
            }
            KickModel::Vsa if c.one_switch => {
                let p = vsa::plan(&vsa_params).map_err(kick)?;
                plan.final_speed_rad_per_sec = p.final_speed_rad_per_sec;
                plan.final_position_rad = p.state_at(t).position_rad;
                plan.theorem_1_speed_rad_per_sec = Some(p.final_speed_rad_per_sec);
                match p.structure {
                    VsaKickStructure::SeaStiff => {
                        plan.structure = format!(
                            "Theorem 1, T ≤ T_t = {:.4} s: {{S₁}}, the stiff SEA (k = k_max), θ \
                             switches −θ_max → +θ_max at {:.4} s",
                            p.transition_time_secs, p.theta_switch_secs
                        );
                    }
                    VsaKickStructure::S2S12 => {
                        plan.switches.push(PlannedSwitch {
                            at_secs: p.soften_secs,
                            input: KickInput::Stiffness,
                            from: p.k_max_nm_per_rad,
                            to: p.k_min_nm_per_rad,
                        });
                        plan.switches.push(PlannedSwitch {
                            at_secs: p.stiffen_secs,
                            input: KickInput::Stiffness,
                            from: p.k_min_nm_per_rad,
                            to: p.k_max_nm_per_rad,
                        });
                        plan.structure = format!(
                            "Theorem 1, T > T_t = {:.4} s: {{S₂; S₁,₂}}: k_max → k_min at S₂ = \
                             {:.4} s (eq. (11)), θ −θ_max → +θ_max and k_min → k_max at S₁,₂ = \
                             {:.4} s (corrected eq. (12))",
                            p.transition_time_secs, p.soften_secs, p.stiffen_secs
                        );
                    }
                }
                plan.switches.push(PlannedSwitch {
                    at_secs: p.theta_switch_secs,
                    input: KickInput::MotorPosition,
                    from: -p.theta_max_rad,
                    to: p.theta_max_rad,
                });
                plan.schedule = Schedule::Theorem1(p);
            }
            KickModel::Vsa => {
                let theorem = vsa::plan(&vsa_params).map_err(kick)?;
                let p = check::search(&vsa_params, Relaxation::Free).map_err(kick)?;
                plan.final_speed_rad_per_sec = p.final_speed_rad_per_sec;
                plan.final_position_rad = p.final_position_rad;
                plan.theorem_1_speed_rad_per_sec = Some(theorem.final_speed_rad_per_sec);
                let mut theta = p.theta_start_rad;
                for &at in p.theta_switches() {
                    plan.switches.push(PlannedSwitch {
                        at_secs: at,
                        input: KickInput::MotorPosition,
                        from: theta,
                        to: -theta,
                    });
                    theta = -theta;
                }
                for &at in p.k_switches() {
                    let from = p.stiffness_at(at - f64::EPSILON.max(at * 1e-12));
                    plan.switches.push(PlannedSwitch {
                        at_secs: at,
                        input: KickInput::Stiffness,
                        from,
                        to: p.stiffness_at(at),
                    });
                }
                let is_theorem = (p.final_speed_rad_per_sec - theorem.final_speed_rad_per_sec)
                    .abs()
                    <= 1e-6 * theorem.final_speed_rad_per_sec.abs().max(1.0);
                plan.structure = format!(
                    "best found with θ(t) and k(t) free (relaxation (b)): θ starts at {:+.4} rad, \
                     switches at {} s; k starts at {}, switches at {} s; {}",
                    p.theta_start_rad,
                    secs(p.theta_switches()),
                    level(p.k_start_nm_per_rad, r),
                    secs(p.k_switches()),
                    if is_theorem {
                        format!(
                            "Theorem 1's structure is optimal here ({:.4} rad/s)",
                            theorem.final_speed_rad_per_sec
                        )
                    } else {
                        format!(
                            "faster than Theorem 1's {:.4} rad/s (--one-switch)",
                            theorem.final_speed_rad_per_sec
                        )
                    }
                );
                plan.schedule = Schedule::Free(p);
            }
            KickModel::Hammer => {
                let pred = HammerSetup {
                    inertia_kg_m2: c.inertia_kg_m2,
                    amplitude_rad: c.theta_max_rad,
                    k_min_nm_per_rad: c.k_min_nm_per_rad,
                    k_max_nm_per_rad: c.k_max_nm_per_rad,
                }
                .predict()
                .map_err(PlanError::Hammer)?;
                plan.terminal_time_secs = pred.hit_at_secs;
                plan.final_speed_rad_per_sec = pred.hit_speed_rad_per_sec;
                plan.switches = vec![
                    PlannedSwitch {
                        at_secs: pred.soften_at_secs,
                        input: KickInput::Stiffness,
                        from: c.k_max_nm_per_rad,
                        to: c.k_min_nm_per_rad,
                    },
                    PlannedSwitch {
                        at_secs: pred.throw_at_secs,
                        input: KickInput::MotorPosition,
                        from: -c.theta_max_rad,
                        to: c.theta_max_rad,
                    },
                    PlannedSwitch {
                        at_secs: pred.throw_at_secs,
                        input: KickInput::Stiffness,
                        from: c.k_min_nm_per_rad,
                        to: c.k_max_nm_per_rad,
                    },
                ];
                plan.structure = format!(
                    "free-time hammer, k = k_max if q̇·q̈ > 0 else k_min, θ = −θ_max until the \
                     backswing stops, then +θ_max (closed loop; predicted: soften at {:.4} s, \
                     throw at {:.4} s, hit at {:.4} s)",
                    pred.soften_at_secs, pred.throw_at_secs, pred.hit_at_secs
                );
                plan.schedule = Schedule::Hammer(pred);
            }
        }
        plan.switches
            .sort_by(|a, b| a.at_secs.total_cmp(&b.at_secs));
        Ok(plan)
    }

    /// The plan at `t_secs` (`None` for the closed-loop hammer, which has no schedule).
    pub fn at(&self, t_secs: f64) -> Option<PlanPoint> {
        Some(match &self.schedule {
            Schedule::Sea(p) => {
                let n = p.model.order();
                let u = p.sample(t_secs);
                let motor_rad_per_sec = match n {
                    0 => None,
                    1 => Some(u),
                    _ => {
                        let d = (t_secs - p.t1_secs).max(0.0);
                        Some(p.u_after * (2.0 * d - t_secs))
                    }
                };
                PlanPoint {
                    motor_rad: p.motor_rad(t_secs),
                    motor_rad_per_sec,
                    motor_rad_per_sec2: (n == 2).then_some(u),
                    stiffness_nm_per_rad: self.sea_stiffness_nm_per_rad,
                    link: Some(p.link_state(t_secs)),
                }
            }
            Schedule::Theorem1(p) => {
                let s = p.state_at(t_secs);
                PlanPoint {
                    motor_rad: p.theta_at(t_secs),
                    motor_rad_per_sec: None,
                    motor_rad_per_sec2: None,
                    stiffness_nm_per_rad: p.stiffness_at(t_secs),
                    link: Some((s.position_rad, s.velocity_rad_per_sec)),
                }
            }
            Schedule::Free(p) => {
                let s = p.state_at(t_secs);
                PlanPoint {
                    motor_rad: p.theta_at(t_secs),
                    motor_rad_per_sec: None,
                    motor_rad_per_sec2: None,
                    stiffness_nm_per_rad: p.stiffness_at(t_secs),
                    link: Some((s.position_rad, s.velocity_rad_per_sec)),
                }
            }
            Schedule::Constrained {
                plan,
                omega_rad_per_sec,
            } => {
                let m = plan.motor_at(t_secs);
                PlanPoint {
                    motor_rad: m.theta_rad,
                    motor_rad_per_sec: Some(m.theta_dot_rad_per_sec),
                    motor_rad_per_sec2: Some(m.theta_ddot_rad_per_sec2),
                    stiffness_nm_per_rad: self.sea_stiffness_nm_per_rad,
                    link: Some(plan.link_state_at(*omega_rad_per_sec, t_secs)),
                }
            }
            Schedule::Hammer(_) => return None,
        })
    }

    /// Every switch instant (s), increasing; instants less than 1 µs apart (a `θ` and a `k`
    /// switch of a searched policy meant to coincide) are listed once.
    pub fn switch_times_secs(&self) -> Vec<f64> {
        let mut v: Vec<f64> = self.switches.iter().map(|s| s.at_secs).collect();
        v.dedup_by(|b, a| (*b - *a).abs() < 1e-6);
        v
    }

    /// The switch instants of the motor input (s).
    pub fn motor_switch_times_secs(&self) -> Vec<f64> {
        self.switches
            .iter()
            .filter(|s| s.input != KickInput::Stiffness)
            .map(|s| s.at_secs)
            .collect()
    }

    /// The switch instants of the stiffness (s).
    pub fn stiffness_switch_times_secs(&self) -> Vec<f64> {
        self.switches
            .iter()
            .filter(|s| s.input == KickInput::Stiffness)
            .map(|s| s.at_secs)
            .collect()
    }
}
