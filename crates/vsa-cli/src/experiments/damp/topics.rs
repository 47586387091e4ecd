//! The topics of `vsa damp`'s log and the observer that writes them.
//!
//! Each law's run has the device's own topics scoped under `/damp/<law>` (so the laws' runs
//! overlay in Foxglove and keep the device path, e.g.
//! `/damp/switching/sim/joint_1/joint_states` or `/damp/switching/qbmove/1/joint_states`), and
//! the law's experiment topics beside them; `/damp/summary` and `/log` are shared. Topics and
//! schemas are documented in `docs/log-topics.md`.

use vsa_core::disturbance::DisturbanceKind;
use vsa_core::hal::{JointCommand, JointState};
use vsa_core::model::spring::{Spring, SpringModel};
use vsa_log::topics::{self, Device, JOINT_STATES, STIFFNESS, Topic};
use vsa_log::{
    Channel, ImpactKind as LogImpactKind, JointStates, LoopTiming, Recorder, Stiffness,
    StiffnessSwitch, Timestamp, WriteError,
};

use super::config::Law;
use super::summary::LoopStats;
use crate::device::AppliedImpact;
use crate::progress::Progress;
use crate::runner::{Observer, Tick};

/// Topic of the per-law summary messages.
pub const SUMMARY_TOPIC: &str = "/damp/summary";
/// Topic of log lines (warnings, failures).
pub const LOG_TOPIC: &str = "/log";

/// The topics of one law's run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LawTopics {
    /// `/damp/<law>/<device>/joint_states`: the joint's states every tick.
    pub joint_states: Topic<JointStates>,
    /// `/damp/<law>/<device>/stiffness`: commanded and actual stiffness every tick.
    pub stiffness: Topic<Stiffness>,
    /// `/damp/<law>/switches`: each change of the commanded stiffness.
    pub switches: Topic<StiffnessSwitch>,
    /// `/damp/<law>/impact`: each disturbance the device applied (none on real cubes, which
    /// cannot tell).
    pub impact: Topic<vsa_log::Impact>,
    /// `/damp/<law>/loop_timing`: every tick's timing (period, lateness, read / control / write
    /// time, overrun) on the device's clock.
    pub loop_timing: Topic<LoopTiming>,
}

/// The topics of `law`'s run on `device`.
pub fn law_topics(law: Law, device: Device) -> LawTopics {
    let scope = format!("/damp/{}", law.name());
    LawTopics {
        joint_states: topics::device_topic(device, JOINT_STATES).scoped(&scope),
        stiffness: topics::device_topic(device, STIFFNESS).scoped(&scope),
        switches: Topic::new(format!("{scope}/switches")),
        impact: Topic::new(format!("{scope}/impact")),
        loop_timing: Topic::new(format!("{scope}/loop_timing")),
    }
}

/// The open channels of one law's run.
pub(super) struct Channels {
    pub joint_states: Channel<JointStates>,
    pub stiffness: Channel<Stiffness>,
    pub switches: Channel<StiffnessSwitch>,
    pub impact: Channel<vsa_log::Impact>,
    pub loop_timing: Channel<LoopTiming>,
}

impl Channels {
    pub fn open(rec: &mut Recorder, t: &LawTopics) -> Result<Self, WriteError> {
        Ok(Self {
            joint_states: rec.channel(&t.joint_states)?,
            stiffness: rec.channel(&t.stiffness)?,
            switches: rec.channel(&t.switches)?,
            impact: rec.channel(&t.impact)?,
            loop_timing: rec.channel(&t.loop_timing)?,
        })
    }

    /// Record an impact the device applied.
    pub fn write_impact(&self, rec: &mut Recorder, a: &AppliedImpact) -> Result<(), WriteError> {
        let at_ns = (a.at_secs * 1e9).round().max(0.0) as u64;
        let mut msg = vsa_log::Impact {
            timestamp: Timestamp::from_ns(at_ns),
            joint: "shaft".into(),
            ..vsa_log::Impact::default()
        };
        match a.kind {
            DisturbanceKind::Impulse { impulse_nms } => {
                msg.kind = LogImpactKind::Impulse;
                msg.impulse_nms = Some(impulse_nms);
            }
            DisturbanceKind::Pulse {
                torque_nm,
                duration_secs,
            } => {
                msg.kind = LogImpactKind::Pulse;
                msg.torque_nm = Some(torque_nm);
                msg.duration_secs = Some(duration_secs);
            }
            DisturbanceKind::Release { deflection_rad } => {
                msg.kind = LogImpactKind::Release;
                msg.deflection_rad = Some(deflection_rad);
            }
            DisturbanceKind::None => msg.kind = LogImpactKind::None,
        }
        rec.write(self.impact, at_ns, &msg)
    }
}

/// The spring's stiffness input `u` in state `s`: the stiffness itself for the linear spring,
/// the preset for the qbmove's.
pub(super) fn stiffness_input(spring: &SpringModel, s: &JointState) -> f64 {
    match spring {
        SpringModel::Linear(_) => s.stiffness_nm_per_rad,
        SpringModel::Qbmove(_) => s.preset_rad(),
    }
}

/// Records one law's run and reports progress; a `ResponseMeters` observing the same ticks
/// beside it does the measuring.
pub(super) struct DampObserver<'a> {
    pub rec: &'a mut Recorder,
    pub ch: Channels,
    pub spring: SpringModel,
    pub last_cmd_k: Option<f64>,
    pub progress: &'a mut dyn Progress,
    /// The loop's timing statistics, from every observed tick.
    pub timing: LoopStats,
}

impl Observer for DampObserver<'_> {
    type Error = WriteError;

    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), WriteError> {
        let s = tick.states[0];
        let ts = Timestamp::from_ns(tick.t_ns);
        let u = stiffness_input(&self.spring, &s);
        let range = self.spring.input_range();
        let fraction = if range.width() > 0.0 {
            ((u - range.min) / range.width()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let tau = self.spring.torque(s.deflection_rad(), u);
        // Motor velocities and efforts are not measured: left out. The stiffness input's place
        // in its range is not a joint position: it is `stiffness_fraction` in vsa.Stiffness.
        let mut msg = crate::runner::measured_joint_states(tick.t_ns, &s);
        msg.joints[0].effort = Some(-tau);
        self.rec.write(self.ch.joint_states, tick.t_ns, &msg)?;
        let (cmd_k, cmd_r) = match tick.commands.map(|c| c[0]) {
            Some(JointCommand::EquilibriumStiffness {
                equilibrium_rad,
                stiffness_nm_per_rad,
            }) => (Some(stiffness_nm_per_rad), Some(equilibrium_rad)),
            Some(other) => (None, Some(other.equilibrium_rad())),
            None => (None, None),
        };
        self.rec.write(
            self.ch.stiffness,
            tick.t_ns,
            &Stiffness {
                timestamp: ts,
                joint: "shaft".into(),
                commanded_stiffness_nm_per_rad: cmd_k,
                actual_stiffness_nm_per_rad: s.stiffness_nm_per_rad,
                commanded_equilibrium_rad: cmd_r,
                equilibrium_rad: s.equilibrium_rad(),
                deflection_rad: s.deflection_rad(),
                preset_rad: s.preset_rad(),
                stiffness_fraction: fraction,
            },
        )?;
        if let Some(k) = cmd_k {
            // A switch is a change of the commanded stiffness (what the meters count).
            if let Some(last) = self.last_cmd_k
                && last != k
            {
                self.rec.write(
                    self.ch.switches,
                    tick.t_ns,
                    &StiffnessSwitch {
                        timestamp: ts,
                        joint: "shaft".into(),
                        from_nm_per_rad: last,
                        to_nm_per_rad: k,
                        deflection_rad: s.deflection_rad(),
                        velocity_rad_per_sec: s.shaft_rad_per_sec,
                    },
                )?;
            }
            self.last_cmd_k = Some(k);
        }
        self.timing.add(tick);
        self.rec.write(
            self.ch.loop_timing,
            tick.t_ns,
            &crate::runner::loop_timing(tick),
        )?;
        self.progress.tick();
        Ok(())
    }
}
