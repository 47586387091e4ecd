//! `vsa play`'s report: the playback (`vsa.PlaySummary`: rows, ticks, missed ticks, overruns,
//! the largest `|q − r|`), and per joint the link angle against the commanded equilibrium and
//! the motor angles against their commands (`/play/<device>/joint_states`, `…/command`).

use vsa_log::{JointStates, PlaySummary, read_topics};

use super::{Context, Figure, Panel, Part, ReportError, Stroke, Table, fixed, secs, to_value};

/// `<device>` of a topic `/play/<device>/<leaf>` (`sim/joint_1`, `qbmove/3`).
fn device_of<'t>(topic: &'t str, leaf: &str) -> Option<&'t str> {
    topic.strip_prefix("/play/")?.strip_suffix(leaf)
}

/// The named joint's position over time.
fn positions(messages: &[vsa_log::Stamped<JointStates>], name: &str) -> Vec<(f64, f64)> {
    messages
        .iter()
        .filter_map(|m| {
            let j = m.message.joints.iter().find(|j| j.name == name)?;
            Some((secs(m.log_time_ns), j.position?))
        })
        .collect()
}

pub(super) fn part(ctx: &mut Context<'_>) -> Result<Part, ReportError> {
    let summaries: Vec<PlaySummary> =
        read_topics::<PlaySummary>(ctx.path, |t| t == "/play/summary")?
            .into_iter()
            .flat_map(|t| t.messages.into_iter().map(|m| m.message))
            .collect();
    let states = read_topics::<JointStates>(ctx.path, |t| device_of(t, "/joint_states").is_some())?;
    let commands = read_topics::<JointStates>(ctx.path, |t| device_of(t, "/command").is_some())?;

    let mut table = Table::new(
        "vsa play: the motor program's playback",
        &[
            "program",
            "mode",
            "device",
            "joints",
            "rows",
            "duration (s)",
            "rate (Hz)",
            "ticks",
            "missed",
            "overruns",
            "max |q-r| (rad)",
            "stop",
        ],
    );
    for s in &summaries {
        table.rows.push(vec![
            s.program.clone(),
            s.mode.clone(),
            s.device.clone(),
            s.joints.to_string(),
            s.rows.to_string(),
            fixed(Some(s.duration_secs), 3),
            fixed(Some(s.rate_hz), 1),
            s.ticks.to_string(),
            s.missed_ticks.to_string(),
            s.overruns.to_string(),
            fixed(s.max_deflection_rad, 4),
            s.stop.clone(),
        ]);
        if s.missed_ticks > 0 {
            ctx.warnings.push(format!(
                "{} of {} ticks missed (no reading, no command)",
                s.missed_ticks,
                s.ticks + s.missed_ticks
            ));
        }
    }

    let mut link = Panel::new(
        "Link angle q (solid) against the commanded equilibrium r = (θ₁ + θ₂)/2 (dashed)",
        "time t (s)",
        "angle (rad)",
    );
    let mut motors = Panel::new(
        "Motor angles θ₁, θ₂: measured (solid) and commanded (dashed)",
        "time t (s)",
        "motor angle (rad)",
    );
    let mut colour = 0;
    for t in &states {
        let Some(device) = device_of(&t.topic, "/joint_states") else {
            continue;
        };
        link.push(
            format!("{device}: q"),
            positions(&t.messages, "shaft"),
            colour,
            Stroke::Solid,
        );
        let command = commands
            .iter()
            .find(|c| device_of(&c.topic, "/command") == Some(device));
        if let Some(c) = command {
            let (m1, m2) = (
                positions(&c.messages, "motor_1"),
                positions(&c.messages, "motor_2"),
            );
            let r = m1
                .iter()
                .zip(&m2)
                .map(|(&(t, a), &(_, b))| (t, 0.5 * (a + b)))
                .collect();
            link.push(format!("{device}: r"), r, colour, Stroke::Dashed);
            motors.push(
                format!("{device}: θ₁ commanded"),
                m1,
                colour,
                Stroke::Dashed,
            );
            motors.push(
                format!("{device}: θ₂ commanded"),
                m2,
                colour + 1,
                Stroke::Dashed,
            );
        } else {
            ctx.missing(&format!("/play/{device}/command"));
        }
        for (name, label, c) in [("motor_1", "θ₁", colour), ("motor_2", "θ₂", colour + 1)] {
            motors.push(
                format!("{device}: {label}"),
                positions(&t.messages, name),
                c,
                Stroke::Solid,
            );
        }
        colour += 2;
    }
    if states.is_empty() {
        ctx.missing("/play/<device>/joint_states");
    }
    Ok(Part {
        tables: vec![table],
        summaries: summaries.iter().map(to_value).collect(),
        figures: vec![Figure {
            name: "play".into(),
            title: "vsa play: link and motor angles".into(),
            panels: vec![link, motors],
        }],
    })
}
