//! The experiment runner: one loop for every device, generic over
//! [`Actuator`] + [`Clock`](vsa_core::hal::Clock).
//!
//! Per tick `k` (period `T`, `k = 0 … n` with `n = duration / T`):
//! wait until `t_k = k·T` → read every joint → step each joint's controller → command every
//! joint → hand the tick to the [`Observer`] (the recorder, the summaries). The last tick
//! (`k = n`) only reads and observes, so a run of `n` periods yields `n + 1` samples and
//! `n` commands.
//!
//! The motors are switched on before the first tick and off after the last, **also** when the
//! device fails midway or the run is interrupted (the `stop` flag, set by Ctrl-C). A device
//! error does not lose what was observed: the run ends with [`StopReason::Failed`] and the
//! caller still finalizes its log. Observer errors (e.g. a full disk) end the run the same way
//! and are returned as `Err` after the motors are off.

use std::sync::atomic::{AtomicBool, Ordering};

use vsa_core::control::JointController;
use vsa_core::hal::{Actuator, Clock, Error as _, ErrorKind, JointCommand, JointState};

/// Timing of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunSpec {
    /// Control period (ns).
    pub period_ns: u64,
    /// Run length (ns), a whole number of periods.
    pub duration_ns: u64,
    /// Reads that may fail in a row with a transient kind ([`ErrorKind::Timeout`],
    /// [`ErrorKind::Protocol`]: a late or corrupted reply on a bus) before the run fails; such a
    /// tick is skipped (no command, the previous one holds) and counted in
    /// [`RunOutcome::missed`]. 0 (the default for simulators): the first error ends the run.
    /// Any other kind of error always ends it.
    pub tolerated_read_errors: u32,
}

impl RunSpec {
    /// Number of control periods `n`.
    pub fn periods(&self) -> u64 {
        self.duration_ns / self.period_ns.max(1)
    }
}

/// One tick as the observer sees it.
#[derive(Debug)]
pub struct Tick<'a> {
    /// Tick index `k` (0-based).
    pub index: u64,
    /// Scheduled time `k·T` (ns since the run's start).
    pub t_ns: u64,
    /// Every joint's state read this tick.
    pub states: &'a [JointState],
    /// The commands sent this tick (`None` on the final, read-only tick).
    pub commands: Option<&'a [JointCommand]>,
}

/// Receives every tick. The recorder and the summaries are observers.
pub trait Observer {
    /// What can go wrong while observing (I/O).
    type Error;
    /// Called once per tick, after the commands were sent.
    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), Self::Error>;
}

/// Why a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum StopReason {
    /// All periods ran.
    Completed,
    /// The stop flag was set (Ctrl-C).
    Interrupted,
    /// The device failed.
    Failed {
        /// When (ns since the run's start).
        t_ns: u64,
        /// The error's kind.
        kind: ErrorKind,
        /// The error's message.
        message: String,
    },
}

/// What a run did.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutcome {
    /// Ticks observed.
    pub ticks: u64,
    /// Why it ended.
    pub stop: StopReason,
    /// Ticks that finished after the next tick's deadline (a real-time miss; always 0 on a
    /// simulator, whose clock only moves when the runner waits).
    pub overruns: u64,
    /// Ticks skipped because a read failed transiently (see [`RunSpec::tolerated_read_errors`]).
    pub missed: u64,
}

impl RunOutcome {
    /// Whether every period ran.
    pub fn completed(&self) -> bool {
        self.stop == StopReason::Completed
    }
}

/// Run `controllers` (one per joint) on `device` for `spec`. See the [module docs](self).
pub fn run<D, C, O>(
    device: &mut D,
    controllers: &mut [C],
    spec: &RunSpec,
    stop: &AtomicBool,
    observer: &mut O,
) -> Result<RunOutcome, O::Error>
where
    D: Actuator + Clock,
    C: JointController,
    O: Observer,
{
    let n = device.joints();
    let failed = |t_ns: u64, kind: ErrorKind, message: String| RunOutcome {
        ticks: 0,
        stop: StopReason::Failed {
            t_ns,
            kind,
            message,
        },
        overruns: 0,
        missed: 0,
    };
    if controllers.len() != n {
        return Ok(failed(
            0,
            ErrorKind::Unsupported,
            format!("{} controllers for {n} joints", controllers.len()),
        ));
    }
    for c in controllers.iter_mut() {
        c.reset();
    }
    let mut states = vec![JointState::default(); n];
    let mut cmds = vec![
        JointCommand::EquilibriumStiffness {
            equilibrium_rad: 0.0,
            stiffness_nm_per_rad: 0.0
        };
        n
    ];
    if let Err(e) = device.set_enabled(true) {
        return Ok(failed(0, e.kind(), e.to_string()));
    }
    let start_ns = device.now_ns();
    let periods = spec.periods();
    let mut outcome = RunOutcome {
        ticks: 0,
        stop: StopReason::Completed,
        overruns: 0,
        missed: 0,
    };
    let mut failed_in_a_row = 0u32;
    let mut result = Ok(());
    for k in 0..=periods {
        if stop.load(Ordering::Relaxed) {
            outcome.stop = StopReason::Interrupted;
            break;
        }
        let t_ns = k * spec.period_ns;
        device.wait_until_ns(start_ns + t_ns);
        if let Err(e) = device.read(&mut states) {
            let transient = matches!(e.kind(), ErrorKind::Timeout | ErrorKind::Protocol);
            if transient && failed_in_a_row < spec.tolerated_read_errors {
                failed_in_a_row += 1;
                outcome.missed += 1;
                continue;
            }
            outcome.stop = StopReason::Failed {
                t_ns,
                kind: e.kind(),
                message: e.to_string(),
            };
            break;
        }
        failed_in_a_row = 0;
        let last = k == periods;
        if !last {
            let t_secs = t_ns as f64 * 1e-9;
            for ((c, s), cmd) in controllers.iter_mut().zip(&states).zip(cmds.iter_mut()) {
                *cmd = c.step(t_secs, s);
            }
            if let Err(e) = device.command(&cmds) {
                outcome.stop = StopReason::Failed {
                    t_ns,
                    kind: e.kind(),
                    message: e.to_string(),
                };
                break;
            }
        }
        let tick = Tick {
            index: k,
            t_ns,
            states: &states,
            commands: if last { None } else { Some(&cmds) },
        };
        if let Err(e) = observer.on_tick(&tick) {
            result = Err(e);
            break;
        }
        outcome.ticks += 1;
        if !last && device.now_ns() > start_ns + t_ns + spec.period_ns {
            outcome.overruns += 1;
        }
    }
    // Motors off whatever happened; a failure to switch off is reported if nothing else was.
    if let Err(e) = device.set_enabled(false)
        && outcome.stop == StopReason::Completed
    {
        outcome.stop = StopReason::Failed {
            t_ns: device.now_ns().saturating_sub(start_ns),
            kind: e.kind(),
            message: format!("switching the motors off: {e}"),
        };
    }
    result.map(|()| outcome)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vsa_core::control::damping::DampingLaw;
    use vsa_core::disturbance::Impact;
    use vsa_core::model::joint::JointPlant;
    use vsa_sim::{Sim, SimConfig};

    struct Count(u64, u64);
    impl Observer for Count {
        type Error = ();
        fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), ()> {
            self.0 += 1;
            if tick.commands.is_some() {
                self.1 += 1;
            }
            Ok(())
        }
    }

    fn sim() -> Sim<JointPlant<vsa_core::model::spring::LinearSpring>> {
        let plant = JointPlant::paper_2_4_1();
        Sim::joint(plant, SimConfig::default(), Impact::PAPER_IMPULSE).expect("valid")
    }

    /// 1 kHz for `duration_ns`, the first read error ends the run.
    fn spec_1khz(duration_ns: u64) -> RunSpec {
        RunSpec {
            period_ns: 1_000_000,
            duration_ns,
            tolerated_read_errors: 0,
        }
    }

    #[test]
    fn n_periods_give_n_plus_one_samples_and_leave_the_motors_off() {
        let mut dev = sim();
        let mut law = [DampingLaw::new(0.3, 1.0, 0.0).expect("valid")];
        let spec = spec_1khz(100_000_000);
        let mut obs = Count(0, 0);
        let out = run(&mut dev, &mut law, &spec, &AtomicBool::new(false), &mut obs).expect("ok");
        assert!(out.completed());
        assert_eq!((obs.0, obs.1), (101, 100));
        assert!(!dev.is_enabled());
        assert_eq!(dev.now_ns(), 100_000_000);
    }

    #[test]
    fn a_stop_flag_ends_the_run_as_interrupted() {
        let mut dev = sim();
        let mut law = [DampingLaw::new(0.3, 1.0, 0.0).expect("valid")];
        let spec = spec_1khz(100_000_000);
        let out = run(
            &mut dev,
            &mut law,
            &spec,
            &AtomicBool::new(true),
            &mut Count(0, 0),
        )
        .expect("ok");
        assert_eq!(out.stop, StopReason::Interrupted);
        assert!(!dev.is_enabled());
    }

    #[test]
    fn a_refused_command_fails_the_run_with_its_kind() {
        let mut dev = sim();
        // k_max above the plant's range: the device refuses the first stiff command.
        let mut law = [DampingLaw::new(0.3, 2.0, 0.0).expect("valid")];
        let spec = spec_1khz(1_000_000_000);
        let mut obs = Count(0, 0);
        let out = run(&mut dev, &mut law, &spec, &AtomicBool::new(false), &mut obs).expect("ok");
        match out.stop {
            StopReason::Failed { kind, t_ns, .. } => {
                assert_eq!(kind, ErrorKind::Limit);
                assert!(t_ns > 200_000_000, "fails after the impact, at {t_ns}");
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(obs.0, out.ticks);
        assert!(!dev.is_enabled());
    }
}
