//! Where an experiment runs (the `[device]` table): the simulator, an in-process virtual qbmove
//! bus, or real cubes on a serial port. [`crate::device::open`] turns it into a device, so an
//! experiment has one code path for all three.

use std::fmt;
use std::str::FromStr;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use vsa_qbmove::transport::BaudRate;

use super::Invalid;
use crate::hw::BusOptions;

/// The kind of device.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum DeviceKind {
    /// The simulator (deterministic, faster than real time).
    Sim,
    /// A virtual qbmove bus started in this process: emulated cubes answering the real protocol
    /// over a pseudo-terminal, in real time, with the experiment's link and impact.
    Virtual,
    /// Real cubes (or any qbmove bus, e.g. `vsa serve`'s) on a serial port.
    Serial,
}

impl DeviceKind {
    /// The TOML / flag name.
    pub const fn name(self) -> &'static str {
        match self {
            DeviceKind::Sim => "sim",
            DeviceKind::Virtual => "virtual",
            DeviceKind::Serial => "serial",
        }
    }
}

/// The clock a virtual bus runs on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum BusClock {
    /// Real time: the emulated cubes answer over a pseudo-terminal from their own thread, and
    /// the loop waits on the wall clock, as on real cubes (the operating system's scheduling
    /// included).
    #[default]
    Real,
    /// Virtual time: the same emulated firmware and the same driver, connected in this process
    /// (vsa-sim's VirtualTransport); time moves only when the driver waits, the bytes still take
    /// their time on the wire at the bus's baud rate, and a run is deterministic and as fast as
    /// it computes.
    Virtual,
}

impl BusClock {
    /// The TOML / flag name.
    pub const fn name(self) -> &'static str {
        match self {
            BusClock::Real => "real",
            BusClock::Virtual => "virtual",
        }
    }
}

/// Cube IDs: `1,2,3` or `1-3` on the command line, `[1, 2, 3]` in TOML; each in 1–254, each once.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "Vec<u8>", into = "Vec<u8>")]
pub struct Ids(Vec<u8>);

impl Ids {
    /// The IDs.
    pub fn as_slice(&self) -> &[u8] {
        &self.0
    }
}

impl TryFrom<Vec<u8>> for Ids {
    type Error = String;
    fn try_from(ids: Vec<u8>) -> Result<Self, String> {
        if ids.is_empty() {
            return Err("give at least one ID in [1, 254]".into());
        }
        for (k, &id) in ids.iter().enumerate() {
            if !(1..=254).contains(&id) {
                return Err(format!("id {id} is out of range: must be in [1, 254]"));
            }
            if ids[..k].contains(&id) {
                return Err(format!("id {id} appears twice: each ID may appear once"));
            }
        }
        Ok(Self(ids))
    }
}

impl From<Ids> for Vec<u8> {
    fn from(ids: Ids) -> Self {
        ids.0
    }
}

impl FromStr for Ids {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ids::try_from(crate::hw::parse_ids(s)?)
    }
}

impl fmt::Display for Ids {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, id) in self.0.iter().enumerate() {
            if k > 0 {
                f.write_str(",")?;
            }
            write!(f, "{id}")?;
        }
        Ok(())
    }
}

/// The device (the `[device]` table). Without the table an experiment runs on the simulator; a
/// table must name its `kind`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields, default)]
pub struct DeviceConfig {
    /// Where to run: the simulator, a virtual qbmove bus in this process, or real cubes on a
    /// serial port (`--port` alone implies `serial`).
    #[cfg_attr(
        feature = "cli",
        arg(long = "device", id = "device.kind", value_enum, value_name = "KIND")
    )]
    // Absent from a `[device]` table that is there (an error), the simulator without one.
    #[serde(default)]
    pub kind: Option<DeviceKind>,
    /// Serial port of a `serial` device (e.g. /dev/ttyUSB0, or the pty `vsa serve` prints).
    #[cfg_attr(
        feature = "cli",
        arg(long = "port", id = "device.port", value_name = "PATH")
    )]
    pub port: Option<String>,
    /// Baud rate of the bus: 2000000 or 460800.
    #[cfg_attr(
        feature = "cli",
        arg(long = "baud", id = "device.baud", value_name = "BAUD")
    )]
    pub baud: u32,
    /// Cube IDs on the bus, e.g. `1,2,3` or `1-3`; joint i is the i-th ID.
    #[cfg_attr(
        feature = "cli",
        arg(long = "ids", id = "device.ids", value_name = "IDS")
    )]
    pub ids: Ids,
    /// Deadline of each request on the bus (ms); qbAPI uses 4.
    #[cfg_attr(
        feature = "cli",
        arg(long = "timeout-ms", id = "device.timeout_ms", value_name = "MS")
    )]
    pub timeout_ms: f64,
    /// Extra attempts of a request without side effects on the bus (counted, never silent).
    #[cfg_attr(
        feature = "cli",
        arg(long = "retries", id = "device.retries", value_name = "N")
    )]
    pub retries: u32,
    /// The clock of a `virtual` bus: `real` (a pseudo-terminal, in real time) or `virtual`
    /// (in this process, in virtual time: deterministic).
    #[cfg_attr(
        feature = "cli",
        arg(long = "clock", id = "device.clock", value_enum, value_name = "CLOCK")
    )]
    pub clock: Option<BusClock>,
}

impl Default for DeviceConfig {
    fn default() -> Self {
        Self {
            kind: Some(DeviceKind::Sim),
            port: None,
            baud: 2_000_000,
            ids: Ids(vec![1]),
            timeout_ms: 4.0,
            retries: 0,
            clock: None,
        }
    }
}

/// A checked device.
#[derive(Clone, Debug, PartialEq)]
pub enum Target {
    /// The simulator.
    Sim,
    /// A virtual bus in this process with cubes `ids`, at `baud`.
    Virtual {
        /// The cubes (joint i is `ids[i]`).
        ids: Vec<u8>,
        /// Baud rate the virtual bus paces bytes at (and the driver opens it with).
        baud: BaudRate,
        /// Request deadline and retries.
        timeout: Duration,
        /// Extra attempts of a request without side effects.
        retries: u32,
        /// Real or virtual time.
        clock: BusClock,
    },
    /// Cubes on a serial port.
    Serial {
        /// The bus.
        bus: BusOptions,
        /// The cubes (joint i is `ids[i]`).
        ids: Vec<u8>,
    },
}

impl Target {
    /// The kind.
    pub fn kind(&self) -> DeviceKind {
        match self {
            Target::Sim => DeviceKind::Sim,
            Target::Virtual { .. } => DeviceKind::Virtual,
            Target::Serial { .. } => DeviceKind::Serial,
        }
    }

    /// The cube IDs (empty for the simulator).
    pub fn ids(&self) -> &[u8] {
        match self {
            Target::Sim => &[],
            Target::Virtual { ids, .. } | Target::Serial { ids, .. } => ids,
        }
    }

    /// The same experiment against a virtual bus with the same IDs, baud and deadlines (what
    /// `--dry-run` runs instead of real cubes). The simulator and a virtual bus stay as they are.
    pub fn dry_run(&self) -> Target {
        match self {
            Target::Serial { bus, ids } => Target::Virtual {
                ids: ids.clone(),
                baud: bus.baud,
                timeout: bus.timeout,
                retries: bus.retries,
                clock: BusClock::Real,
            },
            other => other.clone(),
        }
    }
}

impl DeviceConfig {
    /// Check the table and name the device; nothing is opened.
    pub fn resolve(&self) -> Result<Target, Invalid> {
        let kind = self.kind.ok_or_else(|| {
            Invalid::new(
                "device.kind",
                "",
                "the [device] table names no device: set kind (--device) to sim, virtual or serial",
            )
        })?;
        let baud = match self.baud {
            2_000_000 => BaudRate::B2000000,
            460_800 => BaudRate::B460800,
            other => {
                return Err(Invalid::new(
                    "device.baud",
                    other,
                    "is not supported: must be 2000000 or 460800",
                ));
            }
        };
        vsa_core::error::positive("device.timeout_ms", self.timeout_ms)?;
        if self.timeout_ms > 10_000.0 {
            return Err(Invalid::new(
                "device.timeout_ms",
                self.timeout_ms,
                "is out of range: must be in (0, 10000]",
            ));
        }
        const MAX_RETRIES: u32 = 10;
        if self.retries > MAX_RETRIES {
            return Err(Invalid::new(
                "device.retries",
                self.retries,
                format!("is out of range: must be in [0, {MAX_RETRIES}]"),
            ));
        }
        let timeout = Duration::from_secs_f64(self.timeout_ms * 1e-3);
        if let Some(clock) = self.clock
            && kind != DeviceKind::Virtual
        {
            return Err(Invalid::new(
                "device.clock",
                clock.name(),
                format!(
                    "is only for virtual devices (device.kind = {}): the simulator has its own \
                     stepped clock and real cubes run in real time; drop it or set kind = \"virtual\"",
                    kind.name()
                ),
            ));
        }
        match (kind, &self.port) {
            (DeviceKind::Serial, None) => Err(Invalid::new(
                "device.port",
                "",
                "a serial device needs a port (--port PATH)",
            )),
            (DeviceKind::Sim | DeviceKind::Virtual, Some(port)) => Err(Invalid::new(
                "device.port",
                port,
                format!(
                    "is only for serial devices (device.kind = {}); drop it or set kind = \"serial\"",
                    kind.name()
                ),
            )),
            (DeviceKind::Sim, None) => Ok(Target::Sim),
            (DeviceKind::Virtual, None) => Ok(Target::Virtual {
                ids: self.ids.0.clone(),
                baud,
                timeout,
                retries: self.retries,
                clock: self.clock.unwrap_or_default(),
            }),
            (DeviceKind::Serial, Some(port)) => Ok(Target::Serial {
                bus: BusOptions {
                    port: port.clone(),
                    baud,
                    timeout,
                    retries: self.retries,
                },
                ids: self.ids.0.clone(),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::from_toml;

    #[test]
    fn no_table_is_the_simulator_and_a_table_must_name_its_device() {
        #[derive(Debug, Default, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        struct C {
            device: DeviceConfig,
        }
        let c: C = from_toml("", "t").expect("empty");
        assert_eq!(c.device.resolve(), Ok(Target::Sim));
        let c: C = from_toml("[device]\nids = [1, 2]\n", "t").expect("parses");
        let e = c.device.resolve().expect_err("no kind");
        assert_eq!(e.key, "device.kind");
        assert!(e.to_string().contains("names no device"), "{e}");
        let c: C = from_toml("[device]\nkind = \"serial\"\n", "t").expect("parses");
        assert_eq!(c.device.resolve().expect_err("no port").key, "device.port");
        let c: C = from_toml("[device]\nkind = \"virtual\"\nbaud = 9600\n", "t").expect("parses");
        let e = c.device.resolve().expect_err("baud");
        assert_eq!(
            e.to_string(),
            "device.baud = 9600 is not supported: must be 2000000 or 460800"
        );
        let e =
            from_toml::<C>("[device]\nkind = \"virtual\"\nids = [1, 1]\n", "t").expect_err("twice");
        assert!(
            e.to_string().contains("device.ids: id 1 appears twice"),
            "{e}"
        );
        let e = from_toml::<C>("[device]\nkind = \"usb\"\n", "t").expect_err("unknown kind");
        assert!(
            e.to_string().contains("device.kind: unknown variant `usb`"),
            "{e}"
        );
    }

    #[test]
    fn the_clock_is_a_virtual_bus_choice() {
        #[derive(Debug, Default, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        struct C {
            device: DeviceConfig,
        }
        let c: C = from_toml("[device]\nkind = \"virtual\"\n", "t").expect("parses");
        match c.device.resolve().expect("valid") {
            Target::Virtual { clock, .. } => assert_eq!(clock, BusClock::Real),
            other => panic!("{other:?}"),
        }
        let c: C =
            from_toml("[device]\nkind = \"virtual\"\nclock = \"virtual\"\n", "t").expect("parses");
        match c.device.resolve().expect("valid") {
            Target::Virtual { clock, .. } => assert_eq!(clock, BusClock::Virtual),
            other => panic!("{other:?}"),
        }
        let c: C =
            from_toml("[device]\nkind = \"sim\"\nclock = \"virtual\"\n", "t").expect("parses");
        let e = c.device.resolve().expect_err("sim");
        assert_eq!(e.key, "device.clock");
        assert!(e.to_string().contains("only for virtual devices"), "{e}");
        let e = from_toml::<C>("[device]\nkind = \"virtual\"\nclock = \"wall\"\n", "t")
            .expect_err("unknown clock");
        assert!(
            e.to_string()
                .contains("device.clock: unknown variant `wall`"),
            "{e}"
        );
    }

    #[test]
    fn a_dry_run_keeps_ids_and_baud_on_a_virtual_bus() {
        let c = DeviceConfig {
            kind: Some(DeviceKind::Serial),
            port: Some("/dev/ttyUSB0".into()),
            ids: "2-3".parse().expect("ids"),
            baud: 460_800,
            ..DeviceConfig::default()
        };
        let t = c.resolve().expect("valid");
        match t.dry_run() {
            Target::Virtual { ids, baud, .. } => {
                assert_eq!(ids, [2, 3]);
                assert_eq!(baud, BaudRate::B460800);
            }
            other => panic!("{other:?}"),
        }
    }
}
