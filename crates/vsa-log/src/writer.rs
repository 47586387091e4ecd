//! The [`Recorder`]: one MCAP file of typed JSON messages, with chunks finished at least once
//! per second of log time so that a killed process loses at most about a second.

use std::cell::Cell;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use crate::config::ConfigRecord;
use crate::message::{MESSAGE_ENCODING, Message, SCHEMA_ENCODING, SCHEMA_VERSION_KEY};
use crate::topics::Topic;

type McapWriter = mcap::Writer<BufWriter<File>>;

/// Gives every recorder its own number, so a channel of one recorder is refused by another.
static NEXT_RECORDER: AtomicU64 = AtomicU64::new(1);

/// A typed channel of one [`Recorder`]: takes only messages of type `T`
/// ([`Recorder::write`]). Returned by [`Recorder::channel`]; cheap to copy.
pub struct Channel<T> {
    recorder: u64,
    index: usize,
    _message: PhantomData<fn(&T)>,
}

impl<T> Clone for Channel<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Channel<T> {}

impl<T> PartialEq for Channel<T> {
    fn eq(&self, other: &Self) -> bool {
        self.recorder == other.recorder && self.index == other.index
    }
}

impl<T> Eq for Channel<T> {}

impl<T> std::fmt::Debug for Channel<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Channel")
            .field("recorder", &self.recorder)
            .field("index", &self.index)
            .finish()
    }
}

/// Chunk compression of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Compression {
    /// zstd at its default level, compressed on the writing thread (no worker threads). JSON
    /// joint states shrink about fivefold.
    #[default]
    Zstd,
    /// Chunks stored uncompressed: the least CPU per message, files about five times larger.
    None,
}

/// How a [`Recorder`] lays out and secures its file. `RecorderOptions::default()` is what
/// [`Recorder::create`] uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecorderOptions {
    /// Chunk compression; zstd by default.
    pub compression: Compression,
    /// Uncompressed size at which the MCAP writer closes a chunk on its own, in bytes. Default
    /// 1 MiB (the mcap crate's default), about 2 s of one qbmove's joint states at 1 kHz, so
    /// the time bound below is what usually closes chunks.
    pub chunk_size_bytes: u64,
    /// Longest span of log time one chunk holds, in ns; default 1 s. A chunk is finished (and
    /// the file flushed to the OS) when a message's log time is this far past the first message
    /// of the open chunk, or earlier than it (a new run starting again at t = 0). What a
    /// process killed without unwinding loses is the open chunk: at most this much log time.
    pub chunk_interval_ns: u64,
    /// Whether each chunk boundary is followed by an `fsync` (`File::sync_data`), so that a
    /// power loss or kernel crash keeps about what a `SIGKILL` keeps. Default on. The sync runs
    /// on a small background thread (`vsa-log-sync`, asleep in the kernel while it waits), so
    /// the writing thread never blocks on the disk (a sync takes 0.5-3 ms here); its error, if
    /// any, is returned by the next [`Recorder::flush`], time-bound chunk boundary or
    /// [`Recorder::finish`].
    pub sync_chunks: bool,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            compression: Compression::Zstd,
            chunk_size_bytes: 1024 * 1024,
            chunk_interval_ns: 1_000_000_000,
            sync_chunks: true,
        }
    }
}

/// An error of the [`Recorder`]. Each variant names the file, topic or schema it concerns; the
/// underlying cause, when there is one, is its [`source`](std::error::Error::source) (print
/// the chain, e.g. with anyhow's `{:#}`, to see the OS reason).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WriteError {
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
    /// Flushing or syncing the file failed.
    #[error("I/O error in {} while {context}", path.display())]
    Io {
        /// The file being written.
        path: PathBuf,
        /// What the recorder was doing.
        context: &'static str,
        /// The OS error.
        source: io::Error,
    },
    /// A message or a metadata value could not be serialized to JSON.
    #[error("cannot encode {what} as JSON")]
    Encode {
        /// What was being encoded, e.g. `a message on /damp/summary`.
        what: String,
        /// serde_json's error.
        source: serde_json::Error,
    },
    /// A message had a field that serializes as JSON `null`: a NaN or infinity in a number
    /// field (serde_json writes those as `null`), or an `Option` without
    /// `skip_serializing_if`. Our schemas say `number`; an unknown value is left out instead.
    #[error(
        "a {schema_name} message on {topic} has a null field (a NaN or infinite number, or an \
         absent value that should be left out): not written"
    )]
    Null {
        /// The topic.
        topic: String,
        /// The message's schema name.
        schema_name: &'static str,
    },
    /// The channel was not opened by this recorder.
    #[error("channel {index} of recorder {recorder} used with recorder {this} ({})", path.display())]
    ForeignChannel {
        /// The recorder that opened the channel.
        recorder: u64,
        /// The channel's index there.
        index: usize,
        /// This recorder.
        this: u64,
        /// This recorder's file.
        path: PathBuf,
    },
    /// A topic was opened twice with different message types.
    #[error("topic {topic} already has schema {existing}, cannot open it with {requested}")]
    TopicConflict {
        /// The topic.
        topic: String,
        /// The schema name it was first opened with.
        existing: &'static str,
        /// The schema name asked for now.
        requested: &'static str,
    },
    /// Two message types use the same schema name with different JSON schemas.
    #[error("schema {schema_name} was already registered with a different JSON schema")]
    SchemaConflict {
        /// The schema name.
        schema_name: &'static str,
    },
    /// A metadata record without entries, or with an empty value.
    #[error("metadata record {name} is empty{}", key.as_ref().map(|k| format!(" (key {k} has no value)")).unwrap_or_default())]
    EmptyMetadata {
        /// The record's name.
        name: String,
        /// The key whose value is empty; `None` when the record has no entries.
        key: Option<String>,
    },
}

/// Counts of what one topic received.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicStats {
    /// The MCAP channel id of the topic.
    pub channel_id: u16,
    /// The schema name (e.g. `foxglove.JointStates`).
    pub schema_name: &'static str,
    /// Messages written on the topic.
    pub message_count: u64,
}

/// What a recording holds: returned by [`Recorder::finish`] and [`Recorder::stats`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordingStats {
    /// The file written.
    pub path: PathBuf,
    /// Per topic, keyed by topic name (every opened topic, including those without messages).
    pub topics: BTreeMap<String, TopicStats>,
    /// Names of the metadata records written, in order.
    pub metadata_names: Vec<String>,
    /// Messages written on all topics.
    pub message_count: u64,
    /// Smallest and largest message log time in ns, `None` before the first message.
    pub log_time_range_ns: Option<(u64, u64)>,
    /// Chunks finished by the time bound ([`RecorderOptions::chunk_interval_ns`]) or by
    /// [`Recorder::flush`], each followed by a flush to the OS (and a sync, if enabled).
    pub checkpoints: u64,
    /// Size of the finished file in bytes; `None` from [`Recorder::stats`] during recording.
    pub file_size_bytes: Option<u64>,
}

#[derive(Debug)]
struct ChannelState {
    id: u16,
    topic: String,
    schema_name: &'static str,
    next_sequence: u32,
    message_count: u64,
}

/// Writes one MCAP file of typed JSON messages. See the [crate documentation](crate) for a
/// whole example.
///
/// # Durability
///
/// Messages go into chunks, zstd-compressed by default. A chunk is finished, flushed to the
/// OS and (by default) synced whenever a message's log time is
/// [`chunk_interval_ns`](RecorderOptions::chunk_interval_ns) (1 s) past the open chunk's first
/// message, so at any moment everything but the last second of log time is in finished chunks
/// in the file:
/// - **`SIGKILL`**, `panic = "abort"`, `std::process::exit` while the recorder is alive, an
///   unhandled signal: the file has no summary, and [`read_topic`](crate::read_topic) (or any
///   MCAP stream reader) recovers every finished chunk: all messages but those of the last
///   ≤ 1 s of log time. The reader reports the cut ([`Truncated`](crate::Truncated)).
/// - **Power loss or kernel crash**: what was synced (`sync_chunks`, on by default: each
///   finished chunk is synced in the background within a few ms), so about the same: all but
///   the last second or two. The reader treats a tail of zeros (unwritten blocks) as a cut.
/// - **Drop without [`finish`](Self::finish)** (an early `?` return, a panic unwinding through
///   the run loop): the recorder's [`Drop`] finishes the file, ignoring errors, so it is
///   complete and indexed. Call `finish` to see the errors.
pub struct Recorder {
    /// `None` only after `finish` or `Drop` took it.
    writer: Option<McapWriter>,
    /// Syncs the file in the background (a second handle to it); `None` without
    /// `sync_chunks`.
    syncer: Option<Syncer>,
    path: PathBuf,
    id: u64,
    options: RecorderOptions,
    /// Schema name -> (MCAP schema id, JSON schema).
    schemas: BTreeMap<&'static str, (u16, &'static str)>,
    /// Topic -> index into `channels`.
    topics: BTreeMap<String, usize>,
    channels: Vec<ChannelState>,
    metadata_names: Vec<String>,
    log_time_range_ns: Option<(u64, u64)>,
    /// Log time of the first message of the open chunk; `None` when no chunk is open.
    chunk_since_ns: Option<u64>,
    checkpoints: u64,
    /// Reused serialization buffer, so a message costs no allocation once it has grown.
    buf: Vec<u8>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("topics", &self.topics.keys().collect::<Vec<_>>())
            .field("finished", &self.writer.is_none())
            .finish_non_exhaustive()
    }
}

/// A serde_json formatter that notes whether anything was written as `null`.
struct NullGuard<'a>(&'a Cell<bool>);

impl serde_json::ser::Formatter for NullGuard<'_> {
    fn write_null<W: ?Sized + io::Write>(&mut self, writer: &mut W) -> io::Result<()> {
        self.0.set(true);
        writer.write_all(b"null")
    }
}

impl Recorder {
    /// Creates (or truncates) the file at `path` and writes the MCAP header, with
    /// [`RecorderOptions::default`]. Fails at once, with [`WriteError::Create`] naming the
    /// path, if the file cannot be created, so a bad path is caught before an experiment runs.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, WriteError> {
        Self::create_with_options(path, &RecorderOptions::default())
    }

    /// Like [`create`](Self::create), with explicit options.
    pub fn create_with_options(
        path: impl AsRef<Path>,
        options: &RecorderOptions,
    ) -> Result<Self, WriteError> {
        let path = path.as_ref();
        let create_err = |source| WriteError::Create {
            path: path.to_owned(),
            source,
        };
        let file = File::create(path).map_err(create_err)?;
        let syncer = if options.sync_chunks {
            Some(Syncer::spawn(file.try_clone().map_err(create_err)?).map_err(create_err)?)
        } else {
            None
        };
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
                "vsa-log/{} ({})",
                env!("CARGO_PKG_VERSION"),
                mcap::LIBRARY_IDENTIFIER
            ))
            .create(BufWriter::new(file))
            .map_err(|source| WriteError::Mcap {
                path: path.to_owned(),
                context: "writing the header".to_owned(),
                source,
            })?;
        Ok(Self {
            writer: Some(writer),
            syncer,
            path: path.to_owned(),
            id: NEXT_RECORDER.fetch_add(1, Ordering::Relaxed),
            options: options.clone(),
            schemas: BTreeMap::new(),
            topics: BTreeMap::new(),
            channels: Vec::new(),
            metadata_names: Vec::new(),
            log_time_range_ns: None,
            chunk_since_ns: None,
            checkpoints: 0,
            buf: Vec::with_capacity(512),
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Opens `topic` for messages of type `T` and returns its channel: the schema `T::SCHEMA_NAME`
    /// with `T::JSON_SCHEMA` (written once per file), message encoding `json`, and the channel
    /// metadata `schema_version = T::SCHEMA_VERSION`.
    ///
    /// `topic` is a typed [`Topic<T>`](crate::topics::Topic) (then `T` is inferred, and a
    /// channel of another type does not compile) or a plain `&str`. Opening the same topic again
    /// with the same type returns the same channel; with another type it is
    /// [`WriteError::TopicConflict`].
    pub fn channel<T: Message>(
        &mut self,
        topic: impl Into<Topic<T>>,
    ) -> Result<Channel<T>, WriteError> {
        let topic: Topic<T> = topic.into();
        let topic = topic.name();
        if let Some((_, existing)) = self.schemas.get(T::SCHEMA_NAME)
            && *existing != T::JSON_SCHEMA
        {
            return Err(WriteError::SchemaConflict {
                schema_name: T::SCHEMA_NAME,
            });
        }
        if let Some(&index) = self.topics.get(topic) {
            let existing = self.channels[index].schema_name;
            if existing == T::SCHEMA_NAME {
                return Ok(self.handle(index));
            }
            return Err(WriteError::TopicConflict {
                topic: topic.to_owned(),
                existing,
                requested: T::SCHEMA_NAME,
            });
        }

        let path = &self.path;
        let writer = live_writer(&mut self.writer, path)?;
        let schema_id = match self.schemas.get(T::SCHEMA_NAME) {
            Some(&(id, _)) => id,
            None => {
                let id = writer
                    .add_schema(T::SCHEMA_NAME, SCHEMA_ENCODING, T::JSON_SCHEMA.as_bytes())
                    .map_err(|source| WriteError::Mcap {
                        path: path.clone(),
                        context: format!("adding schema {}", T::SCHEMA_NAME),
                        source,
                    })?;
                self.schemas.insert(T::SCHEMA_NAME, (id, T::JSON_SCHEMA));
                id
            }
        };
        let metadata =
            BTreeMap::from([(SCHEMA_VERSION_KEY.to_owned(), T::SCHEMA_VERSION.to_string())]);
        let id = writer
            .add_channel(schema_id, topic, MESSAGE_ENCODING, &metadata)
            .map_err(|source| WriteError::Mcap {
                path: path.clone(),
                context: format!("adding channel {topic}"),
                source,
            })?;
        // Finish the chunk holding the schema and channel records now, so that a run killed
        // before its first checkpoint still has its topics (a channel is opened once per run).
        writer.flush().map_err(|source| WriteError::Mcap {
            path: path.clone(),
            context: format!("finishing the chunk defining {topic}"),
            source,
        })?;
        self.chunk_since_ns = None;
        let index = self.channels.len();
        self.channels.push(ChannelState {
            id,
            topic: topic.to_owned(),
            schema_name: T::SCHEMA_NAME,
            next_sequence: 0,
            message_count: 0,
        });
        self.topics.insert(topic.to_owned(), index);
        Ok(self.handle(index))
    }

    fn handle<T>(&self, index: usize) -> Channel<T> {
        Channel {
            recorder: self.id,
            index,
            _message: PhantomData,
        }
    }

    fn state_index<T>(&self, ch: Channel<T>) -> Result<usize, WriteError> {
        if ch.recorder == self.id && ch.index < self.channels.len() {
            Ok(ch.index)
        } else {
            Err(WriteError::ForeignChannel {
                recorder: ch.recorder,
                index: ch.index,
                this: self.id,
                path: self.path.clone(),
            })
        }
    }

    /// Serializes `msg` to JSON and writes it on `ch` with log time and publish time
    /// `log_time_ns`. Sequence numbers count up from 0 per channel (wrapping at `u32::MAX`).
    ///
    /// Finishes the open chunk first when `log_time_ns` is a chunk interval (1 s) past its first
    /// message, or earlier than it (see [Durability](Self#durability)). A message with a field
    /// that serializes as `null` (a NaN in a number) is refused ([`WriteError::Null`]) and not
    /// written.
    pub fn write<T: Message>(
        &mut self,
        ch: Channel<T>,
        log_time_ns: u64,
        msg: &T,
    ) -> Result<(), WriteError> {
        let index = self.state_index(ch)?;
        self.buf.clear();
        let saw_null = Cell::new(false);
        let mut ser = serde_json::Serializer::with_formatter(&mut self.buf, NullGuard(&saw_null));
        msg.serialize(&mut ser)
            .map_err(|source| WriteError::Encode {
                what: format!("a message on {}", self.channels[index].topic),
                source,
            })?;
        if saw_null.get() {
            return Err(WriteError::Null {
                topic: self.channels[index].topic.clone(),
                schema_name: T::SCHEMA_NAME,
            });
        }
        if let Some(since) = self.chunk_since_ns
            && (log_time_ns < since || log_time_ns - since >= self.options.chunk_interval_ns)
        {
            self.checkpoint("finishing a chunk")?;
        }
        let state = &mut self.channels[index];
        let header = mcap::records::MessageHeader {
            channel_id: state.id,
            sequence: state.next_sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        let path = &self.path;
        live_writer(&mut self.writer, path)?
            .write_to_known_channel(&header, &self.buf)
            .map_err(|source| WriteError::Mcap {
                path: path.clone(),
                context: format!("writing a message on {}", state.topic),
                source,
            })?;
        state.next_sequence = state.next_sequence.wrapping_add(1);
        state.message_count += 1;
        self.chunk_since_ns.get_or_insert(log_time_ns);
        self.log_time_range_ns = Some(match self.log_time_range_ns {
            None => (log_time_ns, log_time_ns),
            Some((lo, hi)) => (lo.min(log_time_ns), hi.max(log_time_ns)),
        });
        Ok(())
    }

    /// Writes the resolved configuration as the metadata record `config`
    /// ([`ConfigRecord::NAME`]). Refuses a record without entries or with an empty value
    /// ([`WriteError::EmptyMetadata`]).
    pub fn config(&mut self, record: &ConfigRecord) -> Result<(), WriteError> {
        self.metadata(ConfigRecord::NAME, record.entries())
    }

    /// Writes an MCAP metadata record `name` holding the string map `map`. Finishes the open
    /// chunk first, as MCAP requires. Refuses an empty map or an empty value
    /// ([`WriteError::EmptyMetadata`]).
    pub fn metadata(
        &mut self,
        name: &str,
        map: &BTreeMap<String, String>,
    ) -> Result<(), WriteError> {
        let empty = |key: Option<&String>| WriteError::EmptyMetadata {
            name: name.to_owned(),
            key: key.cloned(),
        };
        if map.is_empty() {
            return Err(empty(None));
        }
        if let Some((key, _)) = map.iter().find(|(_, v)| v.is_empty()) {
            return Err(empty(Some(key)));
        }
        let path = &self.path;
        live_writer(&mut self.writer, path)?
            .write_metadata(&mcap::records::Metadata {
                name: name.to_owned(),
                metadata: map.clone(),
            })
            .map_err(|source| WriteError::Mcap {
                path: path.clone(),
                context: format!("writing metadata {name}"),
                source,
            })?;
        self.chunk_since_ns = None;
        self.metadata_names.push(name.to_owned());
        Ok(())
    }

    /// Finishes the open chunk, flushes it to the OS and (with
    /// [`sync_chunks`](RecorderOptions::sync_chunks)) syncs the file, so everything written so
    /// far survives a kill. The recorder does this on its own once per second of log time; call
    /// it at a checkpoint of your own (the end of a trial).
    pub fn flush(&mut self) -> Result<(), WriteError> {
        self.checkpoint("flushing")
    }

    fn checkpoint(&mut self, context: &'static str) -> Result<(), WriteError> {
        let path = &self.path;
        live_writer(&mut self.writer, path)?
            .flush()
            .map_err(|source| WriteError::Mcap {
                path: path.clone(),
                context: context.to_owned(),
                source,
            })?;
        if let Some(syncer) = &self.syncer {
            if let Some(source) = syncer.take_error() {
                return Err(WriteError::Io {
                    path: path.clone(),
                    context: "syncing a finished chunk",
                    source,
                });
            }
            syncer.request();
        }
        self.chunk_since_ns = None;
        self.checkpoints += 1;
        Ok(())
    }

    /// Messages written on `ch` so far; `None` if `ch` is not a channel of this recorder.
    pub fn message_count<T>(&self, ch: Channel<T>) -> Option<u64> {
        let i = self.state_index(ch).ok()?;
        Some(self.channels[i].message_count)
    }

    /// The topic of `ch`; `None` if `ch` is not a channel of this recorder.
    pub fn topic<T>(&self, ch: Channel<T>) -> Option<&str> {
        let i = self.state_index(ch).ok()?;
        Some(self.channels[i].topic.as_str())
    }

    /// What has been recorded so far (`file_size_bytes` is `None` until the file is finished).
    pub fn stats(&self) -> RecordingStats {
        let topics = self
            .topics
            .iter()
            .map(|(topic, &i)| {
                let c = &self.channels[i];
                (
                    topic.clone(),
                    TopicStats {
                        channel_id: c.id,
                        schema_name: c.schema_name,
                        message_count: c.message_count,
                    },
                )
            })
            .collect::<BTreeMap<_, _>>();
        RecordingStats {
            path: self.path.clone(),
            message_count: topics.values().map(|t| t.message_count).sum(),
            topics,
            metadata_names: self.metadata_names.clone(),
            log_time_range_ns: self.log_time_range_ns,
            checkpoints: self.checkpoints,
            file_size_bytes: None,
        }
    }

    /// Finishes the last chunk, writes the summary section and footer, flushes and syncs the
    /// file, and returns what was recorded.
    pub fn finish(mut self) -> Result<RecordingStats, WriteError> {
        let mut stats = self.stats();
        let sync_error = self.syncer.take().and_then(Syncer::stop);
        stats.file_size_bytes = Some(finalize(self.writer.take(), &self.path)?);
        if let Some(source) = sync_error {
            return Err(WriteError::Io {
                path: self.path.clone(),
                context: "syncing a finished chunk",
                source,
            });
        }
        Ok(stats)
    }
}

/// Calls `sync_data` on a file whenever asked, on its own thread; requests made while a sync
/// is pending are merged into it.
struct Syncer {
    request: Option<SyncSender<()>>,
    thread: Option<JoinHandle<()>>,
    error: Arc<Mutex<Option<io::Error>>>,
}

impl Syncer {
    fn spawn(file: File) -> io::Result<Self> {
        let (request, requests) = sync_channel::<()>(1);
        let error = Arc::new(Mutex::new(None));
        let seen = Arc::clone(&error);
        let thread = std::thread::Builder::new()
            .name("vsa-log-sync".to_owned())
            .spawn(move || {
                while requests.recv().is_ok() {
                    if let Err(e) = file.sync_data() {
                        let mut slot = seen.lock().unwrap_or_else(|p| p.into_inner());
                        slot.get_or_insert(e);
                    }
                }
            })?;
        Ok(Self {
            request: Some(request),
            thread: Some(thread),
            error,
        })
    }

    /// Asks for a sync; never blocks (a pending request covers this one).
    fn request(&self) {
        if let Some(r) = &self.request {
            // Full: a sync is already pending and will cover this chunk too.
            let _ = r.try_send(());
        }
    }

    /// The first sync error since the last call.
    fn take_error(&self) -> Option<io::Error> {
        self.error.lock().unwrap_or_else(|p| p.into_inner()).take()
    }

    /// Lets the pending sync finish, ends the thread, and returns any error not yet taken.
    fn stop(mut self) -> Option<io::Error> {
        self.shutdown();
        self.take_error()
    }

    fn shutdown(&mut self) {
        drop(self.request.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Syncer {
    fn drop(&mut self) {
        self.shutdown();
    }
}

impl Drop for Recorder {
    /// Finishes the file if [`Recorder::finish`] was not called (also while a panic unwinds),
    /// ignoring errors: there is no one to report them to.
    fn drop(&mut self) {
        drop(self.syncer.take());
        let _ = finalize(self.writer.take(), &self.path);
    }
}

/// The writer, or an error if it was already taken (cannot happen through the public API,
/// since `finish` consumes the recorder).
fn live_writer<'a>(
    writer: &'a mut Option<McapWriter>,
    path: &Path,
) -> Result<&'a mut McapWriter, WriteError> {
    writer.as_mut().ok_or_else(|| WriteError::Mcap {
        path: path.to_owned(),
        context: "writing to a finished recording".to_owned(),
        source: mcap::McapError::AttemptedWriteAfterFailure,
    })
}

/// Finishes the MCAP, flushes the buffer and syncs the file; returns the file size in bytes.
fn finalize(writer: Option<McapWriter>, path: &Path) -> Result<u64, WriteError> {
    let Some(mut writer) = writer else {
        return Ok(0);
    };
    writer.finish().map_err(|source| WriteError::Mcap {
        path: path.to_owned(),
        context: "writing the summary and footer".to_owned(),
        source,
    })?;
    let io_err = |context: &'static str, source: io::Error| WriteError::Io {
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
