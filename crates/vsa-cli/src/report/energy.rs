//! `vsa energy`'s report: the optimum and what the simulated cycle measured
//! (`vsa.EnergySummary`), the cost of the index minimized against the stiffness per joint
//! (`vsa.EnergyCostSample`) with the optimum marked, and the measured cycle
//! (`vsa.EnergySample`: tracking and motor power).

use vsa_log::{EnergyCostSample, EnergySample, EnergySummary, read_topics};

use super::{
    Context, Figure, Marker, Panel, Part, ReportError, Stroke, Table, fixed, sci, secs, to_value,
};

pub(super) fn part(ctx: &mut Context<'_>) -> Result<Part, ReportError> {
    let summary = super::topic_or_warn::<EnergySummary>(ctx, "/energy/summary")?
        .and_then(|t| t.messages.into_iter().next().map(|m| m.message));
    let curves = read_topics::<EnergyCostSample>(ctx.path, |t| t.starts_with("/energy/cost/"))?;
    let samples = read_topics::<EnergySample>(ctx.path, |t| t.starts_with("/energy/joint_"))?;
    // The index minimized: the summary's, else the configuration's.
    let index = summary.as_ref().map(|s| s.index.clone()).or_else(|| {
        let t: toml::Table = toml::from_str(ctx.config.get("toml")?).ok()?;
        t.get("index")?.as_str().map(str::to_owned)
    });
    let j2 = index.as_deref() == Some("j2");
    let (index_name, unit) = if j2 {
        ("J2 = ∫τ² dt", "N² m² s")
    } else {
        ("J1 = ∫(τ dθ/dt)² dt", "W² s")
    };

    let mut tables = Vec::new();
    if let Some(s) = &summary {
        tables.push(Table::pairs(
            "vsa energy: the energy-optimal spring (D3.2.2 §3)",
            vec![
                ("actuation", s.actuation.clone()),
                ("index minimized", s.index.clone()),
                ("spring", s.spring.clone()),
                ("period T (s)", format!("{:.4}", s.period_secs)),
                (
                    "saving vs rigid",
                    format!("{:.1} %", 100.0 * s.saving_vs_rigid),
                ),
                (
                    "max |measured/computed - 1|",
                    format!("{:.4}", s.max_relative_deviation),
                ),
                (
                    "max tracking error (rad)",
                    sci(Some(s.max_tracking_error_rad)),
                ),
            ],
        ));
        let mut t = Table::new(
            "per joint: the spring as run, computed and measured costs",
            &[
                "joint",
                "stiffness (N m/rad)",
                "preload (rad)",
                "preset (rad)",
                "J1 computed (W² s)",
                "J1 measured (W² s)",
                "J2 computed (N² m² s)",
                "J2 measured (N² m² s)",
                "rms current (A)",
            ],
        );
        for j in &s.joints {
            t.rows.push(vec![
                j.joint.to_string(),
                fixed(Some(j.stiffness_nm_per_rad), 4),
                fixed(j.preload_rad, 4),
                fixed(j.preset_rad, 4),
                sci(Some(j.computed_j1)),
                sci(Some(j.measured_j1)),
                sci(Some(j.computed_j2)),
                sci(Some(j.measured_j2)),
                fixed(Some(j.rms_current_a), 4),
            ]);
        }
        tables.push(t);
    }

    let mut cost_panels = Vec::new();
    for (i, c) in curves.iter().enumerate() {
        let joint = c.topic.trim_start_matches("/energy/cost/");
        let qbmove = c.messages.iter().any(|m| m.message.preset_rad.is_some());
        let mut p = Panel::new(
            format!("{joint}: the cost {index_name} against the spring's stiffness"),
            if qbmove {
                "qbmove stiffness at zero deflection over its preset range (N m/rad)"
            } else {
                "stiffness K (N m/rad)"
            },
            &format!("{} ({unit})", if j2 { "J2" } else { "J1" }),
        );
        p.log_x = true;
        p.log_y = true;
        p.line(
            format!("{} over the stiffness range", if j2 { "J2" } else { "J1" }),
            c.messages
                .iter()
                .map(|m| {
                    let v = if j2 {
                        m.message.computed_j2
                    } else {
                        m.message.computed_j1
                    };
                    (m.message.stiffness_nm_per_rad, v)
                })
                .collect(),
            i,
        );
        if let Some(j) = summary
            .as_ref()
            .and_then(|s| s.joints.iter().find(|j| j.joint == joint))
        {
            let (computed, measured) = if j2 {
                (j.computed_j2, j.measured_j2)
            } else {
                (j.computed_j1, j.measured_j1)
            };
            p.markers.push(Marker::Point {
                x: j.stiffness_nm_per_rad,
                y: computed,
                label: format!("optimum K = {:.4} N m/rad", j.stiffness_nm_per_rad),
                colour: 3,
            });
            p.markers.push(Marker::Point {
                x: j.stiffness_nm_per_rad,
                y: measured,
                label: "measured on the simulator".into(),
                colour: 2,
            });
        }
        cost_panels.push(p);
    }
    let mut figures = Vec::new();
    if cost_panels.is_empty() {
        ctx.missing("/energy/cost/joint_<n> (logs before vsa.EnergyCostSample have no cost curve)");
    } else {
        figures.push(Figure {
            name: "energy_cost".into(),
            title: "vsa energy: cost against stiffness".into(),
            panels: cost_panels,
        });
    }

    let mut tracking = Panel::new(
        "The measured cycle: desired q_d (dashed) and link position q per joint",
        "time in the cycle t (s)",
        "link position q (rad)",
    );
    let mut power = Panel::new(
        "The measured cycle: motor power τ dθ/dt per joint",
        "time in the cycle t (s)",
        "motor power (W)",
    );
    for (i, t) in samples.iter().enumerate() {
        let joint = t.topic.trim_start_matches("/energy/");
        let pts = |f: fn(&EnergySample) -> f64| -> Vec<(f64, f64)> {
            t.messages
                .iter()
                .map(|m| (secs(m.log_time_ns), f(&m.message)))
                .collect()
        };
        tracking.push(
            format!("{joint} q_d"),
            pts(|s| s.desired_rad),
            i,
            Stroke::Dashed,
        );
        tracking.line(format!("{joint} q"), pts(|s| s.position_rad), i);
        power.line(joint, pts(|s| s.motor_power_w), i);
    }
    if samples.is_empty() {
        ctx.missing("/energy/joint_<n>");
    } else {
        figures.push(Figure {
            name: "energy_cycle".into(),
            title: "vsa energy: the cycle run on the simulator with the optimal spring".into(),
            panels: vec![tracking, power],
        });
    }
    Ok(Part {
        tables,
        summaries: summary.iter().map(to_value).collect(),
        figures,
    })
}
