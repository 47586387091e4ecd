//! `vsa damp`'s report: the settling per law (`vsa.DampSummary`), and the link deflection and
//! the actual stiffness over time per law (`vsa.Stiffness`) with the settling band and each
//! law's settling instant, the paper's (D3.2.2 §2.4.1) dashed where the log has it.

use vsa_log::{DampSummary, Impact, Stiffness, read_topics};

use super::{
    Band, Context, Figure, Marker, Panel, Part, ReportError, Stroke, Table, fixed, sci, secs,
    to_value,
};

/// Two series with the same sample times and values within 1e-12 (of rad or N m/rad).
fn same(a: &[(f64, f64)], b: &[(f64, f64)]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(p, q)| p.0 == q.0 && (p.1 - q.1).abs() <= 1e-12)
}

/// The law of a topic `/damp/<law>/…`.
fn law_of(topic: &str) -> Option<&str> {
    topic.strip_prefix("/damp/")?.split('/').next()
}

pub(super) fn part(ctx: &mut Context<'_>) -> Result<Part, ReportError> {
    let json = ctx.config_json()?;
    let band_rad = json["config"]["band_rad"]
        .as_f64()
        .ok_or_else(|| ReportError::Config {
            path: ctx.path.to_owned(),
            key: "json",
            problem: format!(
                "has no number config.band_rad (found {})",
                json["config"]["band_rad"]
            ),
        })?;
    let summaries = read_topics::<DampSummary>(ctx.path, |t| t == "/damp/summary")?;
    let summaries: Vec<DampSummary> = summaries
        .into_iter()
        .flat_map(|t| t.messages.into_iter().map(|m| m.message))
        .collect();
    let stiffness = read_topics::<Stiffness>(ctx.path, |t| {
        t.starts_with("/damp/") && t.ends_with("/stiffness")
    })?;
    let impacts = read_topics::<Impact>(ctx.path, |t| {
        t.starts_with("/damp/") && t.ends_with("/impact")
    })?;
    let impact_secs = |law: &str| {
        impacts
            .iter()
            .find(|t| law_of(&t.topic) == Some(law))
            .and_then(|t| t.messages.first())
            .map(|m| secs(m.log_time_ns))
    };

    let mut table = Table::new(
        "vsa damp: settling per law (D3.2.2 §2.4.1)",
        &[
            "law",
            "settling (s)",
            "paper (s)",
            "peak error (rad)",
            "peak |q-r| (rad)",
            "residual energy (J)",
            "switches",
            "ticks",
            "stop",
        ],
    );
    for s in &summaries {
        table.rows.push(vec![
            s.law.clone(),
            fixed(s.settling_time_secs, 3),
            fixed(s.paper_settling_time_secs, 2),
            fixed(Some(s.peak_error_rad), 4),
            fixed(Some(s.peak_deflection_rad), 4),
            sci(s.residual_energy_j),
            s.stiffness_switches.to_string(),
            s.ticks.to_string(),
            s.stop.clone(),
        ]);
        if !s.completed {
            ctx.warnings.push(format!(
                "law {}: the run did not complete ({})",
                s.law, s.stop
            ));
        } else if !s.settled {
            ctx.warnings.push(format!(
                "law {}: did not settle into ±{band_rad} rad by the end",
                s.law
            ));
        }
    }
    if stiffness.is_empty() {
        ctx.missing("/damp/<law>/<device>/stiffness");
    }

    let mut deflection = Panel::new(
        "Link deflection q - r per law, with the settling band",
        "time t (s)",
        "deflection q - r (rad)",
    );
    deflection.band = Some(Band {
        lo: -band_rad,
        hi: band_rad,
        label: format!("settling band ±{band_rad} rad"),
    });
    let mut k = Panel::new(
        "Actual stiffness per law",
        "time t (s)",
        "stiffness (N m/rad)",
    );
    // Each law's series as drawn: (law, deflection, stiffness).
    type Points = Vec<(f64, f64)>;
    let mut drawn: Vec<(String, Points, Points)> = Vec::new();
    for (i, t) in stiffness.iter().enumerate() {
        let law = law_of(&t.topic).unwrap_or("?");
        let summary = summaries.iter().find(|s| s.law == law);
        if summary.is_none() {
            ctx.warnings.push(format!(
                "law {law}: {} samples but no summary message (the run was cut short)",
                t.messages.len()
            ));
        }
        let q: Vec<(f64, f64)> = t
            .messages
            .iter()
            .map(|m| (secs(m.log_time_ns), m.message.deflection_rad))
            .collect();
        let k_actual: Vec<(f64, f64)> = t
            .messages
            .iter()
            .map(|m| (secs(m.log_time_ns), m.message.actual_stiffness_nm_per_rad))
            .collect();
        // A law that ran exactly as an earlier one (the anticipated law with no lag to
        // anticipate switches as the switching law does) would be hidden under it: it is drawn
        // dashed over it, and its legend says which it equals.
        match drawn
            .iter()
            .find(|(_, dq, dk)| same(dq, &q) && same(dk, &k_actual))
        {
            Some((first, _, _)) => {
                let label = format!("{law} (the same as {first})");
                deflection.push(label.clone(), q.clone(), i, Stroke::Dashed);
                k.push(label, k_actual.clone(), i, Stroke::Dashed);
            }
            None => {
                deflection.line(law, q.clone(), i);
                k.line(law, k_actual.clone(), i);
            }
        }
        drawn.push((law.to_owned(), q, k_actual));
        let (Some(s), Some(at)) = (summary, impact_secs(law)) else {
            continue;
        };
        if let Some(ts) = s.settling_time_secs {
            deflection.markers.push(Marker::VLine {
                x: at + ts,
                label: format!("{law} settled ({ts:.3} s after the impact)"),
                colour: i,
                dashed: false,
            });
        }
        if let Some(tp) = s.paper_settling_time_secs {
            deflection.markers.push(Marker::VLine {
                x: at + tp,
                label: format!("{law}: paper {tp} s"),
                colour: i,
                dashed: true,
            });
        }
    }
    Ok(Part {
        tables: vec![table],
        summaries: summaries.iter().map(to_value).collect(),
        figures: vec![Figure {
            name: "damp_response".into(),
            title: "vsa damp: the response to the impact per law".into(),
            panels: vec![deflection, k],
        }],
    })
}
