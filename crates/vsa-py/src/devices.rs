//! Bindings of devices and the Python controller.
//!
//! - [`Device`]: one Python interface (`read()`, `command(...)`, `activate()`, `deactivate()`,
//!   `wait_until_ns()`, `close()`, a context manager that switches the motors off) over the
//!   device factory of vsa-cli ([`vsa_cli::device::open`]), the code path `vsa damp` and `vsa
//!   run` take: [`Sim`] (the simulated 1-DoF joint of D3.2.2 §2.4.1, `[device] kind = "sim"`) and
//!   [`QbmoveBus`] (cubes on a serial port or a pty, `kind = "serial"`; or the in-process virtual
//!   bus, `kind = "virtual"`, in real or virtual time).
//! - [`VirtualQbmoveServer`]: virtual cubes served on a pseudo-terminal (`vsa serve`).
//! - [`run_controller`]: a Python controller stepped by the core's tick loop
//!   ([`vsa_core::run::run`]) on any of these devices, its ticks logged through vsa-log.

use std::fmt;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use vsa_cli::config::device::{BusClock, DeviceConfig, DeviceKind, Ids, Target};
use vsa_cli::config::safety::SafetyConfig;
use vsa_cli::device::{DeviceError, DeviceSetup, OpenError};
use vsa_core::control::Controller;
use vsa_core::disturbance::Impact;
use vsa_core::hal::{Actuator, Clock, Error as _, Interval, JointCommand, JointLimits, JointState};
use vsa_core::model::actuation::Actuation;
use vsa_core::model::joint::{JointParams, JointPlant};
use vsa_core::model::spring::{LinearSpring, QbmoveSpring, Spring, SpringModel};
use vsa_core::run::{DeviceOp, Observer, RunError, RunSpec, StopReason, Tick};
use vsa_log::topics::{self, JOINT_STATES, STIFFNESS};
use vsa_log::{Channel, JointStates, LoopTiming, Recorder, Stiffness, Timestamp, WriteError};
use vsa_sim::qbmove::{ServeConfig, VirtualBusServer};
use vsa_sim::{Sim as SimPlant, SimConfig, SimError};

use crate::errors::{self, Kind};

/// The simulator behind [`Sim`] (the one `vsa damp` runs on).
type SimT = SimPlant<JointPlant<SpringModel>>;
/// Every device: the factory's.
type Dev = vsa_cli::device::Device<SimT>;

/// Where a device is.
enum Slot {
    Open(Box<Dev>),
    /// Lent to [`run_controller`]'s loop.
    Busy,
    Closed,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

fn closed_error(what: &str) -> PyErr {
    errors::error(
        Kind::Disconnected,
        None,
        format!("the {what} is closed: open a new one"),
    )
}

fn busy_error(what: &str) -> PyErr {
    errors::error(
        Kind::Other,
        None,
        format!(
            "the {what} is in use by run_controller: a controller must not call the device it \
             runs on (its states come as the step's argument)"
        ),
    )
}

/// A device error as its `vsa` exception (the kind's class; a refused command names its field).
fn device_error(e: &DeviceError<SimError>) -> PyErr {
    errors::error(Kind::from(e.kind()), device_field(e), e.to_string())
}

/// The field a device error names (a simulator's refused command).
fn device_field(e: &DeviceError<SimError>) -> Option<&'static str> {
    match e {
        DeviceError::Sim(SimError::Limit { source, .. } | SimError::Config(source)) => {
            Some(source.field)
        }
        _ => None,
    }
}

fn open_error(e: OpenError) -> PyErr {
    match e {
        OpenError::Sim(SimError::Config(c)) => errors::from_config(c),
        OpenError::Config(i) => errors::config(&i.key, i.to_string()),
        OpenError::Sim(s) => errors::error(Kind::from(s.kind()), None, s.to_string()),
        OpenError::Bus(b) => errors::error(
            Kind::from(vsa_core::hal::Error::kind(&b)),
            None,
            b.to_string(),
        ),
        OpenError::Serve(s) => errors::error(Kind::Other, None, s.to_string()),
    }
}

/// A finite number, or `vsa.ConfigError` naming `field`.
fn finite(field: &str, x: f64) -> PyResult<f64> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(errors::config(
            field,
            format!("{field} = {x} is not finite: must be a finite number"),
        ))
    }
}

/// The fields of a joint state, in the order of `read()`'s dict.
const STATE_FIELDS: [&str; 8] = [
    "shaft_rad",
    "shaft_rad_per_sec",
    "motor_1_rad",
    "motor_2_rad",
    "equilibrium_rad",
    "preset_rad",
    "deflection_rad",
    "stiffness_nm_per_rad",
];

fn state_value(s: &JointState, field: usize) -> f64 {
    match field {
        0 => s.shaft_rad,
        1 => s.shaft_rad_per_sec,
        2 => s.motor_1_rad,
        3 => s.motor_2_rad,
        4 => s.equilibrium_rad(),
        5 => s.preset_rad(),
        6 => s.deflection_rad(),
        _ => s.stiffness_nm_per_rad,
    }
}

/// The states as a dict of `(N,)` arrays (one entry per joint).
fn states_dict<'py>(py: Python<'py>, states: &[JointState]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (f, name) in STATE_FIELDS.iter().enumerate() {
        let v: Vec<f64> = states.iter().map(|s| state_value(s, f)).collect();
        d.set_item(*name, v.into_pyarray(py))?;
    }
    let currents: Vec<Vec<f64>> = states.iter().map(|s| s.currents_a.to_vec()).collect();
    d.set_item("currents_a", PyArray2::from_vec2(py, &currents)?)?;
    let stamps: Vec<u64> = states.iter().map(|s| s.stamp_ns).collect();
    d.set_item("stamp_ns", stamps.into_pyarray(py))?;
    Ok(d)
}

/// The command keys a device takes, one pair at a time.
const COMMAND_KEYS: [&str; 5] = [
    "equilibrium_rad",
    "stiffness_nm_per_rad",
    "preset_rad",
    "motor_1_rad",
    "motor_2_rad",
];

/// One command argument: a number (every joint) or `(N,)` values, all finite.
fn joint_values(field: &str, value: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<f64>> {
    let values: Vec<f64> = if let Ok(x) = value.extract::<f64>() {
        vec![x; n]
    } else {
        let a: PyArrayLike1<'_, f64, AllowTypeChange> = value.extract().map_err(|_| {
            errors::config(
                field,
                format!(
                    "{field} must be a number or a sequence of {n} numbers (one per joint), got \
                     {}",
                    value
                        .get_type()
                        .name()
                        .map(|s| s.to_string())
                        .unwrap_or_default()
                ),
            )
        })?;
        let v = a
            .as_slice()
            .map(<[f64]>::to_vec)
            .unwrap_or_else(|_| a.as_array().to_vec());
        if v.len() != n {
            return Err(errors::config(
                field,
                format!(
                    "{field} has {} values: must have one per joint ({n}), shape ({n},)",
                    v.len()
                ),
            ));
        }
        v
    };
    for (j, &x) in values.iter().enumerate() {
        if !x.is_finite() {
            return Err(errors::config(
                field,
                format!("{field}[{j}] = {x} is not finite: must be a finite number"),
            ));
        }
    }
    Ok(values)
}

fn within(field: &str, j: usize, x: f64, range: Interval) -> PyResult<()> {
    if range.contains(x) {
        Ok(())
    } else {
        Err(errors::error(
            Kind::Limit,
            Some(field),
            format!(
                "{field}[{j}] = {x} is out of range: joint {j}'s limits are [{}, {}]; nothing was \
                 sent",
                range.min, range.max
            ),
        ))
    }
}

/// The commands given by `get` (a key's value, if given), checked against `limits`: one pair of
/// keys (`equilibrium_rad` with `stiffness_nm_per_rad` or `preset_rad`; or `motor_1_rad` with
/// `motor_2_rad`), finite, within each joint's limits.
fn parse_commands<'py>(
    get: impl Fn(&str) -> PyResult<Option<Bound<'py, PyAny>>>,
    limits: &[JointLimits],
) -> PyResult<Vec<JointCommand>> {
    let n = limits.len();
    let mut given: [Option<Vec<f64>>; 5] = Default::default();
    for (k, key) in COMMAND_KEYS.iter().enumerate() {
        if let Some(v) = get(key)?
            && !v.is_none()
        {
            given[k] = Some(joint_values(key, &v, n)?);
        }
    }
    let [r, k, d, m1, m2] = given;
    let pair_error = || {
        errors::config(
            "commands",
            "give one pair: equilibrium_rad with stiffness_nm_per_rad, equilibrium_rad with \
             preset_rad, or motor_1_rad with motor_2_rad (rad, N m/rad)",
        )
    };
    let commands: Vec<JointCommand> = match (r, k, d, m1, m2) {
        (Some(r), Some(k), None, None, None) => {
            for (j, l) in limits.iter().enumerate() {
                within("equilibrium_rad", j, r[j], l.equilibrium_rad)?;
                within("stiffness_nm_per_rad", j, k[j], l.stiffness_nm_per_rad)?;
            }
            (0..n)
                .map(|j| JointCommand::EquilibriumStiffness {
                    equilibrium_rad: r[j],
                    stiffness_nm_per_rad: k[j],
                })
                .collect()
        }
        (Some(r), None, Some(d), None, None) => {
            for (j, l) in limits.iter().enumerate() {
                within("equilibrium_rad", j, r[j], l.equilibrium_rad)?;
                within("preset_rad", j, d[j], l.preset_rad)?;
            }
            (0..n)
                .map(|j| JointCommand::EquilibriumPreset {
                    equilibrium_rad: r[j],
                    preset_rad: d[j],
                })
                .collect()
        }
        (None, None, None, Some(a), Some(b)) => {
            for (j, l) in limits.iter().enumerate() {
                within("motor_1_rad", j, a[j], l.motor_rad)?;
                within("motor_2_rad", j, b[j], l.motor_rad)?;
                within("equilibrium_rad", j, 0.5 * (a[j] + b[j]), l.equilibrium_rad)?;
            }
            (0..n)
                .map(|j| JointCommand::Motors {
                    motor_1_rad: a[j],
                    motor_2_rad: b[j],
                })
                .collect()
        }
        _ => return Err(pair_error()),
    };
    Ok(commands)
}

/// A device: the simulator or qbmove cubes on a bus, one interface (the base class of
/// :class:`Sim` and :class:`QbmoveBus`; not built directly).
///
/// Every method but ``close`` raises :class:`DisconnectedError` once the device is closed.
/// States come as a dict of float64 arrays of shape ``(N,)``, one entry per joint (SI units):
/// ``shaft_rad`` (link angle q), ``shaft_rad_per_sec`` (q̇), ``motor_1_rad``, ``motor_2_rad``,
/// ``equilibrium_rad`` (r = (m1 + m2)/2), ``preset_rad`` (d = (m1 − m2)/2), ``deflection_rad``
/// (q − r), ``stiffness_nm_per_rad`` (∂τ_e/∂q at the current deflection; NaN where unknown),
/// ``currents_a`` (shape ``(N, 2)``, 0 where not measured) and ``stamp_ns`` (uint64, the
/// device clock's time of the reading).
///
/// A context manager: leaving the ``with`` block switches the motors off and closes the device,
/// also when the block raised.
#[pyclass(subclass, module = "vsa._vsa")]
pub struct Device {
    slot: Mutex<Slot>,
    what: &'static str,
}

impl Device {
    fn new(dev: Dev, what: &'static str) -> Self {
        Self {
            slot: Mutex::new(Slot::Open(Box::new(dev))),
            what,
        }
    }

    /// `f` on the open device. The GIL is released before the device's lock is taken, and no
    /// Python object is touched while it is held (errors become exceptions after), so threads
    /// sharing a device never deadlock on the GIL and the lock.
    fn with<R: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut Dev) -> Result<R, DevErr> + Send,
    ) -> PyResult<R> {
        py.detach(|| match &mut *lock(&self.slot) {
            Slot::Open(dev) => f(dev).map_err(Fail::Device),
            Slot::Busy => Err(Fail::Busy),
            Slot::Closed => Err(Fail::Closed),
        })
        .map_err(|e| self.fail(e))
    }

    fn fail(&self, e: Fail) -> PyErr {
        match e {
            Fail::Device(e) => device_error(&e),
            Fail::Busy => busy_error(self.what),
            Fail::Closed => closed_error(self.what),
        }
    }

    fn take(&self, py: Python<'_>) -> PyResult<Box<Dev>> {
        py.detach(|| {
            let mut slot = lock(&self.slot);
            match std::mem::replace(&mut *slot, Slot::Busy) {
                Slot::Open(dev) => Ok(dev),
                other => {
                    let e = match other {
                        Slot::Busy => Fail::Busy,
                        _ => Fail::Closed,
                    };
                    *slot = other;
                    Err(e)
                }
            }
        })
        .map_err(|e| self.fail(e))
    }

    fn put_back(&self, py: Python<'_>, dev: Box<Dev>) {
        py.detach(|| *lock(&self.slot) = Slot::Open(dev));
    }
}

/// A device's error type.
type DevErr = DeviceError<SimError>;

/// Why a call on a device failed (made an exception once the device's lock is released).
enum Fail {
    Device(DevErr),
    Busy,
    Closed,
}

fn limits_of(dev: &Dev) -> Vec<JointLimits> {
    (0..dev.joints()).map(|j| dev.limits(j)).collect()
}

fn is_enabled(dev: &Dev) -> bool {
    if let Some(s) = dev.simulator() {
        s.is_enabled()
    } else if let Some(c) = dev.cubes() {
        c.is_enabled()
    } else {
        dev.virtual_time_bus().is_some_and(|c| c.is_enabled())
    }
}

#[pymethods]
impl Device {
    /// Number of joints N (one per cube on a bus).
    #[getter]
    fn joints(&self, py: Python<'_>) -> PyResult<usize> {
        self.with(py, |d| Ok(d.joints()))
    }

    /// ``"sim"``, ``"virtual"`` (the in-process virtual bus) or ``"serial"``.
    #[getter]
    fn kind(&self, py: Python<'_>) -> PyResult<&'static str> {
        self.with(py, |d| Ok(d.target().kind().name()))
    }

    /// Whether the device is closed (after :meth:`close` or the ``with`` block).
    #[getter]
    fn closed(&self, py: Python<'_>) -> bool {
        py.detach(|| matches!(*lock(&self.slot), Slot::Closed))
    }

    /// Whether the motors are on.
    #[getter]
    fn is_enabled(&self, py: Python<'_>) -> PyResult<bool> {
        self.with(py, |d| Ok(is_enabled(d)))
    }

    /// The device clock's time (ns since it was opened; the simulator's only moves in
    /// :meth:`wait_until_ns` and :func:`run_controller`).
    #[getter]
    fn now_ns(&self, py: Python<'_>) -> PyResult<u64> {
        self.with(py, |d| Ok(d.now_ns()))
    }

    /// Each joint's limits: a dict of float64 arrays, ``motor_rad``, ``equilibrium_rad``,
    /// ``preset_rad`` and ``stiffness_nm_per_rad`` of shape ``(N, 2)`` (``[min, max]``, rad and
    /// N m/rad; a preset range ``[0, 0]``: the device takes no preset) and
    /// ``stiffness_change_time_secs`` of shape ``(N,)``.
    fn limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let limits = self.with(py, |d| Ok(limits_of(d)))?;
        let d = PyDict::new(py);
        let pairs = |f: fn(&JointLimits) -> Interval| -> Vec<Vec<f64>> {
            limits
                .iter()
                .map(|l| {
                    let i = f(l);
                    vec![i.min, i.max]
                })
                .collect()
        };
        d.set_item(
            "motor_rad",
            PyArray2::from_vec2(py, &pairs(|l| l.motor_rad))?,
        )?;
        d.set_item(
            "equilibrium_rad",
            PyArray2::from_vec2(py, &pairs(|l| l.equilibrium_rad))?,
        )?;
        d.set_item(
            "preset_rad",
            PyArray2::from_vec2(py, &pairs(|l| l.preset_rad))?,
        )?;
        d.set_item(
            "stiffness_nm_per_rad",
            PyArray2::from_vec2(py, &pairs(|l| l.stiffness_nm_per_rad))?,
        )?;
        let t: Vec<f64> = limits
            .iter()
            .map(|l| l.stiffness_change_time_secs)
            .collect();
        d.set_item("stiffness_change_time_secs", t.into_pyarray(py))?;
        Ok(d)
    }

    /// Read every joint's state.
    ///
    /// Returns
    /// -------
    /// dict
    ///     ``{field: numpy.ndarray}``, shape ``(N,)`` (``currents_a``: ``(N, 2)``); see the
    ///     class docstring for the fields and units.
    ///
    /// Raises
    /// ------
    /// TimeoutError, ProtocolError
    ///     A cube did not answer in time, or answered garbage.
    /// LimitError
    ///     A reading outside the safety envelope (bus devices).
    /// DisconnectedError
    ///     The device is closed, or the port went away.
    fn read<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let states = self.with(py, |d| {
            let mut states = vec![JointState::default(); d.joints()];
            d.read(&mut states)?;
            Ok(states)
        })?;
        states_dict(py, &states)
    }

    /// Command every joint; the command holds until the next one. Motors off
    /// (before :meth:`activate`), a command is checked but does nothing.
    ///
    /// Give one pair, each a number (every joint) or an array of shape ``(N,)``:
    /// ``equilibrium_rad`` with ``stiffness_nm_per_rad`` (rad, N m/rad; a qbmove converts the
    /// stiffness to a preset through its spring model, D3.2.2 eq. (87)), ``equilibrium_rad``
    /// with ``preset_rad`` (rad; not on the linear-spring simulator), or ``motor_1_rad`` with
    /// ``motor_2_rad`` (rad; ``m1 = r + d``, ``m2 = r − d``).
    ///
    /// Raises
    /// ------
    /// LimitError
    ///     A value outside the joint's limits (:meth:`limits`); ``field`` names the argument,
    ///     the message the joint, the value and the range. Nothing is sent to any joint.
    /// ConfigError
    ///     No or a mixed pair, a wrong shape, NaN or infinity (the message names the argument).
    /// UnsupportedError
    ///     A command the device cannot take (a preset on the linear-spring simulator).
    #[pyo3(signature = (*, equilibrium_rad = None, stiffness_nm_per_rad = None, preset_rad = None, motor_1_rad = None, motor_2_rad = None))]
    fn command<'py>(
        &self,
        py: Python<'py>,
        equilibrium_rad: Option<Bound<'py, PyAny>>,
        stiffness_nm_per_rad: Option<Bound<'py, PyAny>>,
        preset_rad: Option<Bound<'py, PyAny>>,
        motor_1_rad: Option<Bound<'py, PyAny>>,
        motor_2_rad: Option<Bound<'py, PyAny>>,
    ) -> PyResult<()> {
        let limits = self.with(py, |d| Ok(limits_of(d)))?;
        let args = [
            equilibrium_rad,
            stiffness_nm_per_rad,
            preset_rad,
            motor_1_rad,
            motor_2_rad,
        ];
        let cmds = parse_commands(
            |key| {
                let k = COMMAND_KEYS.iter().position(|k| *k == key).unwrap_or(0);
                Ok(args[k].clone())
            },
            &limits,
        )?;
        self.with(py, |d| d.command(&cmds))
    }

    /// Switch the motors on (a command only moves the joints while they are on).
    fn activate(&self, py: Python<'_>) -> PyResult<()> {
        self.with(py, |d| d.set_enabled(true))
    }

    /// Switch the motors off (safe at any time, repeatedly).
    fn deactivate(&self, py: Python<'_>) -> PyResult<()> {
        self.with(py, |d| d.set_enabled(false))
    }

    /// Wait until the device clock reads ``t_ns`` (ns): a simulator (and the virtual bus in
    /// virtual time) advances its plant to it, a real-time bus sleeps. A time in the past
    /// returns at once. The GIL is released.
    fn wait_until_ns(&self, py: Python<'_>, t_ns: u64) -> PyResult<()> {
        self.with(py, |d| {
            d.wait_until_ns(t_ns);
            Ok(())
        })
    }

    /// Switch the motors off and close the device (a virtual bus it started stops). Calling it
    /// again does nothing.
    ///
    /// Raises
    /// ------
    /// VsaError
    ///     The motors could not be switched off (the device is closed all the same).
    fn close(&self, py: Python<'_>) -> PyResult<()> {
        py.detach(|| {
            let mut slot = lock(&self.slot);
            match std::mem::replace(&mut *slot, Slot::Closed) {
                Slot::Open(mut dev) => {
                    let r = dev.set_enabled(false).map_err(Fail::Device);
                    drop(dev);
                    r
                }
                Slot::Busy => {
                    *slot = Slot::Busy;
                    Err(Fail::Busy)
                }
                Slot::Closed => Ok(()),
            }
        })
        .map_err(|e| self.fail(e))
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    #[pyo3(signature = (*_args))]
    fn __exit__(&self, py: Python<'_>, _args: &Bound<'_, pyo3::types::PyTuple>) -> PyResult<bool> {
        self.close(py)?;
        Ok(false)
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        py.detach(|| match &*lock(&self.slot) {
            Slot::Open(d) => format!(
                "<vsa.{} kind={} joints={}>",
                self.what_class(),
                d.target().kind().name(),
                d.joints()
            ),
            Slot::Busy => format!("<vsa.{} running>", self.what_class()),
            Slot::Closed => format!("<vsa.{} closed>", self.what_class()),
        })
    }
}

impl Device {
    fn what_class(&self) -> &'static str {
        match self.what {
            "simulator" => "Sim",
            _ => "QbmoveBus",
        }
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        // Motors off whatever the user forgot.
        if let Slot::Open(dev) = &mut *lock(&self.slot) {
            let _ = dev.set_enabled(false);
        }
    }
}

/// The simulated 1-DoF joint of D3.2.2 §2.4.1 (a link of inertia ``I`` and viscous friction
/// ``b`` on a VSA spring, RK4 at ``dt_secs``; the plant ``vsa damp`` simulates), behind the
/// :class:`Device` interface. Its clock is stepped: time only passes in
/// :meth:`Device.wait_until_ns` and :func:`run_controller`.
///
/// Parameters
/// ----------
/// spring : {"linear", "qbmove"}, default "linear"
///     The ideal linear VSA (eq. (2), stiffness commanded directly within
///     ``[k_min_nm_per_rad, k_max_nm_per_rad]``) or the qbmove's spring (eq. (87), the
///     paper's constants; the stiffness range is the spring's, the k arguments are not used).
/// inertia_kg_m2 : float, default 0.00326
///     Link inertia I (kg m²), > 0.
/// damping_nm_s_per_rad : float, default 0.01
///     Viscous friction b (N m s/rad), ≥ 0.
/// k_min_nm_per_rad, k_max_nm_per_rad : float, default 0.3, 1.0
///     The linear spring's stiffness range (N m/rad), 0 < k_min ≤ k_max.
/// shaft_rad, shaft_rad_per_sec : float, default 0.0
///     Initial link angle (rad) and velocity (rad/s); the equilibrium starts at ``shaft_rad``,
///     the stiffness at its minimum.
/// dt_secs : float, default 1e-3
///     Largest integration step (s), checked against RK4's stability bound.
///
/// Raises
/// ------
/// ConfigError
///     A parameter out of range (the message names it, its value and the range).
#[pyclass(extends = Device, module = "vsa._vsa")]
pub struct Sim;

#[pymethods]
impl Sim {
    #[new]
    #[pyo3(signature = (*, spring = "linear", inertia_kg_m2 = 0.00326, damping_nm_s_per_rad = 0.01, k_min_nm_per_rad = 0.3, k_max_nm_per_rad = 1.0, shaft_rad = 0.0, shaft_rad_per_sec = 0.0, dt_secs = 1e-3))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        spring: &str,
        inertia_kg_m2: f64,
        damping_nm_s_per_rad: f64,
        k_min_nm_per_rad: f64,
        k_max_nm_per_rad: f64,
        shaft_rad: f64,
        shaft_rad_per_sec: f64,
        dt_secs: f64,
    ) -> PyResult<PyClassInitializer<Self>> {
        finite("shaft_rad", shaft_rad)?;
        finite("shaft_rad_per_sec", shaft_rad_per_sec)?;
        finite("dt_secs", dt_secs)?;
        let model = match spring {
            "linear" => SpringModel::Linear(
                LinearSpring::new(k_min_nm_per_rad, k_max_nm_per_rad)
                    .map_err(errors::from_config)?,
            ),
            "qbmove" => SpringModel::Qbmove(QbmoveSpring::PAPER_EQ_87),
            other => {
                return Err(errors::config(
                    "spring",
                    format!(
                        "spring = {other:?} is not a spring model: must be \"linear\" or \"qbmove\""
                    ),
                ));
            }
        };
        let params = JointParams::new(inertia_kg_m2, damping_nm_s_per_rad, model)
            .map_err(errors::from_config)?;
        let u0 = model.input_range().min;
        let mut plant = JointPlant::at_rest(
            params,
            Actuation::INSTANT,
            Actuation::INSTANT,
            [shaft_rad],
            [u0],
        );
        plant.x.qd[0] = shaft_rad_per_sec;
        let config = SimConfig {
            dt_secs,
            ..SimConfig::default()
        };
        let setup = DeviceSetup::new(Duration::from_millis(1), SafetyConfig::default());
        let dev = py
            .detach(|| {
                vsa_cli::device::open(
                    &Target::Sim,
                    || SimPlant::joint(plant, config, Impact::NONE),
                    &setup,
                )
            })
            .map_err(open_error)?;
        Ok(PyClassInitializer::from(Device::new(dev, "simulator")).add_subclass(Sim))
    }
}

/// `[device]`'s resolution, its error named by the Python argument.
fn resolve(config: &DeviceConfig) -> PyResult<Target> {
    config.resolve().map_err(|i| {
        let field = match i.key.as_str() {
            "device.timeout_ms" => "timeout_secs".to_owned(),
            k => k.trim_start_matches("device.").to_owned(),
        };
        errors::config(&field, i.to_string())
    })
}

fn ids_of(ids: Vec<i64>) -> PyResult<Ids> {
    let bytes: Vec<u8> = ids
        .iter()
        .map(|&id| {
            u8::try_from(id).map_err(|_| {
                errors::config(
                    "ids",
                    format!("id {id} is out of range: must be in [1, 254]"),
                )
            })
        })
        .collect::<PyResult<_>>()?;
    Ids::try_from(bytes).map_err(|e| errors::config("ids", format!("ids: {e}")))
}

fn timeout_ms(timeout_secs: f64) -> PyResult<f64> {
    finite("timeout_secs", timeout_secs)?;
    if timeout_secs <= 0.0 || timeout_secs > 10.0 {
        return Err(errors::config(
            "timeout_secs",
            format!("timeout_secs = {timeout_secs} is out of range: must be in (0, 10] s"),
        ));
    }
    Ok(timeout_secs * 1e3)
}

/// The control period whose deadline fit ([`vsa_qbmove::actuator::QbmoveBus::fit_to_period`])
/// gives each request `timeout` with `retries`.
fn period_for(timeout_ms: f64, retries: u32) -> Duration {
    Duration::from_secs_f64(timeout_ms * 1e-3 * f64::from(retries + 1) / 0.8)
}

fn open_bus(py: Python<'_>, config: DeviceConfig, what: &'static str) -> PyResult<Device> {
    let target = resolve(&config)?;
    let setup = DeviceSetup::new(
        period_for(config.timeout_ms, config.retries),
        SafetyConfig::default(),
    );
    let dev = py
        .detach(|| {
            vsa_cli::device::open(
                &target,
                || {
                    Err(SimError::Unsupported {
                        joint: 0,
                        command: "simulation",
                    })
                },
                &setup,
            )
        })
        .map_err(open_error)?;
    Ok(Device::new(dev, what))
}

/// qbmove cubes on a bus, behind the :class:`Device` interface: real cubes on a serial port, a
/// :class:`VirtualQbmoveServer`'s pty, or (:meth:`QbmoveBus.virtual`) the in-process virtual bus.
/// Connecting reads each cube's limits; every reading is checked against the safety envelope
/// (``vsa``'s default: the device's motor range), as in ``vsa run``.
///
/// Parameters
/// ----------
/// port : str
///     The serial port (``/dev/ttyUSB0``) or pty path.
/// ids : sequence of int, default [1]
///     The cubes' IDs in [1, 254], each once; joint i is ``ids[i]``.
/// baud : int, default 2000000
///     2000000 or 460800.
/// timeout_secs : float, default 0.004
///     Each request's deadline (s), in (0, 10].
/// retries : int, default 0
///     Extra attempts of a request without side effects, in [0, 10].
///
/// Raises
/// ------
/// ConfigError
///     An argument out of range (the message names it).
/// TimeoutError, ProtocolError, DisconnectedError
///     The port could not be opened or a cube did not answer.
#[pyclass(extends = Device, module = "vsa._vsa")]
pub struct QbmoveBus;

#[pymethods]
impl QbmoveBus {
    #[new]
    #[pyo3(signature = (port, *, ids = vec![1], baud = 2_000_000, timeout_secs = 0.004, retries = 0))]
    fn new(
        py: Python<'_>,
        port: String,
        ids: Vec<i64>,
        baud: u32,
        timeout_secs: f64,
        retries: u32,
    ) -> PyResult<PyClassInitializer<Self>> {
        let config = DeviceConfig {
            kind: Some(DeviceKind::Serial),
            port: Some(port),
            baud,
            ids: ids_of(ids)?,
            timeout_ms: timeout_ms(timeout_secs)?,
            retries,
            clock: None,
        };
        Ok(PyClassInitializer::from(open_bus(py, config, "bus")?).add_subclass(QbmoveBus))
    }

    /// The in-process virtual bus (``[device] kind = "virtual"``): virtual cubes with the
    /// qbmove's default link, reached through the real driver.
    ///
    /// Parameters
    /// ----------
    /// ids : sequence of int, default [1]
    ///     The cubes' IDs.
    /// clock : {"virtual", "real"}, default "virtual"
    ///     ``"virtual"``: the firmware emulation and the driver meet in this process in virtual
    ///     time (deterministic, as fast as it computes; the bytes still take their time on the
    ///     virtual wire); ``"real"``: a virtual bus on a pty in real time.
    /// baud, timeout_secs, retries
    ///     As for :class:`QbmoveBus`.
    #[staticmethod]
    #[pyo3(name = "virtual", signature = (ids = vec![1], *, clock = "virtual", baud = 2_000_000, timeout_secs = 0.004, retries = 0))]
    fn virtual_bus(
        py: Python<'_>,
        ids: Vec<i64>,
        clock: &str,
        baud: u32,
        timeout_secs: f64,
        retries: u32,
    ) -> PyResult<Py<QbmoveBus>> {
        let clock = match clock {
            "virtual" => BusClock::Virtual,
            "real" => BusClock::Real,
            other => {
                return Err(errors::config(
                    "clock",
                    format!("clock = {other:?} is not a clock: must be \"virtual\" or \"real\""),
                ));
            }
        };
        let config = DeviceConfig {
            kind: Some(DeviceKind::Virtual),
            port: None,
            baud,
            ids: ids_of(ids)?,
            timeout_ms: timeout_ms(timeout_secs)?,
            retries,
            clock: Some(clock),
        };
        let device = open_bus(py, config, "bus")?;
        Py::new(py, PyClassInitializer::from(device).add_subclass(QbmoveBus))
    }
}

/// Virtual qbmove cubes served on a pseudo-terminal (what ``vsa serve`` runs), in a thread of
/// this process: open :class:`QbmoveBus` on its :attr:`path`. The cubes run the firmware
/// emulation of vsa-sim (the qbmove's default link and spring). A context manager that stops
/// the server.
///
/// Parameters
/// ----------
/// ids : sequence of int, default [1]
///     The cubes' IDs in [1, 254], each once.
/// baud : int, default 2000000
///     2000000 or 460800 (the virtual wire's speed).
///
/// Raises
/// ------
/// ConfigError
///     Bad IDs or baud rate.
/// VsaError
///     The pty could not be opened.
#[pyclass(module = "vsa._vsa")]
pub struct VirtualQbmoveServer {
    server: Mutex<Option<VirtualBusServer>>,
    ids: Vec<u8>,
}

impl VirtualQbmoveServer {
    fn with_server<R>(&self, f: impl FnOnce(&VirtualBusServer) -> R) -> PyResult<R> {
        match &*lock(&self.server) {
            Some(s) => Ok(f(s)),
            None => Err(closed_error("virtual qbmove server")),
        }
    }
}

#[pymethods]
impl VirtualQbmoveServer {
    #[new]
    #[pyo3(signature = (ids = vec![1], *, baud = 2_000_000))]
    fn new(py: Python<'_>, ids: Vec<i64>, baud: u32) -> PyResult<Self> {
        let ids = ids_of(ids)?;
        if baud != 2_000_000 && baud != 460_800 {
            return Err(errors::config(
                "baud",
                format!("baud = {baud} is not supported: must be 2000000 or 460800"),
            ));
        }
        let mut config = ServeConfig::with_ids(ids.as_slice());
        config.bus.baud_rate = baud;
        let server = py
            .detach(|| vsa_sim::qbmove::serve(config))
            .map_err(|e| errors::error(Kind::Other, None, e.to_string()))?;
        Ok(Self {
            server: Mutex::new(Some(server)),
            ids: ids.as_slice().to_vec(),
        })
    }

    /// The pty's path (the port of :class:`QbmoveBus`).
    #[getter]
    fn path(&self) -> PyResult<String> {
        self.with_server(|s| s.path().to_owned())
    }

    /// The cubes' IDs.
    #[getter]
    fn ids(&self) -> Vec<u16> {
        self.ids.iter().map(|&id| u16::from(id)).collect()
    }

    /// Whether the server is running (False after :meth:`stop`).
    #[getter]
    fn is_running(&self) -> bool {
        lock(&self.server).as_ref().is_some_and(|s| s.is_running())
    }

    /// Whether each cube's motors are on, as the server last saw them (a list of bool in the
    /// order of :attr:`ids`).
    fn motors_on(&self) -> PyResult<Vec<bool>> {
        let snap = self.with_server(|s| s.snapshot())?;
        Ok(self
            .ids
            .iter()
            .map(|id| snap.iter().any(|c| c.id == *id && c.motors_on))
            .collect())
    }

    /// Each cube's state as the server last saw it: a list of dicts with ``id``, ``t_secs``
    /// (simulated time, s), ``shaft_rad``, ``shaft_rad_per_sec``, ``motor_1_rad``,
    /// ``motor_2_rad`` and ``motors_on``.
    fn snapshot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let snap = self.with_server(|s| s.snapshot())?;
        let list = PyList::empty(py);
        for c in snap {
            let d = PyDict::new(py);
            d.set_item("id", c.id)?;
            d.set_item("t_secs", c.t_secs)?;
            d.set_item("shaft_rad", c.shaft_rad)?;
            d.set_item("shaft_rad_per_sec", c.shaft_rad_per_sec)?;
            d.set_item("motor_1_rad", c.motors_rad[0])?;
            d.set_item("motor_2_rad", c.motors_rad[1])?;
            d.set_item("motors_on", c.motors_on)?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// Stop the server (its pty closes; a bus on it gets :class:`DisconnectedError`). Calling it
    /// again does nothing.
    fn stop(&self, py: Python<'_>) -> PyResult<()> {
        let server = lock(&self.server).take();
        if let Some(s) = server {
            py.detach(|| s.stop())
                .map_err(|e| errors::error(Kind::Other, None, e.to_string()))?;
        }
        Ok(())
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    #[pyo3(signature = (*_args))]
    fn __exit__(&self, py: Python<'_>, _args: &Bound<'_, pyo3::types::PyTuple>) -> PyResult<bool> {
        self.stop(py)?;
        Ok(false)
    }

    fn __repr__(&self) -> String {
        match &*lock(&self.server) {
            Some(s) => format!(
                "<vsa.VirtualQbmoveServer path={:?} ids={:?}>",
                s.path(),
                self.ids
            ),
            None => "<vsa.VirtualQbmoveServer stopped>".into(),
        }
    }
}

/// The Python controller's failure (the exception itself is kept in [`PyController::error`]).
#[derive(Debug)]
struct ControllerFailed;

impl fmt::Display for ControllerFailed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("the Python controller failed")
    }
}

impl std::error::Error for ControllerFailed {}

/// A Python callable stepped by the core's loop; the GIL is taken around each call only.
struct PyController {
    step: Py<PyAny>,
    limits: Vec<JointLimits>,
    error: Option<PyErr>,
    /// Each step's wall-clock time (s): taking the GIL, the call, the commands' parsing.
    wall_secs: Vec<f64>,
}

impl Controller for PyController {
    type Error = ControllerFailed;

    fn joints(&self) -> Option<usize> {
        Some(self.limits.len())
    }

    fn step(
        &mut self,
        t_ns: u64,
        states: &[JointState],
        commands: &mut [JointCommand],
    ) -> Result<(), ControllerFailed> {
        let started = std::time::Instant::now();
        let r = Python::attach(|py| -> PyResult<()> {
            py.check_signals()?;
            let s = states_dict(py, states)?;
            let ret = self.step.bind(py).call1((t_ns, s))?;
            let dict = ret.cast::<PyDict>().map_err(|_| {
                errors::config(
                    "commands",
                    format!(
                        "the controller returned {}: it must return a dict of commands, e.g. \
                         {{\"equilibrium_rad\": r, \"stiffness_nm_per_rad\": k}}",
                        ret.get_type()
                            .name()
                            .map(|s| s.to_string())
                            .unwrap_or_default()
                    ),
                )
            })?;
            for key in dict.keys() {
                let k: String = key.extract().unwrap_or_default();
                if !COMMAND_KEYS.contains(&k.as_str()) {
                    return Err(errors::config(
                        "commands",
                        format!(
                            "the controller returned an unknown command key {key}: must be among \
                             {}",
                            COMMAND_KEYS.join(", ")
                        ),
                    ));
                }
            }
            let cmds = parse_commands(|key| dict.get_item(key), &self.limits)?;
            commands.copy_from_slice(&cmds);
            Ok(())
        });
        self.wall_secs.push(started.elapsed().as_secs_f64());
        r.map_err(|e| {
            self.error = Some(e);
            ControllerFailed
        })
    }
}

/// What the run observed, and its log.
struct Collect {
    joints: usize,
    t_ns: Vec<u64>,
    started_ns: Vec<u64>,
    states: Vec<JointState>,
    commands: Vec<Option<JointCommand>>,
    timing: Vec<LoopTiming>,
    log: Option<Log>,
}

struct Log {
    rec: Recorder,
    joint_states: Vec<Channel<JointStates>>,
    stiffness: Vec<Channel<Stiffness>>,
    loop_timing: Channel<LoopTiming>,
    log: Channel<vsa_log::Log>,
}

/// The log's scope: `/python/<device>/joint_states`, `/python/loop_timing`.
const SCOPE: &str = "/python";

impl Log {
    fn open(path: &std::path::Path, dev: &Dev) -> Result<Self, WriteError> {
        let mut rec = Recorder::create(path)?;
        let mut joint_states = Vec::new();
        let mut stiffness = Vec::new();
        for j in 0..dev.joints() {
            let d = dev.log_device(j);
            joint_states.push(rec.channel(topics::device_topic(d, JOINT_STATES).scoped(SCOPE))?);
            stiffness.push(rec.channel(topics::device_topic(d, STIFFNESS).scoped(SCOPE))?);
        }
        let loop_timing = rec.channel(topics::Topic::new(format!("{SCOPE}/loop_timing")))?;
        let log = rec.channel(topics::log())?;
        Ok(Self {
            rec,
            joint_states,
            stiffness,
            loop_timing,
            log,
        })
    }

    fn write(&mut self, tick: &Tick<'_>, timing: &LoopTiming) -> Result<(), WriteError> {
        let ts = Timestamp::from_ns(tick.t_ns);
        for (j, s) in tick.states.iter().enumerate() {
            let msg = vsa_cli::runner::measured_joint_states(tick.t_ns, s);
            self.rec.write(self.joint_states[j], tick.t_ns, &msg)?;
            let cmd = tick.commands.map(|c| c[j]);
            let commanded_k = match cmd {
                Some(JointCommand::EquilibriumStiffness {
                    stiffness_nm_per_rad,
                    ..
                }) => Some(stiffness_nm_per_rad),
                _ => None,
            };
            self.rec.write(
                self.stiffness[j],
                tick.t_ns,
                &Stiffness {
                    timestamp: ts,
                    joint: "shaft".into(),
                    commanded_stiffness_nm_per_rad: commanded_k,
                    actual_stiffness_nm_per_rad: s.stiffness_nm_per_rad,
                    commanded_equilibrium_rad: cmd.map(|c| c.equilibrium_rad()),
                    equilibrium_rad: s.equilibrium_rad(),
                    deflection_rad: s.deflection_rad(),
                    preset_rad: s.preset_rad(),
                    stiffness_fraction: 0.0,
                },
            )?;
        }
        self.rec.write(self.loop_timing, tick.t_ns, timing)
    }
}

impl Observer for &mut Collect {
    type Error = WriteError;

    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), WriteError> {
        let timing = vsa_cli::runner::loop_timing(tick);
        if let Some(log) = self.log.as_mut() {
            log.write(tick, &timing)?;
        }
        self.t_ns.push(tick.t_ns);
        self.started_ns.push(tick.started_ns);
        self.states.extend_from_slice(tick.states);
        match tick.commands {
            Some(c) => self.commands.extend(c.iter().copied().map(Some)),
            None => self.commands.extend(std::iter::repeat_n(None, self.joints)),
        }
        self.timing.push(timing);
        Ok(())
    }
}

fn matrix<'py>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    v: Vec<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    v.into_pyarray(py).reshape([rows, cols])
}

/// Run a Python controller in the Rust tick loop on ``device``.
///
/// The loop is the core's (``vsa_core::run``, the one ``vsa damp`` and the firmware run): motors
/// on; then every period ``T = 1/rate_hz`` wait for the tick's deadline (a simulator advances its
/// plant), read every joint, call ``controller`` (the GIL is taken only around that call), check
/// and send its commands, log the tick; after the last tick (which only reads) the motors go off,
/// whatever happened. ``duration_secs · rate_hz`` periods give that many commands and one more
/// tick. On a bus, up to 10 failed reads in a row (a late or corrupted reply) are skipped.
///
/// Parameters
/// ----------
/// device : Sim or QbmoveBus
///     An open device; it is lent to the loop (a call on it from the controller raises).
/// controller : callable or object with ``step``
///     ``controller(t_ns, states)`` or ``controller.step(t_ns, states)``: ``t_ns`` (int) the
///     tick's scheduled time in ns since the start, ``states`` the dict of ``(N,)`` arrays
///     :meth:`Device.read` returns; it returns a dict of commands, one pair as for
///     :meth:`Device.command` (numbers or ``(N,)`` arrays), e.g.
///     ``{"equilibrium_rad": 0.5, "stiffness_nm_per_rad": 0.8}``.
/// rate_hz : float
///     Control rate (Hz), in (0, 100000].
/// duration_secs : float
///     Run length (s), in [0, 86400].
/// out : str or os.PathLike, optional
///     Write the run's MCAP log here: ``/python/<device>/joint_states`` and
///     ``/python/<device>/stiffness`` per joint (``<device>`` ``sim/joint_1`` or
///     ``qbmove/<id>``), ``/python/loop_timing`` (``vsa.LoopTiming``); read it with
///     :func:`read_topic`.
///
/// Returns
/// -------
/// dict
///     ``t_ns`` (uint64, ``(T,)``, each observed tick's scheduled time), ``t_secs`` (``(T,)``),
///     ``states`` (``{field: (T, N)}``, the fields of :meth:`Device.read` but ``currents_a`` and
///     ``stamp_ns``), ``commands`` (``{equilibrium_rad, stiffness_nm_per_rad, preset_rad,
///     motor_1_rad, motor_2_rad}``, each ``(T, N)``, NaN where the command did not give it and
///     on the last tick), ``timing`` (``{started_secs, period_secs, late_secs, read_secs,
///     control_secs, write_secs}`` float ``(T,)`` on the device clock (a simulator's stepped
///     clock does not move within a tick: 0 there), ``controller_wall_secs`` float ``(T,)``
///     (each controller call's wall-clock time, with taking the GIL and checking its commands;
///     NaN on the last tick) and ``overrun`` bool ``(T,)``), ``ticks``, ``overruns``, ``missed`` (int), ``stop`` (``"completed"`` or
///     ``"interrupted"``) and ``out`` (the log's path or None).
///
/// Raises
/// ------
/// Exception
///     Whatever the controller raised (also a bad return value: :class:`ConfigError` for a
///     wrong shape, key or NaN, :class:`LimitError` for a value outside the limits, each naming
///     the field), after the motors are off and the log is finalized.
/// VsaError
///     A device failure (its kind's subclass), after the motors are off and the log finalized.
/// DisconnectedError
///     The device is closed.
#[pyfunction]
#[pyo3(signature = (device, controller, *, rate_hz, duration_secs, out = None))]
pub fn run_controller<'py>(
    py: Python<'py>,
    device: &Bound<'py, Device>,
    controller: &Bound<'py, PyAny>,
    rate_hz: f64,
    duration_secs: f64,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 100_000.0) {
        return Err(errors::config(
            "rate_hz",
            format!("rate_hz = {rate_hz} is out of range: must be in (0, 100000] Hz"),
        ));
    }
    if !(duration_secs.is_finite() && (0.0..=86_400.0).contains(&duration_secs)) {
        return Err(errors::config(
            "duration_secs",
            format!("duration_secs = {duration_secs} is out of range: must be in [0, 86400] s"),
        ));
    }
    let step = if let Ok(s) = controller.getattr("step")
        && s.is_callable()
    {
        s
    } else if controller.is_callable() {
        controller.clone()
    } else {
        return Err(errors::config(
            "controller",
            "must be a callable controller(t_ns, states) -> commands or have a method \
             step(t_ns, states) -> commands",
        ));
    };
    let period_ns = (1e9 / rate_hz).round().max(1.0) as u64;
    let duration_ns = (duration_secs * 1e9).round() as u64;
    let holder = device.borrow();
    let mut dev = holder.take(py)?;
    let n = dev.joints();
    let mut spec = RunSpec::new(period_ns, duration_ns);
    if dev.is_bus() {
        spec.tolerated_read_errors = 10;
    }
    let log = match out.as_deref().map(|p| Log::open(p, &dev)).transpose() {
        Ok(l) => l,
        Err(e) => {
            holder.put_back(py, dev);
            return Err(pyo3::exceptions::PyOSError::new_err(e.to_string()));
        }
    };
    let mut ctl = PyController {
        step: step.unbind(),
        limits: limits_of(&dev),
        error: None,
        wall_secs: Vec::with_capacity(usize::try_from(spec.periods()).unwrap_or(0).min(1 << 24)),
    };
    let mut collect = Collect {
        joints: n,
        t_ns: Vec::new(),
        started_ns: Vec::new(),
        states: Vec::new(),
        commands: Vec::new(),
        timing: Vec::new(),
        log,
    };
    let stop = AtomicBool::new(false);
    let (result, dev) = py.detach(|| {
        let mut states = vec![JointState::default(); n];
        let mut commands = vec![vsa_cli::runner::HOLD; n];
        let r = vsa_core::run::run(
            &mut *dev,
            &mut ctl,
            &spec,
            &stop,
            &mut states,
            &mut commands,
            &mut collect,
        );
        (r, dev)
    });
    holder.put_back(py, dev);
    drop(holder);

    // The outcome as an error (if any), then the log finalized with it.
    let failure: Option<PyErr> = match &result {
        Err(e) => Some(pyo3::exceptions::PyOSError::new_err(format!(
            "writing the log: {e}"
        ))),
        Ok(o) => match &o.stop {
            StopReason::Failed(RunError::Controller { .. }) => {
                Some(ctl.error.take().unwrap_or_else(|| {
                    errors::error(Kind::Other, None, "the Python controller failed")
                }))
            }
            StopReason::Failed(RunError::Device { op, error, t_ns }) => {
                let what = match op {
                    DeviceOp::Enable => "switching the motors on",
                    DeviceOp::Read => "reading",
                    DeviceOp::Command => "commanding",
                    DeviceOp::Disable => "switching the motors off",
                };
                let msg = format!("{what} failed at {:.3} s: {}", *t_ns as f64 * 1e-9, error);
                Some(errors::error(
                    Kind::from(error.kind()),
                    device_field(error),
                    msg,
                ))
            }
            StopReason::Failed(other) => Some(errors::error(
                Kind::from(other.kind()),
                None,
                other.to_string(),
            )),
            _ => None,
        },
    };
    let out_path = out.as_ref().map(|p| p.display().to_string());
    if let Some(mut log) = collect.log.take() {
        if let Some(e) = &failure {
            let t_ns = collect.t_ns.last().copied().unwrap_or(0);
            let _ = log.rec.write(
                log.log,
                t_ns,
                &vsa_log::Log {
                    timestamp: Timestamp::from_ns(t_ns),
                    level: vsa_log::LogLevel::Error,
                    message: format!("run_controller failed: {}", e.value(py)),
                    name: "vsa.run_controller".into(),
                    ..Default::default()
                },
            );
        }
        let finished = py.detach(|| log.rec.finish());
        if let Err(e) = finished
            && failure.is_none()
        {
            return Err(pyo3::exceptions::PyOSError::new_err(format!(
                "finalizing the log: {e}"
            )));
        }
    }
    if let Some(e) = failure {
        return Err(e);
    }
    let Ok(outcome) = result else {
        return Err(errors::error(Kind::Other, None, "the run failed"));
    };
    let t = collect.t_ns.len();
    let r = PyDict::new(py);
    let secs: Vec<f64> = collect.t_ns.iter().map(|&x| x as f64 * 1e-9).collect();
    r.set_item("t_secs", secs.into_pyarray(py))?;
    r.set_item("t_ns", collect.t_ns.clone().into_pyarray(py))?;
    let states = PyDict::new(py);
    for (f, name) in STATE_FIELDS.iter().enumerate() {
        let v: Vec<f64> = collect.states.iter().map(|s| state_value(s, f)).collect();
        states.set_item(*name, matrix(py, t, n, v)?)?;
    }
    r.set_item("states", states)?;
    let commands = PyDict::new(py);
    type Pick = fn(&JointCommand) -> f64;
    let picks: [(&str, Pick); 5] = [
        ("equilibrium_rad", |c| c.equilibrium_rad()),
        ("stiffness_nm_per_rad", |c| match *c {
            JointCommand::EquilibriumStiffness {
                stiffness_nm_per_rad,
                ..
            } => stiffness_nm_per_rad,
            _ => f64::NAN,
        }),
        ("preset_rad", |c| match *c {
            JointCommand::EquilibriumPreset { preset_rad, .. } => preset_rad,
            JointCommand::Motors {
                motor_1_rad,
                motor_2_rad,
            } => 0.5 * (motor_1_rad - motor_2_rad),
            JointCommand::EquilibriumStiffness { .. } => f64::NAN,
        }),
        ("motor_1_rad", |c| match *c {
            JointCommand::Motors { motor_1_rad, .. } => motor_1_rad,
            JointCommand::EquilibriumPreset {
                equilibrium_rad,
                preset_rad,
            } => equilibrium_rad + preset_rad,
            JointCommand::EquilibriumStiffness { .. } => f64::NAN,
        }),
        ("motor_2_rad", |c| match *c {
            JointCommand::Motors { motor_2_rad, .. } => motor_2_rad,
            JointCommand::EquilibriumPreset {
                equilibrium_rad,
                preset_rad,
            } => equilibrium_rad - preset_rad,
            JointCommand::EquilibriumStiffness { .. } => f64::NAN,
        }),
    ];
    for (name, pick) in picks {
        let v: Vec<f64> = collect
            .commands
            .iter()
            .map(|c| c.as_ref().map_or(f64::NAN, pick))
            .collect();
        commands.set_item(name, matrix(py, t, n, v)?)?;
    }
    r.set_item("commands", commands)?;
    let timing = PyDict::new(py);
    let col = |f: fn(&LoopTiming) -> f64| -> Bound<'py, PyArray1<f64>> {
        collect
            .timing
            .iter()
            .map(f)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    };
    let started: Vec<f64> = collect
        .started_ns
        .iter()
        .map(|&x| x as f64 * 1e-9)
        .collect();
    timing.set_item("started_secs", started.into_pyarray(py))?;
    timing.set_item("period_secs", col(|l| l.period_secs.unwrap_or(f64::NAN)))?;
    timing.set_item("late_secs", col(|l| l.late_secs))?;
    timing.set_item("read_secs", col(|l| l.read_secs))?;
    timing.set_item("control_secs", col(|l| l.control_secs))?;
    timing.set_item("write_secs", col(|l| l.write_secs))?;
    // One step per observed tick but the last (which only reads).
    let mut wall = std::mem::take(&mut ctl.wall_secs);
    wall.resize(t, f64::NAN);
    timing.set_item("controller_wall_secs", wall.into_pyarray(py))?;
    let overrun: Vec<bool> = collect.timing.iter().map(|l| l.overrun).collect();
    timing.set_item("overrun", overrun.into_pyarray(py))?;
    r.set_item("timing", timing)?;
    r.set_item("ticks", outcome.ticks)?;
    r.set_item("overruns", outcome.overruns)?;
    r.set_item("missed", outcome.missed)?;
    r.set_item(
        "stop",
        match outcome.stop {
            StopReason::Interrupted => "interrupted",
            _ => "completed",
        },
    )?;
    r.set_item("out", out_path)?;
    Ok(r)
}

/// Adds this module's classes and functions to `vsa._vsa`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Device>()?;
    m.add_class::<Sim>()?;
    m.add_class::<QbmoveBus>()?;
    m.add_class::<VirtualQbmoveServer>()?;
    m.add_function(wrap_pyfunction!(run_controller, m)?)?;
    Ok(())
}
