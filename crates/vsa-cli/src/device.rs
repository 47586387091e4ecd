//! The device factory: one [`Device`] for the simulator, an in-process virtual qbmove bus, or
//! real cubes on a serial port ([`Target`]), so an experiment has one code path for all three.
//!
//! - `sim`: the experiment's own simulator (it knows its plant), behind [`Actuator`] + [`Clock`];
//! - `virtual`: [`vsa_sim::qbmove::serve`] started in this process, the cubes given the
//!   experiment's link ([`DeviceSetup::cube`]) and impact, reached through the real driver over
//!   the pseudo-terminal, in real time: what a run on real cubes does, minus the cubes; with
//!   `clock = "virtual"` ([`BusClock::Virtual`]) the same firmware emulation and driver meet in
//!   this process through [`VirtualTransport`], in virtual time (deterministic, as fast as it
//!   computes; the bytes still take their time on the wire);
//! - `serial`: the driver on a serial port.
//!
//! On the two bus devices every reading is checked against the safety envelope
//! ([`crate::safety`]) before the controller sees it.

use std::time::Duration;

use vsa_core::disturbance::{DisturbanceKind, Impact};
use vsa_core::hal::{Actuator, Clock, ErrorKind, JointCommand, JointLimits, JointState, Reset};
use vsa_core::model::spring::QbmoveSpring;
use vsa_qbmove::actuator::{QbmoveBus, QbmoveBusConfig};
use vsa_qbmove::transport::{Bus, BusConfig, SerialTransport};
use vsa_sim::SimError;
use vsa_sim::qbmove::{ServeConfig, VirtualBusConfig, VirtualBusServer, VirtualTransport};

use crate::config::Invalid;
use crate::config::device::{BusClock, Target};
use crate::config::safety::SafetyConfig;
use crate::safety::{Envelope, EnvelopeViolation};

/// What the bus devices need from the experiment.
#[derive(Clone, Debug)]
pub struct DeviceSetup {
    /// The virtual cubes' link and spring (their impact is set from [`Self::impact`]).
    pub cube: vsa_sim::qbmove::CubePlantConfig,
    /// The impact the virtual bus applies to joint [`Impact::joint`]'s cube, `at_secs` after
    /// the motors are switched on (ignored by the simulator, which has its own, and by serial
    /// devices, which cannot apply one).
    pub impact: Impact,
    /// The driver's spring model.
    pub spring: QbmoveSpring,
    /// The control period (the driver fits its deadlines to it).
    pub period: Duration,
    /// The safety envelope.
    pub safety: SafetyConfig,
}

impl DeviceSetup {
    /// A setup with the qbmove's default cube, no impact, the given period and safety.
    pub fn new(period: Duration, safety: SafetyConfig) -> Self {
        Self {
            cube: vsa_sim::qbmove::CubePlantConfig::default(),
            impact: Impact::NONE,
            spring: QbmoveSpring::PAPER_EQ_87,
            period,
            safety,
        }
    }
}

/// An impact a device applied: on which joint, when (s on the run's clock, i.e. since the motors
/// were switched on), and what.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AppliedImpact {
    /// The joint (0-based).
    pub joint: usize,
    /// When (s since the run's start).
    pub at_secs: f64,
    /// What.
    pub kind: DisturbanceKind,
}

enum Inner<S> {
    Sim(S),
    Bus {
        cubes: Box<QbmoveBus<SerialTransport>>,
        /// The in-process virtual bus (`virtual`), kept running while the device lives.
        server: Option<VirtualBusServer>,
    },
    /// The virtual bus in virtual time.
    VirtualTime(Box<QbmoveBus<VirtualTransport>>),
}

/// A device from [`open`]: the simulator `S`, or cubes on a (virtual or real) bus.
pub struct Device<S> {
    inner: Inner<S>,
    target: Target,
    envelope: Option<Envelope>,
    sim_impact: Impact,
}

/// Why a device could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The simulator refused the configuration.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The virtual bus could not be started.
    #[error("starting the virtual qbmove bus: {0}")]
    Serve(#[from] vsa_sim::qbmove::ServeError),
    /// The bus could not be opened or the cubes connected.
    #[error(transparent)]
    Bus(#[from] vsa_qbmove::error::Error),
    /// A configuration value (e.g. the safety envelope for this many joints).
    #[error(transparent)]
    Config(#[from] Invalid),
}

/// The error of a [`Device`]: the simulator's, the bus's, or a reading outside the envelope.
#[derive(Debug, thiserror::Error)]
pub enum DeviceError<E> {
    /// The simulator's.
    #[error(transparent)]
    Sim(E),
    /// The qbmove bus's.
    #[error(transparent)]
    Bus(#[from] vsa_qbmove::error::Error),
    /// A reading outside the safety envelope.
    #[error(transparent)]
    Envelope(#[from] EnvelopeViolation),
}

impl<E: vsa_core::hal::Error> vsa_core::hal::Error for DeviceError<E> {
    fn kind(&self) -> ErrorKind {
        match self {
            DeviceError::Sim(e) => e.kind(),
            DeviceError::Bus(e) => vsa_core::hal::Error::kind(e),
            DeviceError::Envelope(e) => e.kind(),
        }
    }
}

/// Open `target`: `simulator` builds the simulator for `sim` (it is not called otherwise); a
/// virtual bus is started with `setup`'s cubes; a serial bus is opened and its cubes connected.
/// The safety envelope is checked for the number of cubes before anything is opened.
pub fn open<S, F>(
    target: &Target,
    simulator: F,
    setup: &DeviceSetup,
) -> Result<Device<S>, OpenError>
where
    F: FnOnce() -> Result<S, SimError>,
{
    let driver = QbmoveBusConfig {
        spring: setup.spring,
        ..QbmoveBusConfig::default()
    };
    let bus_config = |timeout, retries| BusConfig {
        reply_timeout: timeout,
        max_repeats: retries,
        ..BusConfig::default()
    };
    let connect = |port: &str, ids: &[u8], baud, timeout, retries| {
        let bus = Bus::open_with(port, baud, bus_config(timeout, retries))?;
        let mut cubes = QbmoveBus::connect(bus, ids, driver)?;
        cubes.fit_to_period(setup.period);
        Ok::<_, vsa_qbmove::error::Error>(cubes)
    };
    if !target.ids().is_empty() {
        setup.safety.validate(target.ids().len())?;
    }
    let inner = match target {
        Target::Sim => Inner::Sim(simulator()?),
        Target::Virtual {
            ids,
            baud,
            timeout,
            retries,
            clock: BusClock::Virtual,
        } => {
            let mut config = VirtualBusConfig::with_ids(ids);
            for cube in &mut config.cubes {
                cube.plant = setup.cube;
            }
            config.baud_rate = baud.bits_per_sec();
            if setup.impact.kind != DisturbanceKind::None
                && let Some(&id) = ids.get(setup.impact.joint)
                && let Some(cube) = config.cubes.iter_mut().find(|c| c.id == id)
            {
                cube.plant.impact = Impact {
                    joint: 0,
                    ..setup.impact
                };
            }
            let transport = VirtualTransport::new(&config)
                .map_err(|e| OpenError::Config(Invalid::new("device", "virtual", e.to_string())))?;
            let bus = Bus::with_config(transport, bus_config(*timeout, *retries));
            let mut cubes = QbmoveBus::connect(bus, ids, driver)?;
            cubes.fit_to_period(setup.period);
            Inner::VirtualTime(Box::new(cubes))
        }
        Target::Virtual {
            ids,
            baud,
            timeout,
            retries,
            clock: BusClock::Real,
        } => {
            let mut config = ServeConfig::with_ids(ids);
            for cube in &mut config.bus.cubes {
                cube.plant = setup.cube;
            }
            config.bus.baud_rate = baud.bits_per_sec();
            if setup.impact.kind != DisturbanceKind::None
                && let Some(&id) = ids.get(setup.impact.joint)
            {
                config.set_impact(
                    Some(id),
                    Impact {
                        joint: 0,
                        ..setup.impact
                    },
                )?;
            }
            let server = vsa_sim::qbmove::serve(config)?;
            let cubes = connect(server.path(), ids, *baud, *timeout, *retries)?;
            Inner::Bus {
                cubes: Box::new(cubes),
                server: Some(server),
            }
        }
        Target::Serial { bus, ids } => Inner::Bus {
            cubes: Box::new(connect(&bus.port, ids, bus.baud, bus.timeout, bus.retries)?),
            server: None,
        },
    };
    // The envelope of a bus device, from the limits its cubes reported when they connected.
    fn envelope_of(cubes: &impl Actuator, safety: &SafetyConfig, ids: &[u8]) -> Envelope {
        let limits: Vec<JointLimits> = (0..cubes.joints()).map(|j| cubes.limits(j)).collect();
        Envelope::new(safety, &limits, ids)
    }
    let envelope = match &inner {
        Inner::Sim(_) => None,
        Inner::Bus { cubes, .. } => Some(envelope_of(&**cubes, &setup.safety, target.ids())),
        Inner::VirtualTime(cubes) => Some(envelope_of(&**cubes, &setup.safety, target.ids())),
    };
    Ok(Device {
        inner,
        target: target.clone(),
        envelope,
        sim_impact: setup.impact,
    })
}

impl<S> Device<S> {
    /// What was opened.
    pub fn target(&self) -> &Target {
        &self.target
    }

    /// The log's device of joint `j`: `/sim/joint_<j+1>` or `/qbmove/<id>`.
    pub fn log_device(&self, j: usize) -> vsa_log::topics::Device {
        match self.target.ids().get(j) {
            Some(&id) => vsa_log::topics::Device::Qbmove { id },
            None => vsa_log::topics::Device::sim_joint_index(j),
        }
    }

    /// The safety envelope checked on each reading (bus devices only).
    pub fn envelope(&self) -> Option<&Envelope> {
        self.envelope.as_ref()
    }

    /// Whether this device can tell which impacts it applied (the simulator and the virtual bus;
    /// real cubes cannot).
    pub fn knows_impacts(&self) -> bool {
        !matches!(self.target, Target::Serial { .. })
    }

    /// The impacts applied so far, on the run's clock (`now_secs` is the device clock's reading,
    /// for the simulator, whose impact is applied when its time passes `at_secs`). Empty on a
    /// serial device ([`Self::knows_impacts`]).
    pub fn applied_impacts(&self, now_secs: f64) -> Vec<AppliedImpact> {
        match &self.inner {
            Inner::Sim(_) => {
                let i = self.sim_impact;
                if i.kind != DisturbanceKind::None && now_secs + 0.5e-9 >= i.at_secs {
                    vec![AppliedImpact {
                        joint: i.joint,
                        at_secs: i.at_secs,
                        kind: i.kind,
                    }]
                } else {
                    Vec::new()
                }
            }
            Inner::Bus {
                server: Some(server),
                ..
            } => self.on_joints(server.applied_impacts()),
            Inner::Bus { server: None, .. } => Vec::new(),
            Inner::VirtualTime(cubes) => {
                self.on_joints(cubes.bus().transport().bus().applied_impacts())
            }
        }
    }

    /// The virtual cubes' impacts on the run's joints (by cube ID), timed from the activation.
    fn on_joints(&self, applied: Vec<vsa_sim::qbmove::AppliedImpact>) -> Vec<AppliedImpact> {
        applied
            .into_iter()
            .filter_map(|a| {
                let joint = self.target.ids().iter().position(|&id| id == a.id)?;
                Some(AppliedImpact {
                    joint,
                    at_secs: a.since_activation_secs,
                    kind: a.impact.kind,
                })
            })
            .collect()
    }

    /// Whether this device is a qbmove bus (virtual or real): its reads can fail now and then
    /// (a late or corrupted reply) without the cube being gone.
    pub fn is_bus(&self) -> bool {
        !matches!(self.inner, Inner::Sim(_))
    }

    /// The simulator, if this is one.
    pub fn simulator(&self) -> Option<&S> {
        match &self.inner {
            Inner::Sim(s) => Some(s),
            Inner::Bus { .. } | Inner::VirtualTime(_) => None,
        }
    }

    /// The in-process virtual bus, if this is one (to inspect its cubes, e.g. whether their
    /// motors are on).
    pub fn virtual_bus(&self) -> Option<&VirtualBusServer> {
        match &self.inner {
            Inner::Bus { server, .. } => server.as_ref(),
            Inner::Sim(_) | Inner::VirtualTime(_) => None,
        }
    }

    /// The qbmove bus on a serial port (real cubes, or the virtual bus in real time), if this
    /// is one.
    pub fn cubes(&self) -> Option<&QbmoveBus<SerialTransport>> {
        match &self.inner {
            Inner::Bus { cubes, .. } => Some(cubes),
            Inner::Sim(_) | Inner::VirtualTime(_) => None,
        }
    }

    /// The virtual bus in virtual time, if this is one.
    pub fn virtual_time_bus(&self) -> Option<&QbmoveBus<VirtualTransport>> {
        match &self.inner {
            Inner::VirtualTime(cubes) => Some(cubes),
            Inner::Sim(_) | Inner::Bus { .. } => None,
        }
    }
}

impl<S: Actuator> Actuator for Device<S> {
    type Error = DeviceError<S::Error>;

    fn joints(&self) -> usize {
        match &self.inner {
            Inner::Sim(s) => s.joints(),
            Inner::Bus { cubes, .. } => cubes.joints(),
            Inner::VirtualTime(cubes) => cubes.joints(),
        }
    }

    fn limits(&self, joint: usize) -> JointLimits {
        match &self.inner {
            Inner::Sim(s) => s.limits(joint),
            Inner::Bus { cubes, .. } => cubes.limits(joint),
            Inner::VirtualTime(cubes) => cubes.limits(joint),
        }
    }

    fn set_enabled(&mut self, on: bool) -> Result<(), Self::Error> {
        match &mut self.inner {
            Inner::Sim(s) => s.set_enabled(on).map_err(DeviceError::Sim),
            Inner::Bus { cubes, .. } => {
                // Switching on and off are idempotent and happen once per run: a reply lost to
                // a stall of the port (a transient kind; at the end of a run the deadline is
                // still the control period's) is tried again, twice at most, rather than losing
                // the run or reporting motors that are off as a failure (the driver tries every
                // cube each time).
                let mut attempt = 0;
                loop {
                    match cubes.set_enabled(on) {
                        Err(e)
                            if attempt < 2
                                && matches!(
                                    vsa_core::hal::Error::kind(&e),
                                    ErrorKind::Timeout | ErrorKind::Protocol
                                ) =>
                        {
                            attempt += 1;
                        }
                        other => return Ok(other?),
                    }
                }
            }
            // In virtual time a reply is late only if the virtual wire makes it so: no retry.
            Inner::VirtualTime(cubes) => Ok(cubes.set_enabled(on)?),
        }
    }

    fn read(&mut self, out: &mut [JointState]) -> Result<(), Self::Error> {
        match &mut self.inner {
            Inner::Sim(s) => s.read(out).map_err(DeviceError::Sim)?,
            Inner::Bus { cubes, .. } => cubes.read(out)?,
            Inner::VirtualTime(cubes) => cubes.read(out)?,
        }
        if let Some(env) = self.envelope.as_mut() {
            env.check(out)?;
        }
        Ok(())
    }

    fn command(&mut self, cmds: &[JointCommand]) -> Result<(), Self::Error> {
        match &mut self.inner {
            Inner::Sim(s) => s.command(cmds).map_err(DeviceError::Sim),
            Inner::Bus { cubes, .. } => Ok(cubes.command(cmds)?),
            Inner::VirtualTime(cubes) => Ok(cubes.command(cmds)?),
        }
    }
}

/// Trials (ILC): the simulator restores its initial state; a bus drives every cube home
/// within its limits and waits until it settles ([`vsa_qbmove::home`]). The safety envelope
/// starts afresh, so a speed limit exceeded before the reset does not count after it.
impl<S: Reset> Reset for Device<S> {
    fn reset(&mut self) -> Result<(), Self::Error> {
        match &mut self.inner {
            Inner::Sim(s) => s.reset().map_err(DeviceError::Sim)?,
            Inner::Bus { cubes, .. } => cubes.reset()?,
            Inner::VirtualTime(cubes) => cubes.reset()?,
        }
        if let Some(env) = self.envelope.as_mut() {
            env.restart();
        }
        Ok(())
    }
}

impl<S: Clock> Clock for Device<S> {
    fn now_ns(&self) -> u64 {
        match &self.inner {
            Inner::Sim(s) => s.now_ns(),
            Inner::Bus { cubes, .. } => cubes.now_ns(),
            Inner::VirtualTime(cubes) => cubes.now_ns(),
        }
    }

    fn wait_until_ns(&mut self, deadline_ns: u64) {
        match &mut self.inner {
            Inner::Sim(s) => s.wait_until_ns(deadline_ns),
            Inner::Bus { cubes, .. } => cubes.wait_until_ns(deadline_ns),
            Inner::VirtualTime(cubes) => cubes.wait_until_ns(deadline_ns),
        }
    }
}
