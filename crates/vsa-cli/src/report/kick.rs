//! `vsa kick`'s report: the plan and what its playback reached (`vsa.KickSummary`), the link
//! speed over time (executed and planned) with the switching times, and the inputs (the
//! stiffness and the motor position) with theirs.

use vsa_log::{JointStates, KickPlanSample, KickSummary, KickSwitch, Stiffness, read_topics};

use super::{Context, Figure, Marker, Panel, Part, ReportError, Stroke, Table, fixed, secs};

pub(super) fn part(ctx: &mut Context<'_>) -> Result<Part, ReportError> {
    let model = ctx.config.get("model").unwrap_or("?").to_owned();
    let summary = super::topic_or_warn::<KickSummary>(ctx, "/kick/summary")?
        .and_then(|t| t.messages.into_iter().next().map(|m| m.message));
    let plan = read_topics::<KickPlanSample>(ctx.path, |t| t == "/kick/plan")?;
    let plan = plan.first();
    let joints = read_topics::<JointStates>(ctx.path, |t| {
        t.starts_with("/kick/") && t.ends_with("/joint_states")
    })?;
    let stiffness = read_topics::<Stiffness>(ctx.path, |t| {
        t.starts_with("/kick/") && t.ends_with("/stiffness")
    })?;
    let switches = super::topic_or_warn::<KickSwitch>(ctx, "/kick/switches")?;

    let mut tables = Vec::new();
    if let Some(s) = &summary {
        let times = |v: &[f64]| {
            if v.is_empty() {
                "-".to_owned()
            } else {
                v.iter()
                    .map(|t| format!("{t:.4}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        };
        tables.push(Table::pairs(
            format!("vsa kick: model {} (the VSA Kick paper)", s.model),
            vec![
                ("structure", s.structure.clone()),
                ("terminal time T (s)", format!("{}", s.terminal_time_secs)),
                (
                    "planned final speed (rad/s)",
                    fixed(Some(s.planned_final_speed_rad_per_sec), 4),
                ),
                (
                    "simulated final speed (rad/s)",
                    fixed(s.simulated_final_speed_rad_per_sec, 4),
                ),
                (
                    "simulated final position (rad)",
                    fixed(s.simulated_final_position_rad, 5),
                ),
                ("simulated hit at (s)", fixed(s.simulated_hit_at_secs, 4)),
                ("switch times (s)", times(&s.switch_times_secs)),
                ("motor switch times (s)", times(&s.motor_switch_times_secs)),
                (
                    "stiffness switch times (s)",
                    times(&s.stiffness_switch_times_secs),
                ),
                ("playback", s.playback.clone()),
                ("rate (Hz)", format!("{}", s.rate_hz)),
                ("ticks", s.ticks.to_string()),
                ("stop", s.stop.clone()),
            ],
        ));
        if !s.completed {
            ctx.warnings
                .push(format!("the run did not complete ({})", s.stop));
        }
    }

    // Switch instants: the summary's, else the logged switches' ticks.
    let switch_times: Vec<(f64, bool)> = match (&summary, &switches) {
        (Some(s), _) => s
            .switch_times_secs
            .iter()
            .map(|&t| (t, s.stiffness_switch_times_secs.contains(&t)))
            .collect(),
        (None, Some(sw)) => sw
            .messages
            .iter()
            .map(|m| {
                (
                    m.message.planned_at_secs.unwrap_or(secs(m.log_time_ns)),
                    m.message.input == vsa_log::KickInput::Stiffness,
                )
            })
            .collect(),
        (None, None) => Vec::new(),
    };

    let mut speed = Panel::new(
        format!("Link speed, model {model}: executed and planned, with the switching times"),
        "time t (s)",
        "link speed dq/dt (rad/s)",
    );
    if let Some(j) = joints.first() {
        speed.line(
            "executed (simulator)",
            j.messages
                .iter()
                .filter_map(|m| {
                    let shaft = m.message.joints.first()?;
                    Some((secs(m.log_time_ns), shaft.velocity?))
                })
                .collect(),
            0,
        );
    } else {
        ctx.missing("/kick/sim/joint_1/joint_states");
    }
    if let Some(p) = plan {
        speed.push(
            "planned",
            p.messages
                .iter()
                .filter_map(|m| Some((secs(m.log_time_ns), m.message.velocity_rad_per_sec?)))
                .collect(),
            1,
            Stroke::Dashed,
        );
    }
    if let Some(s) = &summary {
        speed.markers.push(Marker::Point {
            x: s.terminal_time_secs,
            y: s.planned_final_speed_rad_per_sec,
            label: format!(
                "planned q̇(T) = {:.4} rad/s",
                s.planned_final_speed_rad_per_sec
            ),
            colour: 3,
        });
    }
    let mut inputs_k = Panel::new(
        "Stiffness k: planned and actual",
        "time t (s)",
        "stiffness k (N m/rad)",
    );
    let mut inputs_m = Panel::new(
        "Motor position θ: planned and actual equilibrium",
        "time t (s)",
        "motor position θ (rad)",
    );
    if let Some(s) = stiffness.first() {
        inputs_k.line(
            "actual k",
            s.messages
                .iter()
                .map(|m| (secs(m.log_time_ns), m.message.actual_stiffness_nm_per_rad))
                .collect(),
            2,
        );
        inputs_m.line(
            "actual θ",
            s.messages
                .iter()
                .map(|m| (secs(m.log_time_ns), m.message.equilibrium_rad))
                .collect(),
            2,
        );
    }
    if let Some(p) = plan {
        inputs_k.push(
            "planned k",
            p.messages
                .iter()
                .map(|m| (secs(m.log_time_ns), m.message.stiffness_nm_per_rad))
                .collect(),
            4,
            Stroke::Dashed,
        );
        inputs_m.push(
            "planned θ",
            p.messages
                .iter()
                .map(|m| (secs(m.log_time_ns), m.message.motor_rad))
                .collect(),
            4,
            Stroke::Dashed,
        );
    }
    for &(t, is_k) in &switch_times {
        let (label, colour) = if is_k {
            ("stiffness switch", 3)
        } else {
            ("motor switch", 5)
        };
        for p in [&mut speed, &mut inputs_k, &mut inputs_m] {
            p.markers.push(Marker::VLine {
                x: t,
                label: label.into(),
                colour,
                dashed: true,
            });
        }
    }
    Ok(Part {
        tables,
        summaries: summary.iter().map(super::to_value).collect(),
        figures: vec![Figure {
            name: "kick".into(),
            title: format!("vsa kick: model {model}, link speed and switching times"),
            panels: vec![speed, inputs_k, inputs_m],
        }],
    })
}
