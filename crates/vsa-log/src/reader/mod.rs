//! The reader: typed messages of one topic ([`read_topic`]), what a file holds
//! ([`read_summary`]), and every raw message ([`for_each_message`]).
//!
//! Files are read linearly from the start, record by record, never through the summary
//! section, so a file cut short (a killed run: no summary, no footer, an unfinished last chunk)
//! reads like a finished one up to its last complete record, and the result says where it was
//! cut ([`Truncated`]). Anything else that is wrong with the bytes is a [`ReadError`] naming the
//! file, the record and its byte offset; no input makes the reader panic.

mod parse;

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fs::File;
use std::io::{self, BufReader, Read};
use std::path::{Path, PathBuf};

use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

pub use parse::{Corruption, RecordKind};

use crate::config::ConfigRecord;
use crate::message::{Message, SCHEMA_VERSION_KEY};
use crate::topics::Topic;

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// Largest chunk (compressed or not) the reader decompresses: far above the writer's 1 MiB.
const CHUNK_LIMIT_BYTES: usize = 256 << 20;

/// Why a file ends early, in a [`Truncated`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Cut {
    /// The file ends inside the 8-byte MCAP magic (an empty or nearly empty file).
    InMagic,
    /// The file ends where a record should start, before any footer: the writer never finished
    /// (a killed run whose last chunk was just finished).
    NoFooter,
    /// The file ends inside a record's 9-byte opcode and length.
    InRecordHeader,
    /// A record declares more bytes than the file has left.
    RecordPastEnd {
        /// Bytes the record declares.
        declared: u64,
        /// Bytes left in the file.
        available: u64,
    },
    /// A chunk whose length is still the writer's placeholder: the chunk being written when
    /// the process died. Its messages are lost; those of every earlier chunk are read.
    UnfinishedChunk,
    /// The rest of the file is zero bytes (what a file system may leave after a power loss).
    ZeroTail,
    /// The footer is there but not the closing magic.
    NoEndMagic,
}

/// Where and why a file ends early; everything before `offset` was read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{} was cut short at byte {offset}{}: {}", path.display(),
    record.map(|r| format!(" (in a {r})")).unwrap_or_default(), describe_cut(cut))]
pub struct Truncated {
    /// The file.
    pub path: PathBuf,
    /// Byte offset of the first byte that could not be read (the start of the incomplete
    /// record, or the end of the file).
    pub offset: u64,
    /// The incomplete record, when its opcode was read.
    pub record: Option<RecordKind>,
    /// Why.
    pub cut: Cut,
}

fn describe_cut(cut: &Cut) -> String {
    match cut {
        Cut::InMagic => "the file ends inside the MCAP magic".to_owned(),
        Cut::NoFooter => "no footer: the writer did not finish (killed?)".to_owned(),
        Cut::InRecordHeader => "the file ends inside a record's opcode and length".to_owned(),
        Cut::RecordPastEnd {
            declared,
            available,
        } => format!("the record declares {declared} bytes, the file has {available} left"),
        Cut::UnfinishedChunk => {
            "an unfinished chunk (the writer was killed while filling it)".to_owned()
        }
        Cut::ZeroTail => "the rest of the file is zero bytes (power loss?)".to_owned(),
        Cut::NoEndMagic => "the footer is not followed by the MCAP magic".to_owned(),
    }
}

/// An error of the reader. Each variant names the file; those about the bytes name the record
/// and its byte offset.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReadError {
    /// The file could not be opened.
    #[error("cannot open MCAP file {}", path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: io::Error,
    },
    /// Reading failed.
    #[error("cannot read {} at byte {offset}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Where.
        offset: u64,
        /// The OS error.
        source: io::Error,
    },
    /// The file does not start with the MCAP magic.
    #[error("{} is not an MCAP file (no MCAP magic at byte 0)", path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// A record is corrupt. `offset` is the byte offset of the record in the file; for a record
    /// inside a chunk, `offset` is the chunk's and `in_chunk` the record's kind and its offset
    /// in the chunk's uncompressed records.
    #[error("{}: corrupt {record} at byte {offset}{}", path.display(),
        in_chunk.map(|(r, o)| format!(", {r} at byte {o} of its uncompressed records")).unwrap_or_default())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Byte offset of the (outer) record.
        offset: u64,
        /// The (outer) record.
        record: RecordKind,
        /// For a record inside a chunk: its kind and offset within the chunk's records.
        in_chunk: Option<(RecordKind, u64)>,
        /// What is wrong.
        source: Corruption,
    },
    /// The topic asked for is not in the file.
    #[error("{}: no topic {topic} (topics: {}){}", path.display(), topics.join(", "),
        if *truncated { "; the file was cut short, the topic may have been lost with it" } else { "" })]
    NoSuchTopic {
        /// The file.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// The topics the file has.
        topics: Vec<String>,
        /// Whether the file was cut short.
        truncated: bool,
    },
    /// The topic's schema is not the one of the type asked for.
    #[error("{}: topic {topic} (channel record at byte {offset}) has schema {found}, not {expected}", path.display())]
    SchemaMismatch {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Byte offset of the channel record (of its chunk, if inside one).
        offset: u64,
        /// The type's schema name.
        expected: &'static str,
        /// The file's schema name.
        found: String,
    },
    /// The topic was written with a newer version of its schema than this reader knows.
    #[error("{}: topic {topic} (channel record at byte {offset}) has {schema_name} schema version {found}; this reader knows versions up to {supported}: update vsa", path.display())]
    NewerSchema {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Byte offset of the channel record (of its chunk, if inside one).
        offset: u64,
        /// The schema name.
        schema_name: String,
        /// The version in the file.
        found: u32,
        /// The newest version this reader knows.
        supported: u32,
    },
    /// A channel's `schema_version` metadata is not a number.
    #[error("{}: topic {topic} (channel record at byte {offset}) has schema_version {value:?}, not an integer", path.display())]
    BadSchemaVersion {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Byte offset of the channel record (of its chunk, if inside one).
        offset: u64,
        /// The value found.
        value: String,
    },
    /// A message's JSON does not decode as the type asked for.
    #[error("{}: message {sequence} on {topic} (in the record at byte {offset}) does not decode as {schema_name}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Byte offset of the message record (of its chunk, if inside one).
        offset: u64,
        /// The message's sequence number.
        sequence: u32,
        /// The type's schema name.
        schema_name: &'static str,
        /// serde_json's error.
        source: serde_json::Error,
    },
}

/// One decoded message and its MCAP header.
#[derive(Debug, Clone, PartialEq)]
pub struct Stamped<T> {
    /// Log time (ns; for our logs, since the run's start).
    pub log_time_ns: u64,
    /// Publish time (ns).
    pub publish_time_ns: u64,
    /// Sequence number on its channel.
    pub sequence: u32,
    /// The message.
    pub message: T,
}

/// The messages of one topic, from [`read_topic`].
#[derive(Debug, Clone, PartialEq)]
pub struct TopicMessages<T> {
    /// The file.
    pub path: PathBuf,
    /// The topic.
    pub topic: String,
    /// The channel's schema version (`None` for files that do not record one).
    pub schema_version: Option<u32>,
    /// Every message, in file order.
    pub messages: Vec<Stamped<T>>,
    /// `Some` when the file was cut short: the messages are those of its complete records.
    pub truncated: Option<Truncated>,
}

impl<T> TopicMessages<T> {
    /// Whether the file was cut short.
    pub fn is_truncated(&self) -> bool {
        self.truncated.is_some()
    }
}

/// What one topic holds, in a [`LogSummary`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicSummary {
    /// The MCAP channel id.
    pub channel_id: u16,
    /// The schema name (empty without a schema).
    pub schema_name: String,
    /// The schema encoding (`jsonschema`).
    pub schema_encoding: String,
    /// The message encoding (`json`).
    pub message_encoding: String,
    /// The channel's schema version, when it records one.
    pub schema_version: Option<u32>,
    /// The channel metadata.
    pub channel_metadata: BTreeMap<String, String>,
    /// Messages read.
    pub message_count: u64,
    /// Smallest and largest log time (ns), `None` without messages.
    pub log_time_range_ns: Option<(u64, u64)>,
}

/// One chunk of messages, in a [`LogSummary`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChunkSummary {
    /// Byte offset of the chunk record.
    pub offset: u64,
    /// Messages in it.
    pub message_count: u64,
    /// Smallest and largest log time of its messages (ns).
    pub log_time_range_ns: (u64, u64),
}

/// A metadata record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MetadataRecord {
    /// Its name (`config`).
    pub name: String,
    /// Its entries.
    pub entries: BTreeMap<String, String>,
}

/// What a file holds, from [`read_summary`] or [`for_each_message`]: counted from the records
/// themselves (the summary section, if any, is not trusted or needed).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogSummary {
    /// The file.
    pub path: PathBuf,
    /// The writing library (`vsa-log/0.1.0 (mcap-rs-0.26.0)`).
    pub library: String,
    /// Per topic.
    pub topics: BTreeMap<String, TopicSummary>,
    /// Metadata records, in file order.
    pub metadata: Vec<MetadataRecord>,
    /// Messages on all topics.
    pub message_count: u64,
    /// Smallest and largest log time (ns), `None` without messages.
    pub log_time_range_ns: Option<(u64, u64)>,
    /// Chunks read.
    pub chunk_count: u64,
    /// The chunks that hold messages, in file order: where each is and what it holds. A log
    /// written by [`Recorder`](crate::Recorder) has no chunk spanning a second of log time or
    /// more, which is what bounds the loss of a killed run.
    pub chunks: Vec<ChunkSummary>,
    /// `Some` when the file was cut short.
    pub truncated: Option<Truncated>,
    /// The file's size in bytes.
    pub file_size_bytes: u64,
}

impl LogSummary {
    /// The first metadata record named `name`.
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .find(|m| m.name == name)
            .map(|m| &m.entries)
    }

    /// The resolved configuration ([`ConfigRecord`]), if the file has one.
    pub fn config(&self) -> Option<ConfigRecord> {
        self.metadata(ConfigRecord::NAME)
            .map(|m| ConfigRecord::from_entries(m.clone()))
    }

    /// Messages per topic.
    pub fn message_counts(&self) -> BTreeMap<String, u64> {
        self.topics
            .iter()
            .map(|(t, s)| (t.clone(), s.message_count))
            .collect()
    }
}

/// A message as stored, with its channel, given to [`for_each_message`]'s callback.
#[derive(Debug, Clone, Copy)]
pub struct RawMessage<'a> {
    /// The topic.
    pub topic: &'a str,
    /// The schema name (empty without a schema).
    pub schema_name: &'a str,
    /// The schema's bytes (the JSON Schema).
    pub schema: &'a [u8],
    /// The channel's schema version, when it records one.
    pub schema_version: Option<u32>,
    /// The message encoding (`json`).
    pub message_encoding: &'a str,
    /// Sequence number.
    pub sequence: u32,
    /// Log time (ns).
    pub log_time_ns: u64,
    /// Publish time (ns).
    pub publish_time_ns: u64,
    /// The payload (JSON text for our logs).
    pub data: &'a [u8],
}

/// Reads every message of `topic` as `T`: `read_topic::<JointStates>(path, "/qbmove/1/joint_states")`,
/// or with a typed topic `read_topic(path, &topic)`.
///
/// Refuses a topic whose schema is not `T`'s ([`ReadError::SchemaMismatch`]) or whose schema
/// version is newer than `T::SCHEMA_VERSION` ([`ReadError::NewerSchema`]). A file cut short
/// gives the messages of its complete records and [`TopicMessages::truncated`].
pub fn read_topic<T: Message>(
    path: impl AsRef<Path>,
    topic: impl Into<Topic<T>>,
) -> Result<TopicMessages<T>, ReadError> {
    let path = path.as_ref();
    let topic: Topic<T> = topic.into();
    let topic = topic.name();
    let (mut found, all_topics, truncated) = read_selected::<T>(path, &mut |t| t == topic)?;
    match found.pop() {
        Some(messages) => Ok(messages),
        None => Err(ReadError::NoSuchTopic {
            path: path.to_owned(),
            topic: topic.to_owned(),
            topics: all_topics.into_iter().collect(),
            truncated,
        }),
    }
}

/// Reads, in one pass over the file, every topic whose name `select` accepts, each as `T`,
/// in the order their channels appear: `read_topics::<Stiffness>(path, |t| t.ends_with("/stiffness"))`.
/// A file without such a topic gives an empty list (not an error).
///
/// Refuses a selected topic whose schema is not `T`'s ([`ReadError::SchemaMismatch`]) or whose
/// schema version is newer than `T::SCHEMA_VERSION` ([`ReadError::NewerSchema`]), like
/// [`read_topic`]; a file cut short gives each topic's messages of its complete records and
/// [`TopicMessages::truncated`].
pub fn read_topics<T: Message>(
    path: impl AsRef<Path>,
    mut select: impl FnMut(&str) -> bool,
) -> Result<Vec<TopicMessages<T>>, ReadError> {
    read_selected::<T>(path.as_ref(), &mut select).map(|(found, _, _)| found)
}

/// What [`read_selected`] found: the selected topics' messages, every topic of the file, and
/// whether it was cut short.
type Selected<T> = (Vec<TopicMessages<T>>, BTreeSet<String>, bool);

/// The selected topics' messages, every topic of the file, and whether it was cut short.
fn read_selected<T: Message>(
    path: &Path,
    select: &mut dyn FnMut(&str) -> bool,
) -> Result<Selected<T>, ReadError> {
    // Channel id -> index into `found`.
    let mut ids: HashMap<u16, usize> = HashMap::new();
    let mut found: Vec<TopicMessages<T>> = Vec::new();
    let mut all_topics = BTreeSet::new();
    let end = scan(path, &mut |event| {
        match event {
            Event::Channel { channel, offset } => {
                all_topics.insert(channel.topic.clone());
                if !select(&channel.topic) {
                    return Ok(());
                }
                let topic = &channel.topic;
                if channel.schema_name != T::SCHEMA_NAME {
                    return Err(ReadError::SchemaMismatch {
                        path: path.to_owned(),
                        topic: topic.to_owned(),
                        offset,
                        expected: T::SCHEMA_NAME,
                        found: channel.schema_name.clone(),
                    });
                }
                let v = channel.schema_version(path, offset)?;
                if let Some(found) = v
                    && found > T::SCHEMA_VERSION
                {
                    return Err(ReadError::NewerSchema {
                        path: path.to_owned(),
                        topic: topic.to_owned(),
                        offset,
                        schema_name: channel.schema_name.clone(),
                        found,
                        supported: T::SCHEMA_VERSION,
                    });
                }
                // Two channels on one topic (not written by us) share its entry.
                let index = match found.iter().position(|m| &m.topic == topic) {
                    Some(i) => i,
                    None => {
                        found.push(TopicMessages {
                            path: path.to_owned(),
                            topic: topic.to_owned(),
                            schema_version: v,
                            messages: Vec::new(),
                            truncated: None,
                        });
                        found.len() - 1
                    }
                };
                ids.insert(channel.id, index);
            }
            Event::Message {
                channel,
                message,
                offset,
                ..
            } => {
                if let Some(&index) = ids.get(&channel.id) {
                    let decoded = serde_json::from_slice::<T>(message.data).map_err(|source| {
                        ReadError::Decode {
                            path: path.to_owned(),
                            topic: channel.topic.clone(),
                            offset,
                            sequence: message.sequence,
                            schema_name: T::SCHEMA_NAME,
                            source,
                        }
                    })?;
                    found[index].messages.push(Stamped {
                        log_time_ns: message.log_time,
                        publish_time_ns: message.publish_time,
                        sequence: message.sequence,
                        message: decoded,
                    });
                }
            }
            _ => {}
        }
        Ok(())
    })?;
    let truncated = end.truncated.is_some();
    for m in &mut found {
        m.truncated.clone_from(&end.truncated);
    }
    Ok((found, all_topics, truncated))
}

/// What the file holds: topics with their schemas, versions and message counts, metadata
/// (the [`config`](LogSummary::config)), and whether it was cut short. Reads the whole file
/// (decompressing every chunk) and decodes no message.
pub fn read_summary(path: impl AsRef<Path>) -> Result<LogSummary, ReadError> {
    for_each_message(path, |_| {})
}

/// Calls `f` with every message of the file, in file order, and returns the file's
/// [`LogSummary`]. For checks that need every payload (schema validation, Python bindings).
pub fn for_each_message(
    path: impl AsRef<Path>,
    mut f: impl FnMut(RawMessage<'_>),
) -> Result<LogSummary, ReadError> {
    let path = path.as_ref();
    let mut topics: BTreeMap<String, TopicSummary> = BTreeMap::new();
    let mut by_id: HashMap<u16, String> = HashMap::new();
    let mut metadata = Vec::new();
    let mut message_count = 0;
    let mut range: Option<(u64, u64)> = None;
    let mut chunks: Vec<ChunkSummary> = Vec::new();
    let widen = |r: &mut Option<(u64, u64)>, t: u64| {
        *r = Some(r.map_or((t, t), |(lo, hi)| (lo.min(t), hi.max(t))));
    };
    let end = scan(path, &mut |event| {
        match event {
            Event::Channel { channel, offset } => {
                let version = channel.schema_version(path, offset)?;
                by_id.insert(channel.id, channel.topic.clone());
                topics
                    .entry(channel.topic.clone())
                    .or_insert_with(|| TopicSummary {
                        channel_id: channel.id,
                        schema_name: channel.schema_name.clone(),
                        schema_encoding: channel.schema_encoding.clone(),
                        message_encoding: channel.message_encoding.clone(),
                        schema_version: version,
                        channel_metadata: channel.metadata.clone(),
                        message_count: 0,
                        log_time_range_ns: None,
                    });
            }
            Event::Message {
                channel,
                message,
                offset,
                in_chunk,
            } => {
                message_count += 1;
                widen(&mut range, message.log_time);
                if in_chunk {
                    let t = message.log_time;
                    match chunks.last_mut() {
                        Some(c) if c.offset == offset => {
                            c.message_count += 1;
                            c.log_time_range_ns.0 = c.log_time_range_ns.0.min(t);
                            c.log_time_range_ns.1 = c.log_time_range_ns.1.max(t);
                        }
                        _ => chunks.push(ChunkSummary {
                            offset,
                            message_count: 1,
                            log_time_range_ns: (t, t),
                        }),
                    }
                }
                if let Some(t) = by_id.get(&channel.id).and_then(|t| topics.get_mut(t)) {
                    t.message_count += 1;
                    widen(&mut t.log_time_range_ns, message.log_time);
                }
                f(RawMessage {
                    topic: &channel.topic,
                    schema_name: &channel.schema_name,
                    schema: &channel.schema,
                    schema_version: channel.version,
                    message_encoding: &channel.message_encoding,
                    sequence: message.sequence,
                    log_time_ns: message.log_time,
                    publish_time_ns: message.publish_time,
                    data: message.data,
                });
            }
            Event::Metadata { name, entries } => metadata.push(MetadataRecord { name, entries }),
        }
        Ok(())
    })?;
    Ok(LogSummary {
        path: path.to_owned(),
        library: end.library,
        topics,
        metadata,
        message_count,
        log_time_range_ns: range,
        chunk_count: end.chunks,
        chunks,
        truncated: end.truncated,
        file_size_bytes: end.file_size,
    })
}

/// A channel as defined in the file, with its schema.
#[derive(Debug)]
struct ChannelDef {
    id: u16,
    topic: String,
    message_encoding: String,
    metadata: BTreeMap<String, String>,
    schema_name: String,
    schema_encoding: String,
    schema: Vec<u8>,
    /// `schema_version` parsed, `None` when absent or not a number (see `schema_version`).
    version: Option<u32>,
}

impl ChannelDef {
    fn schema_version(&self, path: &Path, offset: u64) -> Result<Option<u32>, ReadError> {
        self.metadata
            .get(SCHEMA_VERSION_KEY)
            .map(|v| {
                v.trim().parse().map_err(|_| ReadError::BadSchemaVersion {
                    path: path.to_owned(),
                    topic: self.topic.clone(),
                    offset,
                    value: v.clone(),
                })
            })
            .transpose()
    }
}

enum Event<'a> {
    /// A channel, the first time it is defined.
    Channel {
        channel: &'a ChannelDef,
        offset: u64,
    },
    /// A message; `offset` is its record's (or its chunk's) byte offset.
    Message {
        channel: &'a ChannelDef,
        message: parse::MessageRecord<'a>,
        offset: u64,
        in_chunk: bool,
    },
    Metadata {
        name: String,
        entries: BTreeMap<String, String>,
    },
}

struct ScanEnd {
    truncated: Option<Truncated>,
    library: String,
    chunks: u64,
    file_size: u64,
}

/// The state of a linear read: definitions seen so far.
struct Scanner<'p> {
    path: &'p Path,
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    channels: HashMap<u16, ChannelDef>,
}

/// Where a record sits: the outer record's offset and kind, and for a record inside a chunk,
/// its kind and offset in the chunk's records.
#[derive(Clone, Copy)]
struct At {
    offset: u64,
    record: RecordKind,
    in_chunk: Option<(RecordKind, u64)>,
}

impl Scanner<'_> {
    fn corrupt(&self, at: At, source: Corruption) -> ReadError {
        ReadError::Corrupt {
            path: self.path.to_owned(),
            offset: at.offset,
            record: at.record,
            in_chunk: at.in_chunk,
            source,
        }
    }

    /// Handles one record found at the top level or inside a chunk (schema, channel, message,
    /// metadata; the others carry nothing the reader needs).
    fn record(
        &mut self,
        opcode: u8,
        body: &[u8],
        at: At,
        visit: &mut dyn FnMut(Event<'_>) -> Result<(), ReadError>,
    ) -> Result<(), ReadError> {
        match RecordKind(opcode) {
            RecordKind::SCHEMA => {
                let s = parse::schema(body).map_err(|e| self.corrupt(at, e))?;
                self.schemas.entry(s.id).or_insert_with(|| {
                    (s.name.to_owned(), s.encoding.to_owned(), s.data.to_owned())
                });
            }
            RecordKind::CHANNEL => {
                let c = parse::channel(body).map_err(|e| self.corrupt(at, e))?;
                if self.channels.contains_key(&c.id) {
                    return Ok(());
                }
                let (schema_name, schema_encoding, schema) = if c.schema_id == 0 {
                    Default::default()
                } else {
                    match self.schemas.get(&c.schema_id) {
                        Some(s) => s.clone(),
                        None => {
                            return Err(self.corrupt(
                                at,
                                Corruption::UnknownSchema {
                                    schema_id: c.schema_id,
                                },
                            ));
                        }
                    }
                };
                let version = c
                    .metadata
                    .get(SCHEMA_VERSION_KEY)
                    .and_then(|v| v.trim().parse().ok());
                let def = ChannelDef {
                    version,
                    id: c.id,
                    topic: c.topic.to_owned(),
                    message_encoding: c.message_encoding.to_owned(),
                    metadata: c.metadata,
                    schema_name,
                    schema_encoding,
                    schema,
                };
                let def = self.channels.entry(c.id).or_insert(def);
                visit(Event::Channel {
                    channel: def,
                    offset: at.offset,
                })?;
            }
            RecordKind::MESSAGE => {
                let m = parse::message(body).map_err(|e| self.corrupt(at, e))?;
                let Some(channel) = self.channels.get(&m.channel_id) else {
                    return Err(self.corrupt(
                        at,
                        Corruption::UnknownChannel {
                            channel_id: m.channel_id,
                        },
                    ));
                };
                visit(Event::Message {
                    channel,
                    message: m,
                    offset: at.offset,
                    in_chunk: at.in_chunk.is_some(),
                })?;
            }
            RecordKind::METADATA if at.in_chunk.is_none() => {
                let (name, entries) = parse::metadata(body).map_err(|e| self.corrupt(at, e))?;
                visit(Event::Metadata { name, entries })?;
            }
            _ => {}
        }
        Ok(())
    }

    /// Decompresses a chunk record (`record` = opcode, length and body) with mcap's sans-io
    /// reader, checking its CRC before anything inside is used, and handles its records.
    fn chunk(
        &mut self,
        record: &[u8],
        offset: u64,
        visit: &mut dyn FnMut(Event<'_>) -> Result<(), ReadError>,
    ) -> Result<(), ReadError> {
        let outer = At {
            offset,
            record: RecordKind::CHUNK,
            in_chunk: None,
        };
        let mut reader = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_skip_start_magic(true)
                .with_skip_end_magic(true)
                .with_prevalidate_chunk_crcs(true)
                .with_record_length_limit(CHUNK_LIMIT_BYTES),
        );
        let mut input = record;
        let mut inner_offset = 0u64;
        while let Some(event) = reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = need.min(input.len());
                    reader.insert(n).copy_from_slice(&input[..n]);
                    reader.notify_read(n);
                    input = &input[n..];
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    let at = At {
                        in_chunk: Some((RecordKind(opcode), inner_offset)),
                        ..outer
                    };
                    inner_offset += 9 + data.len() as u64;
                    // The borrow of `reader` ends with this record; copy nothing.
                    let data: &[u8] = data;
                    self.record(opcode, data, at, visit)?;
                }
                Err(e) => return Err(self.corrupt(outer, Corruption::Chunk(e))),
            }
        }
        Ok(())
    }
}

/// Reads `buf.len()` bytes or up to the end of the file; returns how many were read.
fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Whether every remaining byte of `r` is zero.
fn rest_is_zero(r: &mut impl Read) -> io::Result<bool> {
    let mut buf = [0u8; 8192];
    loop {
        let n = read_up_to(r, &mut buf)?;
        if buf[..n].iter().any(|&b| b != 0) {
            return Ok(false);
        }
        if n < buf.len() {
            return Ok(true);
        }
    }
}

/// The linear read: record by record from the magic to the footer (or the cut).
fn scan(
    path: &Path,
    visit: &mut dyn FnMut(Event<'_>) -> Result<(), ReadError>,
) -> Result<ScanEnd, ReadError> {
    let file = File::open(path).map_err(|source| ReadError::Open {
        path: path.to_owned(),
        source,
    })?;
    let io_err = |offset: u64, source: io::Error| ReadError::Io {
        path: path.to_owned(),
        offset,
        source,
    };
    let file_size = file.metadata().map_err(|e| io_err(0, e))?.len();
    let mut r = BufReader::with_capacity(1 << 16, file);
    let mut end = ScanEnd {
        truncated: None,
        library: String::new(),
        chunks: 0,
        file_size,
    };
    let cut = |offset: u64, record: Option<RecordKind>, cut: Cut| {
        Some(Truncated {
            path: path.to_owned(),
            offset,
            record,
            cut,
        })
    };

    let mut magic = [0u8; 8];
    let n = read_up_to(&mut r, &mut magic).map_err(|e| io_err(0, e))?;
    if magic[..n] != MAGIC[..n] {
        return Err(ReadError::NotMcap {
            path: path.to_owned(),
        });
    }
    if n < MAGIC.len() {
        end.truncated = cut(n as u64, None, Cut::InMagic);
        return Ok(end);
    }

    let mut scanner = Scanner {
        path,
        schemas: HashMap::new(),
        channels: HashMap::new(),
    };
    let mut pos = MAGIC.len() as u64;
    // The record being read: opcode, length and body (the chunk decoder wants all three).
    let mut rec: Vec<u8> = Vec::new();
    loop {
        let mut head = [0u8; 9];
        let n = read_up_to(&mut r, &mut head).map_err(|e| io_err(pos, e))?;
        if n == 0 {
            end.truncated = cut(pos, None, Cut::NoFooter);
            return Ok(end);
        }
        let kind = RecordKind(head[0]);
        if head[0] == 0 && head[..n].iter().all(|&b| b == 0) {
            if rest_is_zero(&mut r).map_err(|e| io_err(pos, e))? {
                end.truncated = cut(pos, None, Cut::ZeroTail);
                return Ok(end);
            }
            return Err(ReadError::Corrupt {
                path: path.to_owned(),
                offset: pos,
                record: kind,
                in_chunk: None,
                source: Corruption::InvalidOpcode,
            });
        }
        if n < head.len() {
            end.truncated = cut(pos, Some(kind), Cut::InRecordHeader);
            return Ok(end);
        }
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&head[1..]);
        let len = u64::from_le_bytes(len_bytes);
        let available = file_size.saturating_sub(pos + 9);
        if kind == RecordKind::CHUNK && len == u64::MAX {
            end.truncated = cut(pos, Some(kind), Cut::UnfinishedChunk);
            return Ok(end);
        }
        if len > available {
            end.truncated = cut(
                pos,
                Some(kind),
                Cut::RecordPastEnd {
                    declared: len,
                    available,
                },
            );
            return Ok(end);
        }
        // `len <= available <= file_size`, which fits in memory's address space on 64-bit.
        let Ok(body_len) = usize::try_from(len) else {
            end.truncated = cut(
                pos,
                Some(kind),
                Cut::RecordPastEnd {
                    declared: len,
                    available,
                },
            );
            return Ok(end);
        };
        rec.clear();
        rec.extend_from_slice(&head);
        rec.resize(9 + body_len, 0);
        let got = read_up_to(&mut r, &mut rec[9..]).map_err(|e| io_err(pos, e))?;
        if got < body_len {
            // The file shrank while being read.
            end.truncated = cut(
                pos,
                Some(kind),
                Cut::RecordPastEnd {
                    declared: len,
                    available: got as u64,
                },
            );
            return Ok(end);
        }
        let at = At {
            offset: pos,
            record: kind,
            in_chunk: None,
        };
        let handled = handle(&mut scanner, &mut end, kind, &rec, at, visit);
        match handled {
            Ok(Some(())) => {
                // The footer: the closing magic must follow.
                let mut tail = [0u8; 8];
                let n = read_up_to(&mut r, &mut tail).map_err(|e| io_err(pos, e))?;
                if tail[..n] != MAGIC[..n] {
                    return Err(scanner.corrupt(at, Corruption::BadEndMagic));
                }
                if n < tail.len() {
                    end.truncated = cut(pos + 9 + len + n as u64, None, Cut::NoEndMagic);
                }
                return Ok(end);
            }
            Ok(None) => {}
            // A power loss can leave the blocks of a record that was being written as zeros: a
            // record that fails where the file's trailing run of zeros begins is a cut, not
            // corruption.
            Err(e @ ReadError::Corrupt { .. }) => {
                let record_end = pos + 9 + len;
                let zeros_from =
                    zero_tail_start(r.get_mut(), file_size).map_err(|e| io_err(pos, e))?;
                if file_size - zeros_from >= MIN_ZERO_TAIL_BYTES && zeros_from < record_end {
                    end.truncated = cut(pos, Some(kind), Cut::ZeroTail);
                    return Ok(end);
                }
                return Err(e);
            }
            Err(e) => return Err(e),
        }
        pos += 9 + len;
    }
}

/// A trailing run of zeros at least this long is taken for a power loss's unwritten blocks
/// (shorter ones occur naturally: the high bytes of a final offset field).
const MIN_ZERO_TAIL_BYTES: u64 = 64;

/// Where the run of zero bytes that ends the file begins (`size` if the last byte is not zero).
fn zero_tail_start(f: &mut File, size: u64) -> io::Result<u64> {
    use std::io::{Seek, SeekFrom};
    let mut buf = vec![0u8; 8192];
    let mut end = size;
    while end > 0 {
        let start = end.saturating_sub(buf.len() as u64);
        let n = (end - start) as usize;
        f.seek(SeekFrom::Start(start))?;
        f.read_exact(&mut buf[..n])?;
        if let Some(i) = buf[..n].iter().rposition(|&b| b != 0) {
            return Ok(start + i as u64 + 1);
        }
        end = start;
    }
    Ok(0)
}

/// Handles one top-level record: `Some(())` when the file ends here (the footer).
fn handle(
    scanner: &mut Scanner<'_>,
    end: &mut ScanEnd,
    kind: RecordKind,
    rec: &[u8],
    at: At,
    visit: &mut dyn FnMut(Event<'_>) -> Result<(), ReadError>,
) -> Result<Option<()>, ReadError> {
    let body = &rec[9..];
    match kind {
        RecordKind::HEADER => {
            end.library = parse::header(body).map_err(|e| scanner.corrupt(at, e))?;
        }
        RecordKind::CHUNK => {
            parse::chunk_header(body).map_err(|e| scanner.corrupt(at, e))?;
            scanner.chunk(rec, at.offset, visit)?;
            end.chunks += 1;
        }
        RecordKind::FOOTER => return Ok(Some(())),
        _ => scanner.record(kind.opcode(), body, at, visit)?,
    }
    Ok(None)
}
