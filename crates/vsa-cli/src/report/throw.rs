//! `vsa throw`'s report: the release distance per arm (`vsa.ThrowSummary`), the planned
//! stiffness profile (the presets `d₁`, `d₂`; `vsa.ThrowPlanSample`) and the link speeds
//! (executed on the simulator for the VSA and the SEA, planned for the kinematic rigid arm).

use vsa_log::{JointStates, ThrowPlanSample, ThrowSummary, read_topics};

use super::{Context, Figure, Panel, Part, ReportError, Stroke, Table, fixed, secs};

const VARIANTS: [&str; 3] = ["vsa", "sea", "rigid"];

fn stroke(joint: &str) -> Stroke {
    if joint.ends_with('1') {
        Stroke::Solid
    } else {
        Stroke::Dashed
    }
}

pub(super) fn part(ctx: &mut Context<'_>) -> Result<Part, ReportError> {
    let summaries: Vec<ThrowSummary> =
        read_topics::<ThrowSummary>(ctx.path, |t| t == "/throw/summary")?
            .into_iter()
            .flat_map(|t| t.messages.into_iter().map(|m| m.message))
            .collect();
    let plans = read_topics::<ThrowPlanSample>(ctx.path, |t| {
        t.starts_with("/throw/") && t.ends_with("/plan")
    })?;
    let joints = read_topics::<JointStates>(ctx.path, |t| {
        t.starts_with("/throw/") && t.ends_with("/joint_states")
    })?;
    let mut table = Table::new(
        "vsa throw: release distance per arm (Braun et al. §VII)",
        &[
            "arm",
            "execution",
            "planned (m)",
            "executed (m)",
            "rms link error (rad)",
            "max motor speed (rad/s)",
            "max ω·h",
            "preset (rad)",
            "iterations",
            "stop",
        ],
    );
    for s in &summaries {
        table.rows.push(vec![
            s.variant.to_string(),
            s.execution.to_string(),
            fixed(Some(s.planned_distance_m), 4),
            fixed(s.executed_distance_m, 4),
            fixed(s.rms_link_error_rad, 4),
            fixed(s.max_motor_speed_rad_per_sec, 3),
            fixed(Some(s.max_omega_h), 3),
            fixed(s.preset_rad.or(s.max_preset_rad), 4),
            s.iterations.to_string(),
            s.stop.clone(),
        ]);
        if !s.within_stability_bound {
            ctx.warnings.push(format!(
                "{}: max ω·h = {:.3} > 2.8: the planned distance is an artifact of the model blowing up",
                s.variant, s.max_omega_h
            ));
        }
        if s.execution == "simulator" && s.executed_distance_m.is_none() {
            ctx.warnings
                .push(format!("{}: the execution did not reach T", s.variant));
        }
    }
    let mut presets = Panel::new(
        "Stiffness profile: the planned preset d(t); joint 1 solid, joint 2 dashed",
        "time t (s)",
        "preset d (rad)",
    );
    let mut speeds = Panel::new(
        "Link speeds dq/dt: executed (VSA, SEA), planned (rigid); joint 1 solid, joint 2 dashed",
        "time t (s)",
        "link speed dq/dt (rad/s)",
    );
    for (c, v) in VARIANTS.iter().enumerate() {
        let Some(plan) = plans.iter().find(|p| p.topic == format!("/throw/{v}/plan")) else {
            continue;
        };
        let label = |j: &str| match summaries
            .iter()
            .find(|s| s.variant == *v)
            .and_then(|s| s.preset_rad)
        {
            Some(d) => format!("{} (d = {d:.3} rad), {j}", v.to_uppercase()),
            None => format!("{}, {j}", v.to_uppercase()),
        };
        for j in ["joint_1", "joint_2"] {
            let mine = || plan.messages.iter().filter(|m| m.message.joint == j);
            let d: Vec<(f64, f64)> = mine()
                .filter_map(|m| Some((secs(m.log_time_ns), m.message.preset_rad?)))
                .collect();
            if !d.is_empty() {
                presets.push(label(j), d, c, stroke(j));
            }
            let executed = joints
                .iter()
                .find(|t| t.topic == format!("/throw/{v}/sim/{j}/joint_states"));
            let q_dot: Vec<(f64, f64)> = match executed {
                Some(t) => t
                    .messages
                    .iter()
                    .filter_map(|m| {
                        Some((secs(m.log_time_ns), m.message.joints.first()?.velocity?))
                    })
                    .collect(),
                None => mine()
                    .map(|m| (secs(m.log_time_ns), m.message.velocity_rad_per_sec))
                    .collect(),
            };
            let how = if executed.is_some() {
                "executed"
            } else {
                "planned"
            };
            speeds.push(format!("{} ({how})", label(j)), q_dot, c, stroke(j));
        }
    }
    if plans.is_empty() {
        ctx.missing("/throw/<variant>/plan");
    }
    Ok(Part {
        tables: vec![table],
        summaries: summaries.iter().map(super::to_value).collect(),
        figures: vec![Figure {
            name: "throw".into(),
            title: "vsa throw: stiffness profile and link speeds".into(),
            panels: vec![presets, speeds],
        }],
    })
}
