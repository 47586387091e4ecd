//! `vsa kick`'s report: the plan and what its playback reached (`vsa.KickSummary`), the link
//! speed over time (executed and planned) with the switching times, and the inputs (the
//! stiffness and the motor position) with theirs.

use vsa_log::{
    JointStates, KickInput, KickPlanSample, KickSummary, KickSwitch, Stiffness, TopicMessages,
    read_topics,
};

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

    let switch_times = switch_instants(summary.as_ref(), switches.as_ref());
    let planned = plan.is_some_and(|p| !p.messages.is_empty());
    let and_planned = |what: &str| {
        if planned {
            format!("{what}: planned and actual")
        } else {
            format!("{what}: actual (the law has no plan)")
        }
    };

    let mut speed = Panel::new(
        format!(
            "Link speed, model {model}: {}, with the switching times",
            if planned {
                "executed and planned"
            } else {
                "executed"
            }
        ),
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
    if let Some(p) = plan.filter(|_| planned) {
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
                "planned dq/dt(T) = {:.4} rad/s",
                s.planned_final_speed_rad_per_sec
            ),
            colour: 3,
        });
    }
    let mut inputs_k = Panel::new(
        and_planned("Stiffness k"),
        "time t (s)",
        "stiffness k (N m/rad)",
    );
    let mut inputs_m = Panel::new(
        and_planned("Motor position θ (the equilibrium)"),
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
    if let Some(p) = plan.filter(|_| planned) {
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
    for (t, what) in &switch_times {
        let (label, colour) = switch_label(what);
        for p in [&mut speed, &mut inputs_k, &mut inputs_m] {
            p.markers.push(Marker::VLine {
                x: *t,
                label: label.clone(),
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

/// The input's symbol in a switch marker's label.
fn symbol(input: KickInput) -> &'static str {
    match input {
        KickInput::MotorPosition => "θ",
        KickInput::MotorSpeed => "dθ/dt",
        KickInput::MotorAcceleration => "d²θ/dt²",
        KickInput::Stiffness => "k",
    }
}

/// A switch marker's label and colour, by what switches at that instant: the stiffness (red),
/// the motor input (brown) or both (pink).
fn switch_label(what: &[KickInput]) -> (String, usize) {
    let k = what.contains(&KickInput::Stiffness);
    let motor: Vec<&str> = what
        .iter()
        .filter(|i| **i != KickInput::Stiffness)
        .map(|i| symbol(*i))
        .collect();
    let motor = motor.join(", ");
    match (motor.is_empty(), k) {
        (true, _) => ("stiffness k switch".to_owned(), 3),
        (false, false) => (format!("motor {motor} switch"), 5),
        (false, true) => (format!("motor {motor} and stiffness k switch"), 6),
    }
}

/// The switch instants and what switches at each, in time order: the switches applied in the
/// playback as logged (`/kick/switches`: a plan's at its planned instant, a closed-loop law's
/// at the tick that applied it, after the hit too), else the summary's planned instants.
/// Switches less than 1 µs apart (or on the same tick) are one instant.
fn switch_instants(
    summary: Option<&KickSummary>,
    switches: Option<&TopicMessages<KickSwitch>>,
) -> Vec<(f64, Vec<KickInput>)> {
    let mut all: Vec<(f64, KickInput)> = match (switches, summary) {
        (Some(sw), _) if !sw.messages.is_empty() => sw
            .messages
            .iter()
            .map(|m| {
                (
                    m.message.planned_at_secs.unwrap_or(secs(m.log_time_ns)),
                    m.message.input,
                )
            })
            .collect(),
        (_, Some(s)) => s
            .stiffness_switch_times_secs
            .iter()
            .map(|&t| (t, KickInput::Stiffness))
            .chain(
                s.motor_switch_times_secs
                    .iter()
                    .map(|&t| (t, KickInput::MotorPosition)),
            )
            .collect(),
        _ => Vec::new(),
    };
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f64, Vec<KickInput>)> = Vec::new();
    for (t, input) in all {
        match out.last_mut() {
            Some((t0, what)) if (t - *t0).abs() < 1e-6 => {
                if !what.contains(&input) {
                    what.push(input);
                }
            }
            _ => out.push((t, vec![input])),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn switch_markers_are_labelled_by_what_switches() {
        assert_eq!(
            switch_label(&[KickInput::Stiffness]).0,
            "stiffness k switch"
        );
        assert_eq!(
            switch_label(&[KickInput::MotorPosition]).0,
            "motor θ switch"
        );
        assert_eq!(
            switch_label(&[KickInput::MotorPosition, KickInput::Stiffness]).0,
            "motor θ and stiffness k switch"
        );
        let summary = KickSummary {
            switch_times_secs: vec![0.5, 1.0],
            motor_switch_times_secs: vec![1.0],
            stiffness_switch_times_secs: vec![0.5, 1.0],
            ..KickSummary::default()
        };
        assert_eq!(
            switch_instants(Some(&summary), None),
            vec![
                (0.5, vec![KickInput::Stiffness]),
                (1.0, vec![KickInput::Stiffness, KickInput::MotorPosition]),
            ]
        );
    }
}
