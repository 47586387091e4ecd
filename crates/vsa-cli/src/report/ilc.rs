//! `vsa ilc`'s report: the error per iteration (`vsa.IlcIteration`, D3.2.2 Fig. 34a) and the
//! first and last trials' tracking per joint (`vsa.IlcSample`); for Experiment 3, the trials
//! with the bar.

use vsa_log::{IlcIteration, IlcSample, TopicMessages, read_topics};

use super::{Context, Figure, Panel, Part, ReportError, Stroke, Table, fixed, sci, secs};

/// The scope of an iterations topic: `` for `/ilc/iterations`, `d_0.44` for
/// `/ilc/d_0.44/iterations`.
fn scope(topic: &str) -> &str {
    topic
        .strip_prefix("/ilc/")
        .and_then(|t| t.strip_suffix("iterations"))
        .map_or("", |s| s.trim_end_matches('/'))
}

fn tracking(t: &TopicMessages<IlcSample>, f: impl Fn(&IlcSample) -> f64) -> Vec<(f64, f64)> {
    t.messages
        .iter()
        .map(|m| (secs(m.log_time_ns), f(&m.message)))
        .collect()
}

pub(super) fn part(ctx: &mut Context<'_>) -> Result<Part, ReportError> {
    let iterations = read_topics::<IlcIteration>(ctx.path, |t| {
        t.starts_with("/ilc/") && t.ends_with("/iterations")
    })?;
    let samples = read_topics::<IlcSample>(ctx.path, |t| {
        t.starts_with("/ilc/") && t.contains("/joint_")
    })?;
    let mut table = Table::new(
        "vsa ilc: the learning (D3.2.2 §4, Fig. 34)",
        &[
            "scope",
            "iterations",
            "first error (rad)",
            "last error (rad)",
            "error reduction",
            "last ff ratio",
            "stop",
        ],
    );
    let mut error = Panel::new(
        "Tracking error per iteration (time-normalized L1, Fig. 34a)",
        "iteration",
        "error (rad)",
    );
    error.log_y = true;
    error.x_integers = true;
    let mut summaries = Vec::new();
    for (i, t) in iterations.iter().enumerate() {
        let name = match scope(&t.topic) {
            "" => "learning".to_owned(),
            s => s.to_owned(),
        };
        let msgs: Vec<&IlcIteration> = t.messages.iter().map(|m| &m.message).collect();
        let first = msgs.iter().find_map(|m| m.error_rad);
        let last = msgs.iter().rev().find_map(|m| m.error_rad);
        let last_msg = msgs.last();
        table.rows.push(vec![
            name.clone(),
            msgs.len().to_string(),
            sci(first),
            sci(last),
            last_msg
                .and_then(|m| m.error_reduction)
                .map_or_else(|| "-".into(), |r| format!("{:.1} %", 100.0 * r)),
            fixed(last_msg.and_then(|m| m.feedforward_ratio), 3),
            last_msg.map_or_else(|| "-".into(), |m| m.stop.clone()),
        ]);
        for m in &msgs {
            if !m.completed {
                ctx.warnings.push(format!(
                    "{name}: iteration {} did not complete ({})",
                    m.iteration, m.stop
                ));
            }
        }
        if let Some(m) = last_msg {
            summaries.push(super::to_value(*m));
        }
        error.push(
            name,
            msgs.iter()
                .filter_map(|m| Some((f64::from(m.iteration), m.error_rad?)))
                .filter(|(_, e)| *e > 0.0)
                .collect(),
            i,
            Stroke::Dots,
        );
    }
    if iterations.is_empty() {
        ctx.missing("/ilc/iterations");
    }
    let mut figures = vec![Figure {
        name: "ilc_error".into(),
        title: "vsa ilc: the error per iteration".into(),
        panels: vec![error],
    }];

    // First and last trial per joint.
    let mut panels = Vec::new();
    let firsts: Vec<&TopicMessages<IlcSample>> = samples
        .iter()
        .filter(|t| t.topic.starts_with("/ilc/first/"))
        .collect();
    for first in firsts {
        let joint = first.topic.trim_start_matches("/ilc/first/");
        let last = samples
            .iter()
            .find(|t| t.topic == format!("/ilc/last/{joint}"));
        let mut p = Panel::new(
            format!("{joint}: first and last trial's tracking"),
            "time in the trial t (s)",
            "link position q (rad)",
        );
        p.push(
            "desired q_d",
            tracking(first, |s| s.desired_rad),
            7,
            Stroke::Dashed,
        );
        let it =
            |t: &TopicMessages<IlcSample>| t.messages.first().map_or(0, |m| m.message.iteration);
        p.line(
            format!("iteration {} (first)", it(first)),
            tracking(first, |s| s.position_rad),
            3,
        );
        match last {
            Some(l) => p.line(
                format!("iteration {} (last)", it(l)),
                tracking(l, |s| s.position_rad),
                0,
            ),
            None => ctx.missing(&format!("/ilc/last/{joint}")),
        }
        panels.push(p);
    }
    // Experiment 3: the trial with the bar, per preset and joint.
    for (i, t) in samples
        .iter()
        .filter(|t| t.topic.contains("/impact/"))
        .enumerate()
    {
        let mut p = Panel::new(
            format!("{}: the trial with the bar", t.topic),
            "time in the trial t (s)",
            "link position q (rad)",
        );
        p.push(
            "desired q_d",
            tracking(t, |s| s.desired_rad),
            7,
            Stroke::Dashed,
        );
        p.line("q", tracking(t, |s| s.position_rad), i);
        panels.push(p);
    }
    if panels.is_empty() {
        ctx.missing("/ilc/first/joint_<n>");
    } else {
        figures.push(Figure {
            name: "ilc_tracking".into(),
            title: "vsa ilc: tracking in the first and the last trial".into(),
            panels,
        });
    }
    Ok(Part {
        tables: vec![table],
        summaries,
        figures,
    })
}
