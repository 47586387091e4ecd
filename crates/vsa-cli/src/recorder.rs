//! MCAP recorder: JSON messages with JSON Schema schemas, one file per run.
//!
//! A [`Recorder`] writes an [MCAP](https://mcap.dev) file with `json` messages and `jsonschema`
//! schemas, the layout the architecture notes ask for ("Logs"): joint states use the well-known
//! [`foxglove.JointStates`](foxglove::JOINT_STATES_SCHEMA_NAME) schema so Foxglove shows them
//! with no set-up, log lines use [`foxglove.Log`](foxglove::LOG_SCHEMA_NAME), and the resolved
//! configuration goes in as an MCAP metadata record ([`Recorder::metadata`]).
//!
//! ```no_run
//! use std::collections::BTreeMap;
//! use std::path::Path;
//! use vsa_cli::recorder::{JointStateEntry, JointStatesMsg, Recorder, Timestamp};
//!
//! # fn main() -> Result<(), vsa_cli::recorder::RecorderError> {
//! let mut rec = Recorder::create(Path::new("run.mcap"))?; // fails now if the path is unwritable
//! let joints = rec.joint_states_channel("/qbmove/1/joint_states")?;
//! let config = BTreeMap::from([("toml".to_owned(), "rate_hz = 1000".to_owned())]);
//! rec.metadata("config", &config)?;
//! for tick in 0..1000_u64 {
//!     let t_ns = tick * 1_000_000;
//!     let msg = JointStatesMsg {
//!         timestamp: Timestamp::from_ns(t_ns),
//!         joints: vec![JointStateEntry::new("shaft", 0.1, 0.0, 0.0)],
//!     };
//!     rec.write(joints, t_ns, &msg)?;
//! }
//! let stats = rec.finish()?;
//! assert_eq!(stats.topics["/qbmove/1/joint_states"].message_count, 1000);
//! # Ok(())
//! # }
//! ```
//!
//! # Durability
//!
//! Messages go into chunks, zstd-compressed by default (see [`RecorderOptions`]).
//! [`Recorder::finish`] closes the last chunk, writes the summary section (schemas, channels,
//! statistics, chunk and metadata indexes) and the footer, flushes and syncs the file. If the
//! recorder is dropped without `finish` (an early `?` return, or a panic unwinding through the
//! run loop) its [`Drop`] does the same, ignoring errors, so the file is still a complete,
//! indexed MCAP of what was recorded.
//!
//! A file is left without a summary only if the process ends without running destructors
//! (`SIGKILL`, an unhandled `SIGINT`, `std::process::exit` while the recorder is alive,
//! `panic = "abort"`, power loss) or if writing failed (a full disk); everything up to the last
//! closed chunk is then still recoverable (`mcap recover`). So a binary should catch Ctrl-C and
//! end its loop normally, and drop or finish the recorder before `process::exit`. Call
//! [`Recorder::flush`] to close the current chunk at a checkpoint of your choosing.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// The MCAP schema encoding used for every schema this recorder writes.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// The MCAP message encoding used for every channel this recorder writes.
pub const MESSAGE_ENCODING: &str = "json";

type McapWriter = mcap::Writer<BufWriter<File>>;

/// Identifies a channel of one [`Recorder`]; returned by [`Recorder::channel`].
///
/// A `ChannelId` is only meaningful for the recorder that returned it; passing it to another
/// recorder gives [`RecorderError::UnknownChannel`] (or, if that recorder happens to have a
/// channel with the same number, writes there).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ChannelId(u16);

impl ChannelId {
    /// The MCAP channel id written in the file.
    pub fn get(self) -> u16 {
        self.0
    }
}

/// Chunk compression of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Compression {
    /// zstd at its default level, compressed on the writing thread (no worker threads). JSON
    /// joint states shrink about fivefold for under 1 µs more per message (measured: 4 joints,
    /// 466 bytes per message, 2.3 µs vs 1.4 µs per message in release).
    #[default]
    Zstd,
    /// Chunks stored uncompressed: the least CPU per message, files about five times larger.
    None,
}

/// How a [`Recorder`] lays out its file. `RecorderOptions::default()` is what
/// [`Recorder::create`] uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecorderOptions {
    /// Chunk compression; zstd by default.
    pub compression: Compression,
    /// Uncompressed size at which a chunk is closed and a new one started, in bytes. Smaller
    /// chunks lose less if the process is killed without unwinding, larger ones compress better.
    /// Default 1 MiB (the mcap crate's default), about 2 s of one qbmove's four joint states at
    /// 1 kHz.
    pub chunk_size_bytes: u64,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            compression: Compression::Zstd,
            chunk_size_bytes: 1024 * 1024,
        }
    }
}

/// An error of the recorder. Each variant names the file, topic or schema it concerns; the
/// underlying cause, when there is one, is its [`source`](std::error::Error::source) (print
/// the chain, e.g. with anyhow's `{:#}`, to see the OS reason).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecorderError {
    /// The file could not be created (missing directory, no permission, read-only file system).
    #[error("cannot create MCAP file {}", path.display())]
    Create {
        /// The path that was asked for.
        path: PathBuf,
        /// The OS error.
        source: io::Error,
    },
    /// The MCAP writer failed, usually because the disk is full or the file went away.
    #[error("MCAP error in {} while {context}", path.display())]
    Mcap {
        /// The file being written.
        path: PathBuf,
        /// What the recorder was doing, e.g. `writing a message on /qbmove/1/joint_states`.
        context: String,
        /// The MCAP writer's error.
        source: mcap::McapError,
    },
    /// Flushing or syncing the file at the end failed.
    #[error("I/O error in {} while {context}", path.display())]
    Io {
        /// The file being written.
        path: PathBuf,
        /// What the recorder was doing.
        context: &'static str,
        /// The OS error.
        source: io::Error,
    },
    /// A message (or a schema) could not be serialized to JSON.
    #[error("cannot encode a message for topic {topic} as JSON")]
    Encode {
        /// The topic of the message, or `schema <name>` for a schema.
        topic: String,
        /// serde_json's error.
        source: serde_json::Error,
    },
    /// The channel id was not returned by this recorder.
    #[error("unknown channel id {channel} (not created by this recorder)")]
    UnknownChannel {
        /// The MCAP channel id given.
        channel: u16,
    },
    /// A topic was registered twice with different schemas.
    #[error("topic {topic} already has schema {existing}, cannot register it with {requested}")]
    TopicConflict {
        /// The topic.
        topic: String,
        /// The schema name it was first registered with.
        existing: String,
        /// The schema name asked for now.
        requested: String,
    },
    /// A schema name was registered twice with different JSON schemas.
    #[error("schema {schema_name} was already registered with a different JSON schema")]
    SchemaConflict {
        /// The schema name.
        schema_name: String,
    },
}

/// Counts of what one topic received.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicStats {
    /// The MCAP channel id of the topic.
    pub channel: ChannelId,
    /// The schema name (e.g. `foxglove.JointStates`).
    pub schema_name: String,
    /// Messages written on the topic.
    pub message_count: u64,
}

/// What a recording holds: returned by [`Recorder::finish`] and [`Recorder::stats`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordingStats {
    /// The file written.
    pub path: PathBuf,
    /// Per topic, keyed by topic name (every registered topic, including those without messages).
    pub topics: BTreeMap<String, TopicStats>,
    /// Names of the metadata records written, in order.
    pub metadata_names: Vec<String>,
    /// Messages written on all topics.
    pub message_count: u64,
    /// Smallest and largest message log time in ns, `None` before the first message.
    pub log_time_range_ns: Option<(u64, u64)>,
    /// Size of the finished file in bytes; `None` from [`Recorder::stats`] during recording.
    pub file_size_bytes: Option<u64>,
}

#[derive(Debug)]
struct ChannelState {
    topic: String,
    schema_name: String,
    next_sequence: u32,
    message_count: u64,
}

/// Writes one MCAP file of JSON messages. See the [module documentation](self).
///
/// Dropping a `Recorder` without calling [`finish`](Self::finish) still finalizes the file;
/// errors on that path are ignored because `Drop` cannot report them. Call `finish` to see them.
pub struct Recorder {
    /// `None` only after `finish` or `Drop` took it.
    writer: Option<McapWriter>,
    path: PathBuf,
    /// Schema name -> (MCAP schema id, serialized JSON schema).
    schemas: BTreeMap<String, (u16, Vec<u8>)>,
    /// Topic -> channel.
    topics: BTreeMap<String, ChannelId>,
    /// Indexed by MCAP channel id.
    channels: BTreeMap<u16, ChannelState>,
    metadata_names: Vec<String>,
    log_time_range_ns: Option<(u64, u64)>,
    /// Reused serialization buffer, so a message costs no allocation once it has grown.
    buf: Vec<u8>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("topics", &self.topics)
            .field("finished", &self.writer.is_none())
            .finish_non_exhaustive()
    }
}

impl Recorder {
    /// Creates (or truncates) the file at `path` and writes the MCAP header, with
    /// [`RecorderOptions::default`]. Fails at once, with [`RecorderError::Create`] naming the
    /// path, if the file cannot be created, so a bad path is caught before an experiment runs.
    pub fn create(path: &Path) -> Result<Self, RecorderError> {
        Self::create_with_options(path, &RecorderOptions::default())
    }

    /// Like [`create`](Self::create), with explicit options.
    pub fn create_with_options(
        path: &Path,
        options: &RecorderOptions,
    ) -> Result<Self, RecorderError> {
        let file = File::create(path).map_err(|source| RecorderError::Create {
            path: path.to_owned(),
            source,
        })?;
        let compression = match options.compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::None => None,
        };
        let writer = mcap::WriteOptions::new()
            .compression(compression)
            // No zstd worker threads: they would compete with the control loop for the cores.
            .compression_threads(0)
            .chunk_size(Some(options.chunk_size_bytes.max(1)))
            .library(format!(
                "vsa-cli/{} ({})",
                env!("CARGO_PKG_VERSION"),
                mcap::LIBRARY_IDENTIFIER
            ))
            .create(BufWriter::new(file))
            .map_err(|source| RecorderError::Mcap {
                path: path.to_owned(),
                context: "writing the header".to_owned(),
                source,
            })?;
        Ok(Self {
            writer: Some(writer),
            path: path.to_owned(),
            schemas: BTreeMap::new(),
            topics: BTreeMap::new(),
            channels: BTreeMap::new(),
            metadata_names: Vec::new(),
            log_time_range_ns: None,
            buf: Vec::with_capacity(512),
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Registers `topic` with a JSON message encoding and the JSON Schema `json_schema` named
    /// `schema_name`, and returns its channel id.
    ///
    /// A schema is written once per name; registering the same name again with an identical
    /// schema reuses it, with a different one gives [`RecorderError::SchemaConflict`]. Registering
    /// a topic again with the same schema returns the existing channel; with another schema name
    /// it gives [`RecorderError::TopicConflict`].
    pub fn channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        json_schema: &serde_json::Value,
    ) -> Result<ChannelId, RecorderError> {
        let schema_bytes =
            serde_json::to_vec(json_schema).map_err(|source| RecorderError::Encode {
                topic: format!("schema {schema_name}"),
                source,
            })?;
        if let Some((_, existing)) = self.schemas.get(schema_name)
            && *existing != schema_bytes
        {
            return Err(RecorderError::SchemaConflict {
                schema_name: schema_name.to_owned(),
            });
        }
        if let Some(&id) = self.topics.get(topic) {
            let existing = self
                .channels
                .get(&id.0)
                .map(|c| c.schema_name.as_str())
                .unwrap_or_default();
            if existing == schema_name {
                return Ok(id);
            }
            return Err(RecorderError::TopicConflict {
                topic: topic.to_owned(),
                existing: existing.to_owned(),
                requested: schema_name.to_owned(),
            });
        }

        let path = &self.path;
        let writer = live_writer(&mut self.writer, path)?;
        let schema_id = match self.schemas.get(schema_name) {
            Some(&(id, _)) => id,
            None => {
                let id = writer
                    .add_schema(schema_name, SCHEMA_ENCODING, &schema_bytes)
                    .map_err(|source| RecorderError::Mcap {
                        path: path.clone(),
                        context: format!("adding schema {schema_name}"),
                        source,
                    })?;
                self.schemas
                    .insert(schema_name.to_owned(), (id, schema_bytes));
                id
            }
        };
        let id = writer
            .add_channel(schema_id, topic, MESSAGE_ENCODING, &BTreeMap::new())
            .map_err(|source| RecorderError::Mcap {
                path: path.clone(),
                context: format!("adding channel {topic}"),
                source,
            })?;
        let id = ChannelId(id);
        self.topics.insert(topic.to_owned(), id);
        self.channels.insert(
            id.0,
            ChannelState {
                topic: topic.to_owned(),
                schema_name: schema_name.to_owned(),
                next_sequence: 0,
                message_count: 0,
            },
        );
        Ok(id)
    }

    /// Registers `topic` with the [`foxglove.JointStates`](foxglove::joint_states_json_schema)
    /// schema; write [`JointStatesMsg`]s on it.
    pub fn joint_states_channel(&mut self, topic: &str) -> Result<ChannelId, RecorderError> {
        self.channel(
            topic,
            foxglove::JOINT_STATES_SCHEMA_NAME,
            &foxglove::joint_states_json_schema(),
        )
    }

    /// Registers `topic` with the [`foxglove.Log`](foxglove::log_json_schema) schema; write
    /// [`LogMsg`]s on it.
    pub fn log_channel(&mut self, topic: &str) -> Result<ChannelId, RecorderError> {
        self.channel(
            topic,
            foxglove::LOG_SCHEMA_NAME,
            &foxglove::log_json_schema(),
        )
    }

    /// Serializes `msg` to JSON and writes it on `ch` with log time and publish time
    /// `log_time_ns`. Sequence numbers count up from 0 per channel (wrapping at `u32::MAX`).
    ///
    /// The message is not checked against the channel's schema. serde_json writes non-finite
    /// floats (NaN, ±inf) as `null`.
    pub fn write<T: Serialize + ?Sized>(
        &mut self,
        ch: ChannelId,
        log_time_ns: u64,
        msg: &T,
    ) -> Result<(), RecorderError> {
        let Some(state) = self.channels.get_mut(&ch.0) else {
            return Err(RecorderError::UnknownChannel { channel: ch.0 });
        };
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg).map_err(|source| RecorderError::Encode {
            topic: state.topic.clone(),
            source,
        })?;
        let header = mcap::records::MessageHeader {
            channel_id: ch.0,
            sequence: state.next_sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        let path = &self.path;
        live_writer(&mut self.writer, path)?
            .write_to_known_channel(&header, &self.buf)
            .map_err(|source| RecorderError::Mcap {
                path: path.clone(),
                context: format!("writing a message on {}", state.topic),
                source,
            })?;
        state.next_sequence = state.next_sequence.wrapping_add(1);
        state.message_count += 1;
        self.log_time_range_ns = Some(match self.log_time_range_ns {
            None => (log_time_ns, log_time_ns),
            Some((lo, hi)) => (lo.min(log_time_ns), hi.max(log_time_ns)),
        });
        Ok(())
    }

    /// Writes an MCAP metadata record `name` holding the string map `map` (the CLI stores the
    /// resolved configuration as `config` with keys such as `toml` and `json`). Closes the
    /// current chunk first, as MCAP requires.
    pub fn metadata(
        &mut self,
        name: &str,
        map: &BTreeMap<String, String>,
    ) -> Result<(), RecorderError> {
        let path = &self.path;
        live_writer(&mut self.writer, path)?
            .write_metadata(&mcap::records::Metadata {
                name: name.to_owned(),
                metadata: map.clone(),
            })
            .map_err(|source| RecorderError::Mcap {
                path: path.clone(),
                context: format!("writing metadata {name}"),
                source,
            })?;
        self.metadata_names.push(name.to_owned());
        Ok(())
    }

    /// Closes the current chunk and flushes it to the OS, so everything written so far survives
    /// even a kill without unwinding. Costs a chunk boundary (worse compression) and a system
    /// call; a checkpoint every few seconds is plenty.
    pub fn flush(&mut self) -> Result<(), RecorderError> {
        let path = &self.path;
        live_writer(&mut self.writer, path)?
            .flush()
            .map_err(|source| RecorderError::Mcap {
                path: path.clone(),
                context: "flushing".to_owned(),
                source,
            })
    }

    /// Messages written on `ch` so far, `None` if `ch` is not a channel of this recorder.
    pub fn message_count(&self, ch: ChannelId) -> Option<u64> {
        self.channels.get(&ch.0).map(|c| c.message_count)
    }

    /// The topic of `ch`, `None` if `ch` is not a channel of this recorder.
    pub fn topic(&self, ch: ChannelId) -> Option<&str> {
        self.channels.get(&ch.0).map(|c| c.topic.as_str())
    }

    /// What has been recorded so far (`file_size_bytes` is `None` until the file is finished).
    pub fn stats(&self) -> RecordingStats {
        let topics = self
            .topics
            .iter()
            .filter_map(|(topic, &id)| {
                let c = self.channels.get(&id.0)?;
                Some((
                    topic.clone(),
                    TopicStats {
                        channel: id,
                        schema_name: c.schema_name.clone(),
                        message_count: c.message_count,
                    },
                ))
            })
            .collect::<BTreeMap<_, _>>();
        RecordingStats {
            path: self.path.clone(),
            message_count: topics.values().map(|t| t.message_count).sum(),
            topics,
            metadata_names: self.metadata_names.clone(),
            log_time_range_ns: self.log_time_range_ns,
            file_size_bytes: None,
        }
    }

    /// Closes the last chunk, writes the summary section and footer, flushes and syncs the file,
    /// and returns what was recorded.
    pub fn finish(mut self) -> Result<RecordingStats, RecorderError> {
        let mut stats = self.stats();
        stats.file_size_bytes = Some(finalize(self.writer.take(), &self.path)?);
        Ok(stats)
    }
}

impl Drop for Recorder {
    /// Finalizes the file if [`Recorder::finish`] was not called (also while a panic unwinds),
    /// ignoring errors: there is no one to report them to.
    fn drop(&mut self) {
        let _ = finalize(self.writer.take(), &self.path);
    }
}

/// The writer, or an error if it was already taken (cannot happen through the public API,
/// since `finish` consumes the recorder).
fn live_writer<'a>(
    writer: &'a mut Option<McapWriter>,
    path: &Path,
) -> Result<&'a mut McapWriter, RecorderError> {
    writer.as_mut().ok_or_else(|| RecorderError::Mcap {
        path: path.to_owned(),
        context: "writing to a finished recording".to_owned(),
        source: mcap::McapError::AttemptedWriteAfterFailure,
    })
}

/// Finishes the MCAP, flushes the buffer and syncs the file; returns the file size in bytes.
fn finalize(writer: Option<McapWriter>, path: &Path) -> Result<u64, RecorderError> {
    let Some(mut writer) = writer else {
        return Ok(0);
    };
    writer.finish().map_err(|source| RecorderError::Mcap {
        path: path.to_owned(),
        context: "writing the summary and footer".to_owned(),
        source,
    })?;
    let io_err = |context: &'static str, source: io::Error| RecorderError::Io {
        path: path.to_owned(),
        context,
        source,
    };
    let file = writer
        .into_inner()
        .into_inner()
        .map_err(|e| io_err("flushing", e.into_error()))?;
    file.sync_all().map_err(|e| io_err("syncing", e))?;
    let len = file
        .metadata()
        .map_err(|e| io_err("reading the size", e))?
        .len();
    Ok(len)
}

/// A time stamp as Foxglove schemas write it: seconds and nanoseconds since an epoch (for
/// recordings of this crate, the run's start; the wall clock is never read).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
pub struct Timestamp {
    /// Whole seconds.
    pub sec: u32,
    /// Nanoseconds within the second, `0..1_000_000_000`.
    pub nsec: u32,
}

impl Timestamp {
    /// Splits `t_ns` nanoseconds into seconds and nanoseconds. Times past `u32::MAX` seconds
    /// (year 2106 for a Unix epoch) saturate to `u32::MAX` s, 999 999 999 ns.
    pub fn from_ns(t_ns: u64) -> Self {
        match u32::try_from(t_ns / 1_000_000_000) {
            // The remainder is below 1e9 < u32::MAX, so the cast is exact.
            Ok(sec) => Self {
                sec,
                nsec: (t_ns % 1_000_000_000) as u32,
            },
            Err(_) => Self {
                sec: u32::MAX,
                nsec: 999_999_999,
            },
        }
    }

    /// The time in nanoseconds.
    pub fn to_ns(self) -> u64 {
        u64::from(self.sec) * 1_000_000_000 + u64::from(self.nsec)
    }
}

/// A `foxglove.JointStates` message: the state of a set of joints at one time.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointStatesMsg {
    /// When the joint states were sampled.
    pub timestamp: Timestamp,
    /// One entry per joint.
    pub joints: Vec<JointStateEntry>,
}

/// One joint of a [`JointStatesMsg`] (`foxglove.JointState`). SI units: rad, rad/s, rad/s²,
/// N m for revolute joints. Foxglove asks for NaN where a value is not available; JSON has no
/// NaN, so such values are written as `null`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointStateEntry {
    /// Joint name (`shaft`, `motor_1`, `motor_2`, ...).
    pub name: String,
    /// Position in rad.
    pub position: f64,
    /// Velocity in rad/s.
    pub velocity: f64,
    /// Acceleration in rad/s², left out of the message when `None`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub acceleration: Option<f64>,
    /// Effort (torque) in N m.
    pub effort: f64,
}

impl JointStateEntry {
    /// A joint state without acceleration.
    pub fn new(name: impl Into<String>, position: f64, velocity: f64, effort: f64) -> Self {
        Self {
            name: name.into(),
            position,
            velocity,
            acceleration: None,
            effort,
        }
    }
}

/// Severity of a [`LogMsg`] (`foxglove.LogLevel`), written as its integer value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub enum LogLevel {
    /// 0.
    #[default]
    Unknown = 0,
    /// 1.
    Debug = 1,
    /// 2.
    Info = 2,
    /// 3.
    Warning = 3,
    /// 4.
    Error = 4,
    /// 5.
    Fatal = 5,
}

impl Serialize for LogLevel {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_u8(*self as u8)
    }
}

impl<'de> Deserialize<'de> for LogLevel {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        Ok(match u8::deserialize(deserializer)? {
            1 => Self::Debug,
            2 => Self::Info,
            3 => Self::Warning,
            4 => Self::Error,
            5 => Self::Fatal,
            _ => Self::Unknown,
        })
    }
}

/// A `foxglove.Log` message: one log line.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LogMsg {
    /// When it was logged.
    pub timestamp: Timestamp,
    /// Severity.
    pub level: LogLevel,
    /// The text.
    pub message: String,
    /// Process or node name (e.g. `vsa-cli`, `runner`).
    pub name: String,
    /// Source file.
    pub file: String,
    /// Line in `file`.
    pub line: u32,
}

/// Well-known Foxglove schemas, as JSON Schema.
///
/// Transcribed from Foxglove's generated JSON schemas in
/// <https://github.com/foxglove/foxglove-sdk/tree/main/schemas/jsonschema> (`JointStates.json`,
/// `Log.json`), which supersede the older `foxglove/schemas` repository. The current
/// `foxglove.JointStates` is `{timestamp, joints: [{name, position, velocity, acceleration,
/// effort}]}` (an array of per-joint objects, not ROS's parallel `name`/`position`/... arrays).
/// `foxglove.Log` is given with its long-standing fields only; the SDK's newer optional
/// `message_id` and `lineage` are omitted since this crate never writes them.
pub mod foxglove {
    use serde_json::{Value, json};

    /// Schema name of joint states.
    pub const JOINT_STATES_SCHEMA_NAME: &str = "foxglove.JointStates";
    /// Schema name of log lines.
    pub const LOG_SCHEMA_NAME: &str = "foxglove.Log";

    fn time(description: &str) -> Value {
        json!({
            "type": "object",
            "title": "time",
            "properties": {
                "sec": { "type": "integer", "minimum": 0 },
                "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 }
            },
            "description": description
        })
    }

    /// The JSON Schema of `foxglove.JointStates`, matching
    /// [`JointStatesMsg`](super::JointStatesMsg).
    pub fn joint_states_json_schema() -> Value {
        fn number(what: &str) -> Value {
            json!({
                "type": "number",
                "description": format!(
                    "{what} Use NaN to indicate that the value is not present, in case your \
                     schema does not support optional fields."
                )
            })
        }
        json!({
            "title": JOINT_STATES_SCHEMA_NAME,
            "description": "The state of a set of joints at a given time.",
            "type": "object",
            "properties": {
                "timestamp": time("Timestamp of the joint states"),
                "joints": {
                    "type": "array",
                    "items": {
                        "title": "foxglove.JointState",
                        "description": "The state of a single joint (revolute or prismatic).",
                        "type": "object",
                        "properties": {
                            "name": { "type": "string", "description": "Joint name" },
                            "position": number(
                                "Joint position. Radians for revolute joints, meters for prismatic joints."
                            ),
                            "velocity": number(
                                "Joint velocity. Rad/s for revolute joints, m/s for prismatic joints."
                            ),
                            "acceleration": number(
                                "Joint acceleration. Rad/s² for revolute joints, m/s² for prismatic joints."
                            ),
                            "effort": number(
                                "Joint effort (force or torque). Nm for revolute joints, N for prismatic joints."
                            )
                        },
                        "required": ["name"]
                    },
                    "description": "Joint states"
                }
            },
            "required": ["timestamp", "joints"]
        })
    }

    /// The JSON Schema of `foxglove.Log`, matching [`LogMsg`](super::LogMsg).
    pub fn log_json_schema() -> Value {
        fn level(title: &str, value: u8, description: &str) -> Value {
            json!({ "title": title, "const": value, "description": description })
        }
        json!({
            "title": LOG_SCHEMA_NAME,
            "description": "A log message",
            "type": "object",
            "properties": {
                "timestamp": time("Timestamp of log message"),
                "level": {
                    "title": "foxglove.LogLevel",
                    "description": "Log level",
                    "oneOf": [
                        level("UNKNOWN", 0, "Unknown log level"),
                        level("DEBUG", 1, "Debug log level"),
                        level("INFO", 2, "Info log level"),
                        level("WARNING", 3, "Warning log level"),
                        level("ERROR", 4, "Error log level"),
                        level("FATAL", 5, "Fatal log level")
                    ]
                },
                "message": { "type": "string", "description": "Log message" },
                "name": { "type": "string", "description": "Process or node name" },
                "file": { "type": "string", "description": "Filename" },
                "line": {
                    "type": "integer",
                    "minimum": 0,
                    "description": "Line number in the file"
                }
            },
            "required": ["timestamp", "level", "message", "name", "file", "line"]
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use serde_json::{Value, json};
    use std::collections::HashMap;
    use std::error::Error as _;

    const JOINTS: &str = "/qbmove/1/joint_states";
    const STATE: &str = "/controller/state";
    const LOG: &str = "/log";

    fn joint_states(i: u64) -> JointStatesMsg {
        let t = i as f64 * 1e-3;
        JointStatesMsg {
            timestamp: Timestamp::from_ns(i * 1_000_000),
            joints: vec![
                JointStateEntry::new("shaft", t.sin(), t.cos(), -0.5 * t),
                JointStateEntry {
                    acceleration: Some(-t.sin()),
                    ..JointStateEntry::new("motor_1", 0.25, 0.0, 0.0)
                },
            ],
        }
    }

    fn state_schema() -> Value {
        json!({
            "title": "vsa.ControllerState",
            "type": "object",
            "properties": { "stiffness_nm_per_rad": { "type": "number" } },
            "required": ["stiffness_nm_per_rad"]
        })
    }

    /// Structural JSON Schema check of the subset the Foxglove schemas use: `type`,
    /// `properties` (no extra keys allowed), `items`, `required`, `oneOf` of `const`s.
    fn conforms(value: &Value, schema: &Value) -> Result<(), String> {
        if let Some(options) = schema.get("oneOf").and_then(Value::as_array) {
            return if options.iter().any(|o| o.get("const") == Some(value)) {
                Ok(())
            } else {
                Err(format!("{value} not in oneOf"))
            };
        }
        let ok = match schema.get("type").and_then(Value::as_str) {
            Some("object") => value.is_object(),
            Some("array") => value.is_array(),
            Some("string") => value.is_string(),
            Some("integer") => value.is_u64() || value.is_i64(),
            Some("number") => value.is_number(),
            _ => true,
        };
        if !ok {
            return Err(format!("{value} is not {}", schema["type"]));
        }
        if let (Some(obj), Some(props)) = (value.as_object(), schema.get("properties")) {
            for (k, v) in obj {
                let sub = props.get(k).ok_or(format!("unexpected key {k}"))?;
                conforms(v, sub).map_err(|e| format!("{k}: {e}"))?;
            }
            for r in schema["required"].as_array().into_iter().flatten() {
                let r = r.as_str().unwrap();
                if !obj.contains_key(r) {
                    return Err(format!("missing {r}"));
                }
            }
        }
        if let (Some(arr), Some(items)) = (value.as_array(), schema.get("items")) {
            for v in arr {
                conforms(v, items)?;
            }
        }
        Ok(())
    }

    /// Writes the reference recording used by several tests; returns its path and the directory
    /// that owns it.
    fn write_sample(dir: &Path, n_joint_msgs: u64) -> (PathBuf, RecordingStats) {
        let path = dir.join("sample.mcap");
        let mut rec = Recorder::create(&path).unwrap();
        let joints = rec.joint_states_channel(JOINTS).unwrap();
        let state = rec
            .channel(STATE, "vsa.ControllerState", &state_schema())
            .unwrap();
        let log = rec.log_channel(LOG).unwrap();
        let config = BTreeMap::from([
            ("toml".to_owned(), "rate_hz = 1000\n".to_owned()),
            ("json".to_owned(), r#"{"rate_hz":1000}"#.to_owned()),
        ]);
        rec.metadata("config", &config).unwrap();
        rec.write(
            log,
            0,
            &LogMsg {
                timestamp: Timestamp::from_ns(0),
                level: LogLevel::Info,
                message: "run started".to_owned(),
                name: "vsa-cli".to_owned(),
                file: file!().to_owned(),
                line: line!(),
            },
        )
        .unwrap();
        for i in 0..n_joint_msgs {
            let t_ns = i * 1_000_000;
            rec.write(joints, t_ns, &joint_states(i)).unwrap();
            if i % 10 == 0 {
                rec.write(
                    state,
                    t_ns,
                    &json!({ "stiffness_nm_per_rad": 2.0 + i as f64 }),
                )
                .unwrap();
            }
        }
        assert_eq!(rec.message_count(joints), Some(n_joint_msgs));
        assert_eq!(rec.topic(state), Some(STATE));
        let stats = rec.finish().unwrap();
        (path, stats)
    }

    #[test]
    fn round_trip_through_the_mcap_reader() {
        let dir = tempfile::tempdir().unwrap();
        let n = 3000;
        let (path, stats) = write_sample(dir.path(), n);
        if let Some(out) = std::env::var_os("VSA_RECORDER_SAMPLE_OUT") {
            std::fs::copy(&path, out).unwrap();
        }
        let bytes = std::fs::read(&path).unwrap();

        // What finish() reports.
        assert_eq!(stats.topics[JOINTS].message_count, n);
        assert_eq!(stats.topics[JOINTS].schema_name, "foxglove.JointStates");
        assert_eq!(stats.topics[STATE].message_count, n / 10);
        assert_eq!(stats.topics[LOG].message_count, 1);
        assert_eq!(stats.message_count, n + n / 10 + 1);
        assert_eq!(stats.metadata_names, ["config"]);
        assert_eq!(stats.log_time_range_ns, Some((0, (n - 1) * 1_000_000)));
        assert_eq!(stats.file_size_bytes, Some(bytes.len() as u64));

        // The summary section.
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let by_topic: HashMap<_, _> = summary
            .channels
            .values()
            .map(|c| (c.topic.as_str(), c.clone()))
            .collect();
        assert_eq!(by_topic.len(), 3);
        for (topic, schema) in [
            (JOINTS, "foxglove.JointStates"),
            (STATE, "vsa.ControllerState"),
            (LOG, "foxglove.Log"),
        ] {
            let c = &by_topic[topic];
            assert_eq!(c.message_encoding, "json");
            let s = c.schema.as_ref().unwrap();
            assert_eq!(s.name, schema);
            assert_eq!(s.encoding, "jsonschema");
            let _: Value = serde_json::from_slice(&s.data).unwrap();
        }
        let joint_schema: Value =
            serde_json::from_slice(&by_topic[JOINTS].schema.as_ref().unwrap().data).unwrap();
        assert_eq!(joint_schema, foxglove::joint_states_json_schema());
        let st = summary.stats.as_ref().unwrap();
        assert_eq!(st.message_count, stats.message_count);
        assert_eq!(st.channel_message_counts[&by_topic[JOINTS].id], n);
        assert_eq!(st.metadata_count, 1);
        assert_eq!(summary.metadata_indexes.len(), 1);
        let meta = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
        assert_eq!(meta.name, "config");
        assert_eq!(meta.metadata["toml"], "rate_hz = 1000\n");
        assert!(!summary.chunk_indexes.is_empty());
        assert!(
            summary
                .chunk_indexes
                .iter()
                .all(|c| c.compression == "zstd")
        );

        // Every message, in file order: sequences count up per channel, payloads decode.
        let mut next_seq: HashMap<String, u32> = HashMap::new();
        let mut joints_seen = 0;
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let seq = next_seq.entry(m.channel.topic.clone()).or_insert(0);
            assert_eq!(m.sequence, *seq, "sequence on {}", m.channel.topic);
            *seq += 1;
            assert_eq!(m.log_time, m.publish_time);
            let v: Value = serde_json::from_slice(&m.data).unwrap();
            let schema: Value =
                serde_json::from_slice(&m.channel.schema.as_ref().unwrap().data).unwrap();
            conforms(&v, &schema).unwrap();
            if m.channel.topic == JOINTS {
                let i = u64::from(m.sequence);
                assert_eq!(m.log_time, i * 1_000_000);
                // The payload is exactly what serde_json writes (shortest round-trip floats);
                // compare bytes, since serde_json's default parser may be off by one ulp.
                assert_eq!(*m.data, serde_json::to_vec(&joint_states(i)).unwrap()[..]);
                let back: JointStatesMsg = serde_json::from_value(v).unwrap();
                assert_eq!(back.timestamp, joint_states(i).timestamp);
                assert_eq!(back.joints.len(), 2);
                joints_seen += 1;
            }
        }
        assert_eq!(joints_seen, n);
        assert_eq!(next_seq[STATE] as u64, n / 10);
    }

    #[test]
    fn typed_messages_match_their_schemas() {
        let js = serde_json::to_value(joint_states(1234)).unwrap();
        conforms(&js, &foxglove::joint_states_json_schema()).unwrap();
        assert_eq!(js["timestamp"], json!({ "sec": 1, "nsec": 234_000_000 }));
        assert_eq!(js["joints"][0]["name"], "shaft");
        assert!(js["joints"][0].get("acceleration").is_none());
        let log = LogMsg {
            level: LogLevel::Warning,
            ..LogMsg::default()
        };
        let lv = serde_json::to_value(&log).unwrap();
        conforms(&lv, &foxglove::log_json_schema()).unwrap();
        assert_eq!(lv["level"], 3);
        assert_eq!(serde_json::from_value::<LogMsg>(lv).unwrap(), log);
        // A ROS-style JointState would not pass.
        let ros = json!({ "timestamp": { "sec": 0, "nsec": 0 }, "name": ["a"], "position": [0.0] });
        assert!(conforms(&ros, &foxglove::joint_states_json_schema()).is_err());
    }

    #[test]
    fn recorder_can_move_to_a_logging_thread() {
        fn assert_send<T: Send>() {}
        assert_send::<Recorder>();
        assert_send::<RecorderError>();
    }

    #[test]
    fn timestamps_split_and_saturate() {
        assert_eq!(Timestamp::from_ns(0), Timestamp { sec: 0, nsec: 0 });
        let t = Timestamp::from_ns(12_345_678_901);
        assert_eq!(
            t,
            Timestamp {
                sec: 12,
                nsec: 345_678_901
            }
        );
        assert_eq!(t.to_ns(), 12_345_678_901);
        assert_eq!(
            Timestamp::from_ns(u64::MAX),
            Timestamp {
                sec: u32::MAX,
                nsec: 999_999_999
            }
        );
    }

    fn assert_readable(bytes: &[u8], topic: &str, expected: u64) {
        mcap::read::footer(bytes).unwrap();
        let summary = mcap::Summary::read(bytes).unwrap().unwrap();
        let ch = summary
            .channels
            .values()
            .find(|c| c.topic == topic)
            .unwrap();
        assert_eq!(
            summary.stats.as_ref().unwrap().channel_message_counts[&ch.id],
            expected
        );
        let streamed = mcap::MessageStream::new(bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .filter(|m| m.channel.topic == topic)
            .count();
        assert_eq!(streamed as u64, expected);
    }

    #[test]
    fn drop_without_finish_leaves_a_complete_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("dropped.mcap");
        {
            let mut rec = Recorder::create(&path).unwrap();
            let ch = rec.joint_states_channel(JOINTS).unwrap();
            for i in 0..500 {
                rec.write(ch, i * 1_000_000, &joint_states(i)).unwrap();
            }
        }
        assert_readable(&std::fs::read(&path).unwrap(), JOINTS, 500);
    }

    #[test]
    fn panic_mid_recording_leaves_a_complete_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("panicked.mcap");
        let p = path.clone();
        let result = std::panic::catch_unwind(move || {
            let mut rec = Recorder::create(&p).unwrap();
            let ch = rec.joint_states_channel(JOINTS).unwrap();
            for i in 0..10_000 {
                if i == 777 {
                    panic!("controller diverged (test)");
                }
                rec.write(ch, i * 1_000_000, &joint_states(i)).unwrap();
            }
        });
        assert!(result.is_err());
        assert_readable(&std::fs::read(&path).unwrap(), JOINTS, 777);
    }

    #[test]
    fn small_chunks_and_no_compression() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("plain.mcap");
        let options = RecorderOptions {
            compression: Compression::None,
            chunk_size_bytes: 4096,
        };
        let mut rec = Recorder::create_with_options(&path, &options).unwrap();
        let ch = rec.joint_states_channel(JOINTS).unwrap();
        for i in 0..1000 {
            rec.write(ch, i * 1_000_000, &joint_states(i)).unwrap();
            if i == 500 {
                rec.flush().unwrap();
            }
        }
        let stats = rec.finish().unwrap();
        assert_eq!(stats.topics[JOINTS].message_count, 1000);
        let bytes = std::fs::read(&path).unwrap();
        assert_readable(&bytes, JOINTS, 1000);
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert!(summary.chunk_indexes.len() > 10);
        assert!(
            summary
                .chunk_indexes
                .iter()
                .all(|c| c.compression.is_empty())
        );
    }

    #[test]
    fn unwritable_path_fails_at_create_naming_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no-such-dir").join("run.mcap");
        let err = Recorder::create(&path).unwrap_err();
        let RecorderError::Create {
            path: ref p,
            ref source,
        } = err
        else {
            panic!("expected Create, got {err:?}");
        };
        assert_eq!(p, &path);
        assert_eq!(source.kind(), io::ErrorKind::NotFound);
        let msg = err.to_string();
        assert!(msg.contains(&*path.to_string_lossy()), "{msg}");
        assert!(err.source().is_some());
        // A directory is not a file either.
        assert!(matches!(
            Recorder::create(dir.path()),
            Err(RecorderError::Create { .. })
        ));
    }

    #[test]
    fn channels_and_schemas_are_registered_once() {
        let dir = tempfile::tempdir().unwrap();
        let mut rec = Recorder::create(&dir.path().join("c.mcap")).unwrap();
        let a = rec.joint_states_channel("/a/joint_states").unwrap();
        let b = rec.joint_states_channel("/b/joint_states").unwrap();
        assert_ne!(a, b);
        assert_eq!(rec.joint_states_channel("/a/joint_states").unwrap(), a);
        assert!(matches!(
            rec.log_channel("/a/joint_states"),
            Err(RecorderError::TopicConflict { .. })
        ));
        assert!(matches!(
            rec.channel("/c", "foxglove.JointStates", &json!({"type": "object"})),
            Err(RecorderError::SchemaConflict { .. })
        ));
        assert!(matches!(
            rec.write(ChannelId(999), 0, &json!({})),
            Err(RecorderError::UnknownChannel { channel: 999 })
        ));
        let stats = rec.finish().unwrap();
        assert_eq!(stats.topics.len(), 2);
        let bytes = std::fs::read(&stats.path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.schemas.len(), 1);
        assert_eq!(summary.channels.len(), 2);
    }
}
