//! Hardware abstraction: what a simulated plant, the qbmove serial driver and a firmware loop
//! all implement, so that one runner drives any of them.
//!
//! # The two traits
//! - [`Actuator`]: a set of joints (one or more VSAs) that can be read and commanded. One call
//!   reads every joint, one call commands every joint: a bus of three qbmoves answers
//!   [`Actuator::read`] with three [`JointState`]s.
//! - [`Clock`]: where time comes from. Real hardware blocks until a deadline on a monotonic
//!   clock; a simulator *advances its plant* to the deadline (its clock is stepped, never read
//!   from the wall). A runner is generic over `D: Actuator + Clock`, so the same loop runs on a
//!   simulator, on real cubes and on a microcontroller.
//!
//! # The loop every runner follows
//! ```text
//! set_enabled(true); start = now_ns()
//! for k in 0.. { wait_until_ns(start + k·period); read(&mut states);
//!                cmds = controller(k·period, &states); command(&cmds) }
//! set_enabled(false)
//! ```
//! Tick `k` is due at `start + k·period` (a deadline schedule: a late tick does not shift the
//! ones after it); [`crate::run`] is that loop.
//! A command holds until the next one (zero-order hold).
//!
//! # Conventions
//! - Units are SI; the unit is in every field name. Time is `u64` nanoseconds.
//! - Motor naming follows qbrobotics: `motor_1`, `motor_2`, `shaft`. The equilibrium (motor-side
//!   position the spring pulls the shaft towards) is `r = (m1 + m2)/2` and the preset is
//!   `d = (m1 - m2)/2`, so `m1 = r + d`, `m2 = r - d`.
//! - The stiffness a device reports or accepts is `σ = ∂τ_e/∂q` at the shaft, in N m/rad, where
//!   `τ_e` is the spring's *restoring* torque (see [`crate::model::spring`]).
//! - Implementations never move hardware outside its [`JointLimits`]: a command outside them is
//!   refused with an error of kind [`ErrorKind::Limit`] (or clamped, where the implementation
//!   documents that it clamps), never sent.

/// What went wrong, in a form generic code can react to.
///
/// Each implementation keeps its own rich error type and maps it to a kind, as embedded-hal does.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// A device did not answer within its deadline.
    Timeout,
    /// A reply was malformed, had a bad checksum, or answered another request.
    Protocol,
    /// A command or configuration was outside the device's limits; nothing was sent.
    Limit,
    /// The device or port went away.
    Disconnected,
    /// The device cannot do what was asked (e.g. a motor-angle command to an ideal VSA model).
    Unsupported,
    /// A simulated plant's state stopped being finite (diverged).
    Diverged,
    /// Anything else.
    Other,
}

impl ErrorKind {
    /// A short lower-case name, stable for logs and JSON.
    pub const fn as_str(self) -> &'static str {
        match self {
            ErrorKind::Timeout => "timeout",
            ErrorKind::Protocol => "protocol",
            ErrorKind::Limit => "limit",
            ErrorKind::Disconnected => "disconnected",
            ErrorKind::Unsupported => "unsupported",
            ErrorKind::Diverged => "diverged",
            ErrorKind::Other => "other",
        }
    }
}

/// The error type of an [`Actuator`]: any `core::error::Error` that can tell its [`ErrorKind`].
pub trait Error: core::error::Error {
    /// The generic kind of this error.
    fn kind(&self) -> ErrorKind;
}

/// A closed interval `[min, max]` of an SI quantity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower bound (inclusive).
    pub min: f64,
    /// Upper bound (inclusive).
    pub max: f64,
}

impl Interval {
    /// `[min, max]`.
    pub const fn new(min: f64, max: f64) -> Self {
        Self { min, max }
    }
    /// Whether `x` lies in the interval (NaN never does).
    pub fn contains(&self, x: f64) -> bool {
        x >= self.min && x <= self.max
    }
    /// `x` clamped into the interval (NaN stays NaN).
    pub fn clamp(&self, x: f64) -> f64 {
        if x < self.min {
            self.min
        } else if x > self.max {
            self.max
        } else {
            x
        }
    }
    /// `max - min`.
    pub fn width(&self) -> f64 {
        self.max - self.min
    }
    /// The midpoint.
    pub fn mid(&self) -> f64 {
        0.5 * (self.min + self.max)
    }
}

/// What one joint can do. Commands outside these are refused (or clamped, where documented).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Range of each motor angle (rad).
    pub motor_rad: Interval,
    /// Range of the equilibrium `r = (m1 + m2)/2` (rad).
    pub equilibrium_rad: Interval,
    /// Range of the preset `d = (m1 - m2)/2` (rad); `[0, 0]` for a device without a preset
    /// (an ideal VSA model commanded in stiffness directly).
    pub preset_rad: Interval,
    /// Range of the stiffness at zero deflection the joint can be set to (N m/rad).
    pub stiffness_nm_per_rad: Interval,
    /// Time the stiffness actuation needs to go from minimum to maximum (s); 0 for an ideal,
    /// instantaneous one. The qbmove needs about 0.1 s (D3.2.2 §2.4.2).
    pub stiffness_change_time_secs: f64,
}

/// One joint's measured state at one instant.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct JointState {
    /// When the state was measured (ns, on the device's [`Clock`]).
    pub stamp_ns: u64,
    /// Link (output shaft) angle `q` (rad).
    pub shaft_rad: f64,
    /// Link angular velocity `q̇` (rad/s); measured, or estimated by the implementation.
    pub shaft_rad_per_sec: f64,
    /// Motor 1 angle (rad).
    pub motor_1_rad: f64,
    /// Motor 2 angle (rad).
    pub motor_2_rad: f64,
    /// Motor currents (A); 0 where not measured.
    pub currents_a: [f64; 2],
    /// The stiffness `∂τ_e/∂q` at the current deflection (N m/rad), where the implementation
    /// knows it (a simulator does; a real cube reports its model's value); NaN when unknown.
    pub stiffness_nm_per_rad: f64,
}

impl JointState {
    /// The equilibrium `r = (m1 + m2)/2` (rad).
    pub fn equilibrium_rad(&self) -> f64 {
        0.5 * (self.motor_1_rad + self.motor_2_rad)
    }
    /// The preset `d = (m1 - m2)/2` (rad).
    pub fn preset_rad(&self) -> f64 {
        0.5 * (self.motor_1_rad - self.motor_2_rad)
    }
    /// The spring deflection `q - r` (rad).
    pub fn deflection_rad(&self) -> f64 {
        self.shaft_rad - self.equilibrium_rad()
    }
}

/// A command to one joint; it holds until the next one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointCommand {
    /// Both motor angles directly (rad).
    Motors {
        /// Motor 1 angle (rad).
        motor_1_rad: f64,
        /// Motor 2 angle (rad).
        motor_2_rad: f64,
    },
    /// Equilibrium and preset (rad): `m1 = r + d`, `m2 = r - d`.
    EquilibriumPreset {
        /// Equilibrium `r` (rad).
        equilibrium_rad: f64,
        /// Preset `d` (rad).
        preset_rad: f64,
    },
    /// Equilibrium (rad) and the stiffness at zero deflection (N m/rad). An ideal VSA model
    /// takes it directly; a qbmove converts it to a preset through its spring model.
    EquilibriumStiffness {
        /// Equilibrium `r` (rad).
        equilibrium_rad: f64,
        /// Stiffness `∂τ_e/∂q` at zero deflection (N m/rad).
        stiffness_nm_per_rad: f64,
    },
}

impl JointCommand {
    /// The commanded equilibrium `r` (rad).
    pub fn equilibrium_rad(&self) -> f64 {
        match *self {
            JointCommand::Motors {
                motor_1_rad,
                motor_2_rad,
            } => 0.5 * (motor_1_rad + motor_2_rad),
            JointCommand::EquilibriumPreset {
                equilibrium_rad, ..
            }
            | JointCommand::EquilibriumStiffness {
                equilibrium_rad, ..
            } => equilibrium_rad,
        }
    }
}

/// A set of joints that can be enabled, read and commanded. See the [module docs](self).
pub trait Actuator {
    /// The implementation's error, which can tell its [`ErrorKind`].
    type Error: Error;

    /// How many joints [`read`](Self::read) fills and [`command`](Self::command) takes.
    fn joints(&self) -> usize;

    /// The limits of joint `joint` (0-based). Panics if `joint >= self.joints()`.
    fn limits(&self, joint: usize) -> JointLimits;

    /// Switch the motors on or off. Off must be safe to call at any time, repeatedly.
    fn set_enabled(&mut self, on: bool) -> Result<(), Self::Error>;

    /// Read every joint's state into `out` (`out.len()` must equal [`joints`](Self::joints)).
    fn read(&mut self, out: &mut [JointState]) -> Result<(), Self::Error>;

    /// Command every joint (`cmds.len()` must equal [`joints`](Self::joints)). A command outside
    /// the limits is refused with [`ErrorKind::Limit`] and nothing is sent.
    fn command(&mut self, cmds: &[JointCommand]) -> Result<(), Self::Error>;
}

/// A monotonic clock in nanoseconds. Hardware blocks until the deadline; a simulator advances
/// its plant to it.
pub trait Clock {
    /// Now (ns since the clock's own origin).
    fn now_ns(&self) -> u64;
    /// Return at (or, on hardware, as soon as possible after) `deadline_ns`. A deadline in the
    /// past returns at once. A simulator integrates its plant up to `deadline_ns` here.
    fn wait_until_ns(&mut self, deadline_ns: u64);
}

/// Trials: put a device back where a run starts, so that a learning law (ILC) can repeat it.
///
/// A plant-backed device ([`crate::device::PlantDevice`]) restores its initial state exactly;
/// a bus of real cubes drives every joint home within its limits and waits until it settles.
pub trait Reset: Actuator {
    /// Return to the initial state, motors off. Errors are the device's own.
    fn reset(&mut self) -> Result<(), Self::Error>;
}
