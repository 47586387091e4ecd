//! The log format of `vsa`: [MCAP](https://mcap.dev) files of JSON messages with JSON Schema
//! schemas, written and read through typed messages.
//!
//! - [`Message`]: a Rust type with its schema name, JSON Schema and schema version; the
//!   [`messages`] we write (`foxglove.JointStates` and `foxglove.Log` with Foxglove's official
//!   schemas, our own `vsa.*` types), and the resolved configuration as a metadata record
//!   ([`ConfigRecord`]).
//! - [`topics`]: typed topic names, namespaced per device (`/qbmove/1/joint_states`,
//!   `/sim/joint_1/stiffness`).
//! - [`Recorder`]: the writer, with typed [`Channel<T>`]s (a topic takes only its own type), a
//!   chunk finished at least once per second of log time (a killed run loses at most about a
//!   second: see [Durability](Recorder#durability)), `null` never written.
//! - The reader: [`read_topic`] (typed messages of one topic), [`read_topics`] (of every
//!   topic a predicate selects, in one pass), [`read_summary`] (topics, counts,
//!   metadata), [`for_each_message`] (raw payloads); linear, so a log cut short reads up to its
//!   last complete chunk and says so ([`Truncated`]); typed errors ([`ReadError`]) naming the
//!   file, the record and the byte offset.
//!
//! The topics and schemas the CLI writes are documented in `docs/log-topics.md`.
//!
//! # Writing a log
//!
//! ```
//! use vsa_log::topics::{self, Device, JOINT_STATES};
//! use vsa_log::{ConfigRecord, JointState, JointStates, Log, LogLevel, Recorder, Timestamp};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let dir = tempfile::tempdir()?;
//! # let path = dir.path().join("run.mcap");
//! let mut rec = Recorder::create(&path)?; // fails now if the path is unwritable
//! rec.config(&ConfigRecord::new().with("toml", "rate_hz = 1000").with("experiment", "demo"))?;
//! let joints = rec.channel(&topics::device_topic(Device::Qbmove { id: 1 }, JOINT_STATES))?;
//! let log = rec.channel(&topics::log())?;
//! for tick in 0..3000_u64 {
//!     let t_ns = tick * 1_000_000; // 3 s at 1 kHz: chunks are finished at 1 s and 2 s
//!     let msg = JointStates {
//!         timestamp: Timestamp::from_ns(t_ns),
//!         joints: vec![
//!             JointState::named("shaft").position(0.1).velocity(0.0),
//!             // Not measured: left out of the message, never `null`.
//!             JointState::named("motor_1").position(0.2).velocity(f64::NAN),
//!         ],
//!     };
//!     rec.write(joints, t_ns, &msg)?;
//! }
//! rec.write(log, 2_999_000_000, &Log {
//!     timestamp: Timestamp::from_ns(2_999_000_000),
//!     level: LogLevel::Info,
//!     message: "done".into(),
//!     name: "demo".into(),
//!     file: file!().into(),
//!     line: line!(),
//! })?;
//! let stats = rec.finish()?;
//! assert_eq!(stats.topics["/qbmove/1/joint_states"].message_count, 3000);
//! # Ok(())
//! # }
//! ```
//!
//! # Reading it back
//!
//! ```
//! use vsa_log::{JointStates, read_summary, read_topic};
//! # use vsa_log::{Recorder, Timestamp};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let dir = tempfile::tempdir()?;
//! # let path = dir.path().join("run.mcap");
//! # let mut rec = Recorder::create(&path)?;
//! # rec.config(&vsa_log::ConfigRecord::new().with("experiment", "demo"))?;
//! # let ch = rec.channel::<JointStates>("/qbmove/1/joint_states")?;
//! # for i in 0..3000_u64 { rec.write(ch, i * 1_000_000, &JointStates { timestamp: Timestamp::from_ns(i * 1_000_000), joints: vec![] })?; }
//! # rec.finish()?;
//!
//! let joints = read_topic::<JointStates>(&path, "/qbmove/1/joint_states")?;
//! assert_eq!(joints.messages.len(), 3000);
//! assert_eq!(joints.messages[1000].log_time_ns, 1_000_000_000);
//! assert!(joints.truncated.is_none()); // a finished file
//!
//! let summary = read_summary(&path)?;
//! assert_eq!(summary.topics["/qbmove/1/joint_states"].schema_name, "foxglove.JointStates");
//! assert_eq!(summary.topics["/qbmove/1/joint_states"].schema_version, Some(1));
//! assert_eq!(summary.config().and_then(|c| c.get("experiment").map(str::to_owned)).as_deref(), Some("demo"));
//! # Ok(())
//! # }
//! ```
//!
//! A file cut short (the process was killed) reads the same way, with fewer messages and
//! `truncated: Some(Truncated { offset, cut, .. })` telling where it ends.

pub mod config;
pub mod message;
pub mod messages;
mod reader;
pub mod topics;
mod writer;

pub use config::ConfigRecord;
pub use message::{MESSAGE_ENCODING, Message, SCHEMA_ENCODING, SCHEMA_VERSION_KEY, Timestamp};
pub use messages::{
    DampSummary, EnergyCostSample, EnergyJoint, EnergySample, EnergySummary, IlcIteration,
    IlcSample, Impact, ImpactKind, JointState, JointStates, KickInput, KickPlanSample, KickSummary,
    KickSwitch, Log, LogLevel, Stiffness, StiffnessSwitch, ThrowPlanSample, ThrowSummary,
};
pub use messages::{LoopTiming, PlaySummary};
pub use reader::{
    ChunkSummary, Corruption, Cut, LogSummary, MetadataRecord, RawMessage, ReadError, RecordKind,
    Stamped, TopicMessages, TopicSummary, Truncated, for_each_message, read_summary, read_topic,
    read_topics,
};
pub use writer::{
    Channel, Compression, Recorder, RecorderOptions, RecordingStats, TopicStats, WriteError,
};
