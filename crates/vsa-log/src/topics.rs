//! Topic names: typed ([`Topic<T>`]), namespaced per device (`/<device>/<joint>/…`).
//!
//! A device's topics live under its path ([`Device::path`]): `/qbmove/<id>` for a cube on a
//! bus, `/sim/joint_<n>` for joint `n` (counted from 1) of a simulated plant. The last segment
//! says what the topic holds and fixes its message type ([`Leaf`]): [`JOINT_STATES`] is always
//! `foxglove.JointStates`, [`STIFFNESS`] always `vsa.Stiffness`. An experiment that runs several
//! variants keeps each variant's device topics under its own scope
//! ([`Topic::scoped`]: `/damp/switching/sim/joint_1/joint_states`), with its own experiment
//! topics beside them (`/damp/switching/switches`, `/damp/summary`). `docs/log-topics.md` lists
//! every topic the CLI writes.
//!
//! ```
//! use vsa_log::topics::{self, Device, JOINT_STATES, STIFFNESS};
//!
//! let cube = topics::device_topic(Device::Qbmove { id: 1 }, JOINT_STATES);
//! assert_eq!(cube.name(), "/qbmove/1/joint_states");
//! let sim = topics::device_topic(Device::sim_joint_index(0), STIFFNESS).scoped("/damp/kmin");
//! assert_eq!(sim.name(), "/damp/kmin/sim/joint_1/stiffness");
//! ```
//!
//! Since a topic carries its message type, opening a channel of another type on it does not
//! compile:
//!
//! ```compile_fail,E0277
//! use vsa_log::{Recorder, Stiffness, topics::{self, Device, JOINT_STATES}};
//! # fn f(rec: &mut Recorder) -> Result<(), vsa_log::WriteError> {
//! let topic = topics::device_topic(Device::Qbmove { id: 1 }, JOINT_STATES);
//! let ch: vsa_log::Channel<Stiffness> = rec.channel(&topic)?; // JointStates topic, Stiffness channel
//! # Ok(()) }
//! ```

use std::fmt;
use std::marker::PhantomData;

use crate::Message;
use crate::messages::{JointStates, Log, Stiffness};

/// A topic name whose messages are of type `T`.
///
/// Build one with [`device_topic`], [`Topic::new`], or from a `&str`
/// (`Topic::<JointStates>::from("/x")`), where the type then comes from the context.
pub struct Topic<T> {
    name: String,
    _message: PhantomData<fn() -> T>,
}

impl<T: Message> Topic<T> {
    /// The topic `name` for messages of type `T`.
    pub fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            _message: PhantomData,
        }
    }

    /// The topic's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The same topic under `scope` (`/damp/kmin` + `/sim/joint_1/joint_states`); a trailing
    /// `/` of the scope is dropped, a missing leading one added.
    pub fn scoped(&self, scope: &str) -> Self {
        let scope = scope.trim_end_matches('/');
        let lead = if scope.starts_with('/') { "" } else { "/" };
        Self::new(format!("{lead}{scope}{}", self.name))
    }
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        Self {
            name: self.name.clone(),
            _message: PhantomData,
        }
    }
}

impl<T> PartialEq for Topic<T> {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}

impl<T> Eq for Topic<T> {}

impl<T> fmt::Debug for Topic<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Topic({:?})", self.name)
    }
}

impl<T> fmt::Display for Topic<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name)
    }
}

impl<T: Message> From<&str> for Topic<T> {
    fn from(name: &str) -> Self {
        Self::new(name)
    }
}

impl<T: Message> From<String> for Topic<T> {
    fn from(name: String) -> Self {
        Self::new(name)
    }
}

impl<T: Message> From<&String> for Topic<T> {
    fn from(name: &String) -> Self {
        Self::new(name.as_str())
    }
}

impl<T: Message> From<&Topic<T>> for Topic<T> {
    fn from(topic: &Topic<T>) -> Self {
        topic.clone()
    }
}

/// The last segment of a device topic, with the message type it fixes.
pub struct Leaf<T> {
    name: &'static str,
    _message: PhantomData<fn() -> T>,
}

impl<T> Leaf<T> {
    /// A leaf named `name` (one path segment, no `/`).
    pub const fn new(name: &'static str) -> Self {
        Self {
            name,
            _message: PhantomData,
        }
    }

    /// The segment.
    pub const fn name(&self) -> &'static str {
        self.name
    }
}

impl<T> Clone for Leaf<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Leaf<T> {}

impl<T> fmt::Debug for Leaf<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Leaf({:?})", self.name)
    }
}

/// `…/joint_states`: [`JointStates`] of a device, every sample.
pub const JOINT_STATES: Leaf<JointStates> = Leaf::new("joint_states");
/// `…/stiffness`: [`Stiffness`] of a device's joint, every tick of a stiffness experiment.
pub const STIFFNESS: Leaf<Stiffness> = Leaf::new("stiffness");

/// The topic of log lines (`foxglove.Log`), one per file: `/log`.
pub fn log() -> Topic<Log> {
    Topic::new("/log")
}

/// A device whose topics are namespaced under its [`path`](Self::path).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Device {
    /// Joint `joint` of a simulated plant, counted from 1 like qbrobotics' names: `/sim/joint_1`.
    Sim {
        /// The joint's number, from 1.
        joint: u32,
    },
    /// A qbmove on a bus, by its ID: `/qbmove/1`.
    Qbmove {
        /// The cube's bus ID (1-254).
        id: u8,
    },
}

impl Device {
    /// The simulated joint of 0-based index `index` (`/sim/joint_<index + 1>`).
    pub fn sim_joint_index(index: usize) -> Self {
        Self::Sim {
            joint: u32::try_from(index).map_or(u32::MAX, |i| i.saturating_add(1)),
        }
    }

    /// The device's topic prefix, e.g. `/qbmove/1` or `/sim/joint_1`.
    pub fn path(&self) -> String {
        match self {
            Device::Sim { joint } => format!("/sim/joint_{joint}"),
            Device::Qbmove { id } => format!("/qbmove/{id}"),
        }
    }
}

/// The topic `leaf` of `device`: `/<device>/<leaf>`, e.g. `/qbmove/1/joint_states`.
pub fn device_topic<T: Message>(device: Device, leaf: Leaf<T>) -> Topic<T> {
    Topic::new(format!("{}/{}", device.path(), leaf.name()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn device_paths() {
        assert_eq!(
            device_topic(Device::Sim { joint: 1 }, JOINT_STATES).name(),
            "/sim/joint_1/joint_states"
        );
        assert_eq!(
            device_topic(Device::sim_joint_index(2), STIFFNESS).name(),
            "/sim/joint_3/stiffness"
        );
        assert_eq!(
            device_topic(Device::Qbmove { id: 12 }, JOINT_STATES).name(),
            "/qbmove/12/joint_states"
        );
        let t = device_topic(Device::Qbmove { id: 1 }, JOINT_STATES);
        assert_eq!(
            t.scoped("damp/pid/").name(),
            "/damp/pid/qbmove/1/joint_states"
        );
        assert_eq!(log().name(), "/log");
        assert_eq!(Topic::<JointStates>::from("/x").to_string(), "/x");
    }
}
