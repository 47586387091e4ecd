//! `vsa play`: a motor program planned elsewhere (a CSV of time and, per cube, both motor angles
//! or the equilibrium and preset) played on any device, within its limits, and logged.
//!
//! # The program
//! A CSV with a header. The first column is `time_secs` (≥ 0, strictly increasing); then per
//! joint `n` (from 1, all joints, in order) either `joint_<n>.motor_1_rad,joint_<n>.motor_2_rad`
//! (mode `motors`) or `joint_<n>.equilibrium_rad,joint_<n>.preset_rad` (mode
//! `equilibrium_preset`, `m1 = r + d`, `m2 = r − d`); one mode per file. Lines starting with `#`
//! and empty lines are skipped. Between rows the command is interpolated linearly; before the
//! first row's time it is the first row, after the last the run ends.
//!
//! # The run
//! At `rate_hz` on the device's clock through the core's tick loop ([`crate::runner`]), for the
//! program's length. Every row is checked against each joint's limits (motor range,
//! equilibrium range, preset range) before the motors are switched on: a program outside them
//! is refused with the row, the joint, the value and the range, and nothing moves.
//!
//! # The log
//! `foxglove.JointStates` per joint (`/play/<device>/joint_states`), the commanded motor angles
//! (`/play/<device>/command`, a `foxglove.JointStates` of `motor_1`, `motor_2`), the loop's
//! timing (`/play/loop_timing`), `/log`, the configuration and version as metadata, and a
//! `vsa.PlaySummary` at the end (`/play/summary`). The log is finalized on every ending.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use serde::Serialize;
use vsa_core::control::JointController;
use vsa_core::hal::{Actuator, Interval, JointCommand, JointLimits, JointState};
use vsa_log::{
    Channel, ConfigRecord, JointStates, Log, LogLevel, LoopTiming, PlaySummary, Recorder,
    Timestamp, WriteError,
};

use crate::config::Invalid;
use crate::config::device::{DeviceConfig, Target};
use crate::config::safety::SafetyConfig;
use crate::device::{self, DeviceSetup};
use crate::runner::{Observer, RunSpec, Tick};

/// What a row commands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Both motor angles per joint (rad).
    Motors,
    /// Equilibrium and preset per joint (rad).
    EquilibriumPreset,
}

impl Mode {
    /// The name in the summary.
    pub const fn name(self) -> &'static str {
        match self {
            Mode::Motors => "motors",
            Mode::EquilibriumPreset => "equilibrium_preset",
        }
    }

    fn columns(self, joint: usize) -> [String; 2] {
        match self {
            Mode::Motors => [
                format!("joint_{joint}.motor_1_rad"),
                format!("joint_{joint}.motor_2_rad"),
            ],
            Mode::EquilibriumPreset => [
                format!("joint_{joint}.equilibrium_rad"),
                format!("joint_{joint}.preset_rad"),
            ],
        }
    }
}

/// A motor program: rows of time and two values per joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Program {
    /// What the values are.
    pub mode: Mode,
    /// Joints.
    pub joints: usize,
    /// Row times (s), strictly increasing.
    pub times_secs: Vec<f64>,
    /// Per row, per joint, the two values (rad).
    pub values: Vec<Vec<[f64; 2]>>,
}

impl Program {
    /// Parse a program; errors name the file, the line, the column and what is wrong.
    pub fn from_csv(text: &str, origin: &str) -> Result<Self, Invalid> {
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (hline, header) = lines.next().ok_or_else(|| {
            Invalid::new(origin, "", "is empty: a program needs a header and rows")
        })?;
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        let at = |line: usize| format!("{origin} line {line}");
        if names.first() != Some(&"time_secs") {
            return Err(Invalid::new(
                at(hline),
                names.first().copied().unwrap_or(""),
                "is not `time_secs`: the first column is the time (s)",
            ));
        }
        let cols = &names[1..];
        if cols.is_empty() || !cols.len().is_multiple_of(2) {
            return Err(Invalid::new(
                at(hline),
                header,
                "does not name two columns per joint: joint_<n>.motor_1_rad,joint_<n>.motor_2_rad or joint_<n>.equilibrium_rad,joint_<n>.preset_rad",
            ));
        }
        let joints = cols.len() / 2;
        let mode = if cols[0] == "joint_1.motor_1_rad" {
            Mode::Motors
        } else {
            Mode::EquilibriumPreset
        };
        for j in 1..=joints {
            let want = mode.columns(j);
            let got = [cols[2 * (j - 1)], cols[2 * (j - 1) + 1]];
            if got != [want[0].as_str(), want[1].as_str()] {
                return Err(Invalid::new(
                    at(hline),
                    got.join(","),
                    format!(
                        "are not joint {j}'s columns: expected {} (one mode per file, joints from 1 in order)",
                        want.join(",")
                    ),
                ));
            }
        }
        let (mut times_secs, mut values) = (Vec::new(), Vec::new());
        for (line, l) in lines {
            let cells: Vec<&str> = l.split(',').map(str::trim).collect();
            if cells.len() != names.len() {
                return Err(Invalid::new(
                    at(line),
                    l,
                    format!("has {} fields: the header has {}", cells.len(), names.len()),
                ));
            }
            let mut row = Vec::with_capacity(cells.len());
            for (c, cell) in cells.iter().enumerate() {
                let v: f64 = cell
                    .parse()
                    .ok()
                    .filter(|v: &f64| v.is_finite())
                    .ok_or_else(|| {
                        Invalid::new(
                            format!("{} column {}", at(line), names[c]),
                            cell,
                            "is not a finite number",
                        )
                    })?;
                row.push(v);
            }
            let t = row[0];
            if t < 0.0 || times_secs.last().is_some_and(|&p| t <= p) {
                return Err(Invalid::new(
                    format!("{} column time_secs", at(line)),
                    t,
                    "is out of order: times are ≥ 0 and strictly increasing",
                ));
            }
            times_secs.push(t);
            values.push(
                (0..joints)
                    .map(|j| [row[1 + 2 * j], row[2 + 2 * j]])
                    .collect(),
            );
        }
        if times_secs.is_empty() {
            return Err(Invalid::new(
                origin,
                "",
                "has no rows: a program needs at least one",
            ));
        }
        Ok(Self {
            mode,
            joints,
            times_secs,
            values,
        })
    }

    /// The program's length (s): its last row's time.
    pub fn duration_secs(&self) -> f64 {
        self.times_secs.last().copied().unwrap_or(0.0)
    }

    /// Joint `joint`'s command at `t_secs` (linear between rows, the first row before it).
    pub fn command(&self, joint: usize, t_secs: f64) -> JointCommand {
        let k = self.times_secs.partition_point(|&t| t <= t_secs);
        let [a, b] = if k == 0 {
            self.values[0][joint]
        } else if k == self.times_secs.len() {
            self.values[k - 1][joint]
        } else {
            let (t0, t1) = (self.times_secs[k - 1], self.times_secs[k]);
            let u = (t_secs - t0) / (t1 - t0);
            let (p, q) = (self.values[k - 1][joint], self.values[k][joint]);
            [p[0] + u * (q[0] - p[0]), p[1] + u * (q[1] - p[1])]
        };
        match self.mode {
            Mode::Motors => JointCommand::Motors {
                motor_1_rad: a,
                motor_2_rad: b,
            },
            Mode::EquilibriumPreset => JointCommand::EquilibriumPreset {
                equilibrium_rad: a,
                preset_rad: b,
            },
        }
    }

    /// Check every row against each joint's limits (linear interpolation stays within a range
    /// its ends are in, so the rows are enough).
    pub fn check_limits(&self, limits: &[JointLimits]) -> Result<(), Invalid> {
        if limits.len() != self.joints {
            return Err(Invalid::new(
                "program",
                self.joints,
                format!(
                    "joints do not fit the device, which has {} (one pair of columns per joint)",
                    limits.len()
                ),
            ));
        }
        let within = |x: f64, i: Interval| x >= i.min - 1e-12 && x <= i.max + 1e-12;
        for (row, (t, vals)) in self.times_secs.iter().zip(&self.values).enumerate() {
            for (j, (&[a, b], lim)) in vals.iter().zip(limits).enumerate() {
                let (m1, m2) = match self.mode {
                    Mode::Motors => (a, b),
                    Mode::EquilibriumPreset => (a + b, a - b),
                };
                let (r, d) = (0.5 * (m1 + m2), 0.5 * (m1 - m2));
                let checks = [
                    ("motor_1_rad", m1, lim.motor_rad),
                    ("motor_2_rad", m2, lim.motor_rad),
                    ("equilibrium_rad", r, lim.equilibrium_rad),
                    ("preset_rad", d, lim.preset_rad),
                ];
                for (name, v, range) in checks {
                    if !within(v, range) {
                        return Err(Invalid::new(
                            format!("row {} (t = {t} s) joint_{}.{name}", row + 1, j + 1),
                            v,
                            format!(
                                "is beyond the device's limits: must be in [{}, {}]",
                                range.min, range.max
                            ),
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}

/// `vsa play`'s settings.
#[derive(Clone, Debug)]
pub struct PlayConfig {
    /// The program's file (for the log).
    pub program_path: PathBuf,
    /// The playback's rate (Hz).
    pub rate_hz: f64,
    /// Where.
    pub device: DeviceConfig,
    /// The safety envelope of bus runs.
    pub safety: SafetyConfig,
    /// The log.
    pub out: PathBuf,
}

/// What a play did.
#[derive(Clone, Debug, Serialize)]
pub struct PlayReport {
    /// The summary, as logged on `/play/summary`.
    pub summary: PlaySummary,
    /// The log.
    pub out: PathBuf,
    /// The stop flag ended it.
    pub interrupted: bool,
    /// Every tick ran.
    pub completed: bool,
}

/// Why a play could not run.
#[derive(Debug, thiserror::Error)]
pub enum PlayError {
    /// A configuration value or the program.
    #[error(transparent)]
    Config(#[from] Invalid),
    /// The device could not be opened.
    #[error("opening the device: {0}")]
    Open(#[from] device::OpenError),
    /// The log.
    #[error("the log {path}: {source}")]
    Output {
        /// The file.
        path: PathBuf,
        /// Why.
        source: WriteError,
    },
    /// Writing the log failed mid-run.
    #[error(transparent)]
    Write(#[from] WriteError),
}

struct Follow<'a> {
    program: &'a Program,
    joint: usize,
}

impl JointController for Follow<'_> {
    fn step(&mut self, t_ns: u64, _state: &JointState) -> JointCommand {
        self.program.command(self.joint, t_ns as f64 * 1e-9)
    }
}

struct PlayObserver<'a> {
    rec: &'a mut Recorder,
    states: Vec<Channel<JointStates>>,
    commands: Vec<Channel<JointStates>>,
    timing: Channel<LoopTiming>,
    max_deflection_rad: Option<f64>,
}

impl Observer for PlayObserver<'_> {
    type Error = WriteError;
    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), WriteError> {
        let ts = Timestamp::from_ns(tick.t_ns);
        for (j, s) in tick.states.iter().enumerate() {
            let msg = crate::runner::measured_joint_states(tick.t_ns, s);
            self.rec.write(self.states[j], tick.t_ns, &msg)?;
        }
        if let Some(cmds) = tick.commands {
            for (j, c) in cmds.iter().enumerate() {
                let (m1, m2) = match *c {
                    JointCommand::Motors {
                        motor_1_rad,
                        motor_2_rad,
                    } => (motor_1_rad, motor_2_rad),
                    JointCommand::EquilibriumPreset {
                        equilibrium_rad,
                        preset_rad,
                    } => (equilibrium_rad + preset_rad, equilibrium_rad - preset_rad),
                    JointCommand::EquilibriumStiffness {
                        equilibrium_rad, ..
                    } => (equilibrium_rad, equilibrium_rad),
                };
                let msg = JointStates {
                    timestamp: ts,
                    joints: vec![
                        vsa_log::JointState::named("motor_1").position(m1),
                        vsa_log::JointState::named("motor_2").position(m2),
                    ],
                };
                self.rec.write(self.commands[j], tick.t_ns, &msg)?;
                if let Some(s) = tick.states.get(j) {
                    let e = (s.shaft_rad - c.equilibrium_rad()).abs();
                    self.max_deflection_rad = Some(self.max_deflection_rad.map_or(e, |m| m.max(e)));
                }
            }
        }
        self.rec
            .write(self.timing, tick.t_ns, &crate::runner::loop_timing(tick))
    }
}

fn log_line(t_ns: u64, level: LogLevel, message: String) -> Log {
    Log {
        timestamp: Timestamp::from_ns(t_ns),
        level,
        message,
        name: "vsa play".into(),
        file: file!().into(),
        line: line!(),
    }
}

/// Check the settings (nothing is opened): the rate, the device table.
pub fn check(config: &PlayConfig, program: &Program) -> Result<Target, Invalid> {
    vsa_core::error::positive("rate_hz", config.rate_hz)?;
    if config.rate_hz > 10_000.0 {
        return Err(Invalid::new(
            "rate_hz",
            config.rate_hz,
            "is out of range: must be in (0, 10000]",
        ));
    }
    let target = config.device.resolve()?;
    if let Target::Sim = target
        && !(1..=3).contains(&program.joints)
    {
        return Err(Invalid::new(
            "program",
            program.joints,
            "joints do not fit the simulator: its chain has 1-3 cubes (play more on a bus)",
        ));
    }
    if !matches!(target, Target::Sim) && target.ids().len() != program.joints {
        return Err(Invalid::new(
            "device.ids",
            format!("{:?}", target.ids()),
            format!(
                "does not fit the program's {} joints: give one ID per joint",
                program.joints
            ),
        ));
    }
    Ok(target)
}

/// Play `program` on the device of `config`; the log is finalized on every ending.
pub fn run(
    config: &PlayConfig,
    program: &Program,
    stop: &AtomicBool,
) -> Result<PlayReport, PlayError> {
    let target = check(config, program)?;
    match (&target, program.joints) {
        (Target::Sim, 2) => play_on::<2>(config, program, &target, stop),
        (Target::Sim, 3) => play_on::<3>(config, program, &target, stop),
        _ => play_on::<1>(config, program, &target, stop),
    }
}

fn play_on<const N: usize>(
    config: &PlayConfig,
    program: &Program,
    target: &Target,
    stop: &AtomicBool,
) -> Result<PlayReport, PlayError> {
    use vsa_sim::qbmove::chain::{ChainConfig, Orientation};
    let period_ns = (1e9 / config.rate_hz).round() as u64;
    let duration_ns = (program.duration_secs() * 1e9).ceil() as u64;
    let setup = DeviceSetup::new(
        std::time::Duration::from_nanos(period_ns),
        config.safety.clone(),
    );
    let start: [f64; N] = core::array::from_fn(|j| program.command(j, 0.0).equilibrium_rad());
    let simulator = || {
        let chain = ChainConfig::ilc(N, Orientation::Horizontal);
        let plant = chain
            .plant_at::<N>(0.0, start)
            .map_err(vsa_sim::SimError::Config)?;
        let sim_config = vsa_sim::SimConfig {
            dt_secs: 1e-4,
            counts_per_turn: None,
            max_deflection_rad: 1.0,
            motor_range_rad: Interval::new(
                -vsa_core::device::QBMOVE_MOTOR_LIMIT_RAD,
                vsa_core::device::QBMOVE_MOTOR_LIMIT_RAD,
            ),
        };
        vsa_sim::Sim::new(plant, sim_config, vsa_core::disturbance::Impact::NONE)
    };
    let mut rec = Recorder::create(&config.out).map_err(|source| PlayError::Output {
        path: config.out.clone(),
        source,
    })?;
    let kind = target.kind().name();
    let device_path = |j: usize| match target {
        Target::Sim => format!("/play/sim/joint_{}", j + 1),
        _ => format!("/play/qbmove/{}", target.ids()[j]),
    };
    rec.config(
        &ConfigRecord::new()
            .with("experiment", "play")
            .with("program", config.program_path.display().to_string())
            .with("mode", program.mode.name())
            .with("rate_hz", config.rate_hz.to_string())
            .with("device", kind)
            .with("vsa_version", crate::VERSION),
    )?;
    let log = rec.channel(vsa_log::topics::log().name())?;
    let states = (0..program.joints)
        .map(|j| rec.channel(format!("{}/joint_states", device_path(j))))
        .collect::<Result<Vec<_>, _>>()?;
    let commands = (0..program.joints)
        .map(|j| rec.channel(format!("{}/command", device_path(j))))
        .collect::<Result<Vec<_>, _>>()?;
    let timing = rec.channel("/play/loop_timing")?;
    let summary_ch = rec.channel("/play/summary")?;
    let result = (|| -> Result<(crate::runner::RunOutcome, Option<f64>), PlayError> {
        let mut dev = device::open(target, simulator, &setup)?;
        let limits: Vec<JointLimits> = (0..dev.joints()).map(|j| dev.limits(j)).collect();
        program.check_limits(&limits)?;
        let mut follow: Vec<Follow<'_>> = (0..program.joints)
            .map(|joint| Follow { program, joint })
            .collect();
        let mut spec = RunSpec::new(period_ns, duration_ns.max(period_ns));
        if dev.is_bus() {
            // As `vsa damp`: on a bus a late or corrupted reply is a missed tick (counted, and
            // the exit code says so), a cube that stops answering ends the run after 10 in a row.
            spec.tolerated_read_errors = 10;
        }
        let mut obs = PlayObserver {
            rec: &mut rec,
            states,
            commands,
            timing,
            max_deflection_rad: None,
        };
        let outcome = crate::runner::run(&mut dev, &mut follow, &spec, stop, &mut obs)?;
        Ok((outcome, obs.max_deflection_rad))
    })();
    let (outcome, max_deflection_rad) = match result {
        Ok(o) => o,
        Err(e) => {
            rec.write(log, 0, &log_line(0, LogLevel::Error, e.to_string()))?;
            rec.finish()?;
            return Err(e);
        }
    };
    let t_end = outcome.ticks.saturating_sub(1) * period_ns;
    if let Some(f) = outcome.stop.failure() {
        rec.write(
            log,
            f.t_ns,
            &log_line(f.t_ns, LogLevel::Error, outcome.stop.to_string()),
        )?;
    }
    let summary = PlaySummary {
        timestamp: Timestamp::from_ns(t_end),
        program: config.program_path.display().to_string(),
        mode: program.mode.name().into(),
        joints: program.joints as u32,
        rows: program.times_secs.len() as u64,
        duration_secs: program.duration_secs(),
        rate_hz: config.rate_hz,
        device: kind.into(),
        ticks: outcome.ticks,
        missed_ticks: outcome.missed,
        overruns: outcome.overruns,
        max_deflection_rad,
        completed: outcome.completed(),
        stop: outcome.stop.to_string(),
    };
    rec.write(summary_ch, t_end, &summary)?;
    rec.finish()?;
    let (interrupted, completed) = (
        matches!(outcome.stop, crate::runner::StopReason::Interrupted),
        outcome.completed(),
    );
    Ok(PlayReport {
        summary,
        out: config.out.clone(),
        interrupted,
        completed,
    })
}

/// The default log's path for a program: `<program stem>-play.mcap` beside it.
pub fn default_out(program: &Path) -> PathBuf {
    let stem = program
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "program".into());
    program.with_file_name(format!("{stem}-play.mcap"))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const MOTORS: &str =
        "# a ramp\ntime_secs,joint_1.motor_1_rad,joint_1.motor_2_rad\n0,0,0\n1,0.4,0.2\n";

    #[test]
    fn a_program_parses_and_interpolates() {
        let p = Program::from_csv(MOTORS, "p.csv").unwrap();
        assert_eq!((p.mode, p.joints, p.times_secs.len()), (Mode::Motors, 1, 2));
        assert_eq!(p.duration_secs(), 1.0);
        assert_eq!(
            p.command(0, 0.5),
            JointCommand::Motors {
                motor_1_rad: 0.2,
                motor_2_rad: 0.1
            }
        );
        assert_eq!(p.command(0, 2.0), p.command(0, 1.0));
        let e = "time_secs,joint_1.equilibrium_rad,joint_1.preset_rad\n0,0.1,0.2\n";
        let p = Program::from_csv(e, "e.csv").unwrap();
        assert_eq!(p.mode, Mode::EquilibriumPreset);
        assert_eq!(p.command(0, 0.0).equilibrium_rad(), 0.1);
    }

    #[test]
    fn bad_programs_name_the_line_and_the_column() {
        for (text, wanted) in [
            ("", "is empty"),
            (
                "t,joint_1.motor_1_rad,joint_1.motor_2_rad\n0,0,0\n",
                "is not `time_secs`",
            ),
            (
                "time_secs,joint_1.motor_1_rad\n0,0\n",
                "two columns per joint",
            ),
            (
                "time_secs,joint_1.motor_1_rad,joint_1.motor_2_rad,joint_3.motor_1_rad,joint_3.motor_2_rad\n",
                "are not joint 2's columns",
            ),
            (
                "time_secs,joint_1.motor_1_rad,joint_1.preset_rad\n",
                "are not joint 1's columns",
            ),
            (
                "time_secs,joint_1.motor_1_rad,joint_1.motor_2_rad\n",
                "has no rows",
            ),
            (
                "time_secs,joint_1.motor_1_rad,joint_1.motor_2_rad\n0,0\n",
                "line 2 = 0,0 has 2 fields",
            ),
            (
                "time_secs,joint_1.motor_1_rad,joint_1.motor_2_rad\n0,0,x\n",
                "line 2 column joint_1.motor_2_rad = x is not a finite number",
            ),
            (
                "time_secs,joint_1.motor_1_rad,joint_1.motor_2_rad\n1,0,0\n1,0,0\n",
                "line 3 column time_secs = 1 is out of order",
            ),
        ] {
            let e = Program::from_csv(text, "p.csv").unwrap_err();
            assert!(e.to_string().contains(wanted), "{text:?}: {e}");
        }
    }

    #[test]
    fn rows_beyond_the_limits_are_refused_naming_the_row() {
        let p = Program::from_csv(
            "time_secs,joint_1.motor_1_rad,joint_1.motor_2_rad\n0,0,0\n1,3.5,0\n",
            "p.csv",
        )
        .unwrap();
        let lim = JointLimits {
            motor_rad: Interval::new(-2.876, 2.876),
            equilibrium_rad: Interval::new(-2.876, 2.876),
            preset_rad: Interval::new(0.0, 0.575),
            stiffness_nm_per_rad: Interval::new(0.8, 7.7),
            stiffness_change_time_secs: 0.1,
        };
        let e = p.check_limits(&[lim]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "row 2 (t = 1 s) joint_1.motor_1_rad = 3.5 is beyond the device's limits: must be in [-2.876, 2.876]"
        );
        // A preset beyond the range from the motors' difference.
        let p = Program::from_csv(
            "time_secs,joint_1.equilibrium_rad,joint_1.preset_rad\n0,0,0.6\n",
            "p.csv",
        )
        .unwrap();
        assert!(
            p.check_limits(&[lim])
                .unwrap_err()
                .key
                .ends_with("preset_rad")
        );
        assert!(p.check_limits(&[lim, lim]).is_err());
    }
}
