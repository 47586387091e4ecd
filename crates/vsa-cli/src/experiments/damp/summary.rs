//! What `vsa damp` measured: one [`LawSummary`] per law, the [`DampReport`] of the whole
//! experiment (printed by `--json`), and the terminal [`table`].

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Serialize;
use vsa_log::{DampSummary, Timestamp};

use super::config::Law;

/// How a law's run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Every period ran.
    Completed,
    /// Stopped by the stop flag (Ctrl-C).
    Interrupted,
    /// The device or the controller failed, or the device could not be opened.
    Failed,
    /// Not run: an earlier law was interrupted or left the safety envelope.
    NotRun,
}

impl Status {
    /// The JSON / table word.
    pub const fn label(self) -> &'static str {
        match self {
            Status::Completed => "completed",
            Status::Interrupted => "interrupted",
            Status::Failed => "failed",
            Status::NotRun => "not run",
        }
    }
}

/// Where the settling time counts from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceSource {
    /// The impact the device applied (the simulator, the virtual bus), at its time.
    Applied,
    /// Configured but not applied within the run (it ended first), or no impact configured:
    /// the configured time.
    Configured,
    /// Real cubes, which cannot tell: the first sample outside the settling band.
    Detected,
}

/// What one law's run measured (printed under `laws.<law>` by `--json`; the log's
/// `vsa.DampSummary` message carries the same numbers, see [`LawSummary::message`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LawSummary {
    /// Settling time into the band from the disturbance (s); `null` if not settled by the end.
    pub settling_time_secs: Option<f64>,
    /// Whether it settled.
    pub settled: bool,
    /// The paper's settling time for this law (s), when the configuration is the paper's.
    pub paper_settling_time_secs: Option<f64>,
    /// Largest `|q − q̂|` after the disturbance (rad).
    pub peak_error_rad: f64,
    /// Largest spring deflection `|q − r|` after the disturbance (rad).
    pub peak_deflection_rad: f64,
    /// Mechanical energy left at the end, `½ I q̇² + U(q − r, u)` (J); `null` without a state.
    pub residual_energy_j: f64,
    /// Changes of the commanded stiffness.
    pub stiffness_switches: u32,
    /// When the disturbance was (s from the run's start), as applied or detected; `null` if none.
    pub disturbance_at_secs: Option<f64>,
    /// Where `disturbance_at_secs` comes from.
    pub disturbance: DisturbanceSource,
    /// Samples recorded.
    pub ticks: u64,
    /// Ticks skipped because a read failed transiently (on a bus; 0 on the simulator).
    pub missed_ticks: u64,
    /// Ticks that ended after the next was due (on a bus; 0 on the simulator).
    pub overruns: u64,
    /// The loop's timing over the observed ticks (the per-tick values are on
    /// `/damp/<law>/loop_timing`).
    pub loop_timing: LoopStats,
    /// Whether every period ran.
    pub completed: bool,
    /// How the run ended.
    pub status: Status,
    /// The error's kind when it failed (`timeout`, `limit`, `disconnected`, …).
    pub error_kind: Option<&'static str>,
    /// `completed`, `interrupted`, `failed at 0.301 s: …`, `not run: …`.
    pub stop: String,
}

impl LawSummary {
    /// The summary of a law that did not run (`status` failed or not run) for `reason`.
    pub fn without_run(status: Status, error_kind: Option<&'static str>, stop: String) -> Self {
        Self {
            settling_time_secs: None,
            settled: false,
            paper_settling_time_secs: None,
            peak_error_rad: 0.0,
            peak_deflection_rad: 0.0,
            residual_energy_j: f64::NAN,
            stiffness_switches: 0,
            disturbance_at_secs: None,
            disturbance: DisturbanceSource::Configured,
            ticks: 0,
            missed_ticks: 0,
            overruns: 0,
            loop_timing: LoopStats::default(),
            completed: false,
            status,
            error_kind,
            stop,
        }
    }

    /// The `vsa.DampSummary` message of `law`'s run ending at `end_ns`: the same numbers, with
    /// unknown values (not settled, no paper value, no final state) left out instead of `null`.
    pub fn message(&self, law: Law, end_ns: u64) -> DampSummary {
        DampSummary {
            timestamp: Timestamp::from_ns(end_ns),
            law: law.name().to_owned(),
            settling_time_secs: self.settling_time_secs,
            settled: self.settled,
            paper_settling_time_secs: self.paper_settling_time_secs,
            peak_error_rad: self.peak_error_rad,
            peak_deflection_rad: self.peak_deflection_rad,
            residual_energy_j: self
                .residual_energy_j
                .is_finite()
                .then_some(self.residual_energy_j),
            stiffness_switches: self.stiffness_switches,
            ticks: self.ticks,
            missed_ticks: self.missed_ticks,
            completed: self.completed,
            stop: self.stop.clone(),
        }
    }
}

/// Statistics of a run's loop timing, on the device's clock (simulated time on the simulator:
/// every period the control period, every part 0 s). `null` in JSON when no tick was observed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LoopStats {
    /// Ticks measured.
    pub ticks: u64,
    /// Mean time between consecutive tick starts (s); `null` with fewer than two ticks.
    pub period_mean_secs: Option<f64>,
    /// Shortest time between consecutive tick starts (s).
    pub period_min_secs: Option<f64>,
    /// Longest time between consecutive tick starts (s).
    pub period_max_secs: Option<f64>,
    /// Latest start against a tick's deadline `start + k·T` (s).
    pub late_max_secs: Option<f64>,
    /// Longest read of every joint (s).
    pub read_max_secs: Option<f64>,
    /// Longest controller step (s).
    pub control_max_secs: Option<f64>,
    /// Longest command of every joint (s).
    pub write_max_secs: Option<f64>,
    /// Ticks whose read, control and write ended after the next tick was due.
    pub overruns: u64,
    #[serde(skip)]
    period_sum_ns: u128,
    #[serde(skip)]
    periods: u64,
}

impl LoopStats {
    /// Take one observed tick into the statistics.
    pub fn add(&mut self, tick: &crate::runner::Tick<'_>) {
        let t = tick.timing;
        let secs = |ns: u64| ns as f64 * 1e-9;
        let max = |m: &mut Option<f64>, v: f64| *m = Some(m.map_or(v, |m: f64| m.max(v)));
        if tick.index > 0 && self.ticks > 0 {
            self.period_sum_ns += u128::from(t.period_ns);
            self.periods += 1;
            self.period_mean_secs = Some(self.period_sum_ns as f64 * 1e-9 / self.periods as f64);
            max(&mut self.period_max_secs, secs(t.period_ns));
            let p = secs(t.period_ns);
            self.period_min_secs = Some(self.period_min_secs.map_or(p, |m| m.min(p)));
        }
        max(
            &mut self.late_max_secs,
            secs(tick.started_ns.saturating_sub(tick.t_ns)),
        );
        max(&mut self.read_max_secs, secs(t.read_ns));
        max(&mut self.control_max_secs, secs(t.control_ns));
        max(&mut self.write_max_secs, secs(t.write_ns));
        self.overruns += u64::from(t.overrun);
        self.ticks += 1;
    }
}

/// The result of the whole experiment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DampReport {
    /// `"damp"`.
    pub experiment: &'static str,
    /// The device (`sim`, `virtual`, `serial`).
    pub device: &'static str,
    /// Whether this was a dry run (a virtual bus instead of the serial one).
    pub dry_run: bool,
    /// Output path.
    pub out: PathBuf,
    /// Per law, keyed by name: every law asked for, also those that failed or did not run.
    pub laws: BTreeMap<String, LawSummary>,
    /// Laws in the order run.
    pub order: Vec<String>,
    /// Whether every law completed.
    pub completed: bool,
    /// Whether a run was interrupted.
    pub interrupted: bool,
    /// Whether a run left the safety envelope (the experiment stopped there).
    pub left_envelope: bool,
    /// A configuration the device's limits refuse (checked before anything is enabled; no law
    /// ran): the key, the value and the device's range.
    #[serde(serialize_with = "refused_text")]
    pub refused: Option<crate::config::Invalid>,
    /// Messages written per topic.
    pub messages: BTreeMap<String, u64>,
}

fn refused_text<S: serde::Serializer>(
    r: &Option<crate::config::Invalid>,
    s: S,
) -> Result<S::Ok, S::Error> {
    match r {
        Some(e) => s.serialize_some(&e.to_string()),
        None => s.serialize_none(),
    }
}

/// The summary table printed on the terminal.
pub fn table(report: &DampReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let paper = report
        .laws
        .values()
        .any(|l| l.paper_settling_time_secs.is_some());
    let _ = write!(s, "{:<12} {:>13}", "law", "settling (s)");
    if paper {
        let _ = write!(s, " {:>10}", "paper (s)");
    }
    let _ = writeln!(
        s,
        " {:>16} {:>16} {:>19} {:>9}",
        "peak error (rad)", "peak |q-r| (rad)", "residual energy (J)", "switches"
    );
    for name in &report.order {
        let l = &report.laws[name];
        let settle = match (l.settling_time_secs, l.status) {
            (Some(t), _) => format!("{t:.3}"),
            (None, Status::Completed) => "not settled".to_owned(),
            (None, Status::Failed) => match l.error_kind {
                Some(kind) => format!("failed: {kind}"),
                None => "failed".to_owned(),
            },
            (None, status) => status.label().to_owned(),
        };
        let _ = write!(s, "{name:<12} {settle:>13}");
        if paper {
            let p = l
                .paper_settling_time_secs
                .map_or("-".to_owned(), |p| format!("{p:.2}"));
            let _ = write!(s, " {p:>10}");
        }
        if l.ticks == 0 {
            let _ = writeln!(s, " {:>16} {:>16} {:>19} {:>9}", "-", "-", "-", "-");
            continue;
        }
        let _ = writeln!(
            s,
            " {:>16.4} {:>16.4} {:>19.3e} {:>9}",
            l.peak_error_rad, l.peak_deflection_rad, l.residual_energy_j, l.stiffness_switches
        );
    }
    s
}
