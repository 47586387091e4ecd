//! The recorder: what it writes, read back with the mcap crate's own reader (independent of
//! ours), its chunk policy, its finalization on drop and panic, and its errors.

#![allow(clippy::unwrap_used)]

use std::collections::{BTreeMap, HashMap};
use std::error::Error as _;
use std::io;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;
use vsa_log::{
    Channel, Compression, ConfigRecord, JointState, JointStates, Log, LogLevel, Message, Recorder,
    RecorderOptions, RecordingStats, Stiffness, Timestamp, WriteError,
};

const JOINTS: &str = "/qbmove/1/joint_states";
const STIFFNESS: &str = "/sim/joint_1/stiffness";
const LOG: &str = "/log";

fn joint_states(i: u64) -> JointStates {
    let t = i as f64 * 1e-3;
    JointStates {
        timestamp: Timestamp::from_ns(i * 1_000_000),
        joints: vec![
            JointState::named("shaft")
                .position(t.sin())
                .velocity(t.cos())
                .effort(-0.5 * t),
            JointState::named("motor_1")
                .position(0.25)
                .acceleration(-t.sin()),
        ],
    }
}

fn stiffness(i: u64) -> Stiffness {
    Stiffness {
        timestamp: Timestamp::from_ns(i * 1_000_000),
        joint: "shaft".into(),
        commanded_stiffness_nm_per_rad: Some(1.0),
        actual_stiffness_nm_per_rad: 2.0 + i as f64,
        commanded_equilibrium_rad: None,
        equilibrium_rad: 0.0,
        deflection_rad: 0.1,
        preset_rad: 0.2,
        stiffness_fraction: 0.5,
    }
}

/// Writes the reference recording used by several tests.
fn write_sample(dir: &Path, n_joint_msgs: u64) -> (PathBuf, RecordingStats) {
    let path = dir.join("sample.mcap");
    let mut rec = Recorder::create(&path).unwrap();
    let joints = rec.channel(JOINTS).unwrap();
    let state: Channel<Stiffness> = rec.channel(STIFFNESS).unwrap();
    let log = rec.channel(LOG).unwrap();
    rec.config(
        &ConfigRecord::new()
            .with("toml", "rate_hz = 1000\n")
            .with_json("json", &serde_json::json!({"rate_hz": 1000}))
            .unwrap(),
    )
    .unwrap();
    rec.write(
        log,
        0,
        &Log {
            timestamp: Timestamp::from_ns(0),
            level: LogLevel::Info,
            message: "run started".to_owned(),
            name: "vsa-log".to_owned(),
            file: file!().to_owned(),
            line: line!(),
        },
    )
    .unwrap();
    for i in 0..n_joint_msgs {
        let t_ns = i * 1_000_000;
        rec.write(joints, t_ns, &joint_states(i)).unwrap();
        if i % 10 == 0 {
            rec.write(state, t_ns, &stiffness(i)).unwrap();
        }
    }
    assert_eq!(rec.message_count(joints), Some(n_joint_msgs));
    assert_eq!(rec.topic(state), Some(STIFFNESS));
    let stats = rec.finish().unwrap();
    (path, stats)
}

#[test]
fn round_trip_through_the_mcap_crates_reader() {
    let dir = tempfile::tempdir().unwrap();
    let n = 3000;
    let (path, stats) = write_sample(dir.path(), n);
    let bytes = std::fs::read(&path).unwrap();

    // What finish() reports.
    assert_eq!(stats.topics[JOINTS].message_count, n);
    assert_eq!(stats.topics[JOINTS].schema_name, "foxglove.JointStates");
    assert_eq!(stats.topics[STIFFNESS].message_count, n / 10);
    assert_eq!(stats.topics[LOG].message_count, 1);
    assert_eq!(stats.message_count, n + n / 10 + 1);
    assert_eq!(stats.metadata_names, ["config"]);
    assert_eq!(stats.log_time_range_ns, Some((0, (n - 1) * 1_000_000)));
    assert_eq!(stats.file_size_bytes, Some(bytes.len() as u64));
    // 3 s of log time: chunks finished at 1 s and 2 s.
    assert_eq!(stats.checkpoints, 2);

    // The summary section.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let by_topic: HashMap<_, _> = summary
        .channels
        .values()
        .map(|c| (c.topic.as_str(), c.clone()))
        .collect();
    assert_eq!(by_topic.len(), 3);
    for (topic, schema, json_schema) in [
        (JOINTS, JointStates::SCHEMA_NAME, JointStates::JSON_SCHEMA),
        (STIFFNESS, Stiffness::SCHEMA_NAME, Stiffness::JSON_SCHEMA),
        (LOG, Log::SCHEMA_NAME, Log::JSON_SCHEMA),
    ] {
        let c = &by_topic[topic];
        assert_eq!(c.message_encoding, "json");
        assert_eq!(c.metadata["schema_version"], "1");
        let s = c.schema.as_ref().unwrap();
        assert_eq!(s.name, schema);
        assert_eq!(s.encoding, "jsonschema");
        assert_eq!(&*s.data, json_schema.as_bytes());
    }
    let st = summary.stats.as_ref().unwrap();
    assert_eq!(st.message_count, stats.message_count);
    assert_eq!(st.channel_message_counts[&by_topic[JOINTS].id], n);
    assert_eq!(st.metadata_count, 1);
    assert_eq!(summary.metadata_indexes.len(), 1);
    let meta = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
    assert_eq!(meta.name, "config");
    assert_eq!(meta.metadata["toml"], "rate_hz = 1000\n");
    assert_eq!(meta.metadata["json"], r#"{"rate_hz":1000}"#);
    assert!(summary.chunk_indexes.len() >= 3);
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
        assert!(!m.data.windows(4).any(|w| w == b"null"), "{v}");
        if m.channel.topic == JOINTS {
            let i = u64::from(m.sequence);
            assert_eq!(m.log_time, i * 1_000_000);
            // The payload is exactly what serde_json writes.
            assert_eq!(*m.data, serde_json::to_vec(&joint_states(i)).unwrap()[..]);
            joints_seen += 1;
        }
    }
    assert_eq!(joints_seen, n);
    assert_eq!(u64::from(next_seq[STIFFNESS]), n / 10);

    // And our reader agrees.
    let ours = vsa_log::read_topic::<JointStates>(&path, JOINTS).unwrap();
    assert!(ours.truncated.is_none());
    assert_eq!(ours.schema_version, Some(1));
    assert_eq!(ours.messages.len() as u64, n);
    assert_eq!(ours.messages[7].message, joint_states(7));
    let s = vsa_log::read_summary(&path).unwrap();
    assert_eq!(s.message_count, stats.message_count);
    assert_eq!(s.topics[STIFFNESS].message_count, n / 10);
    assert_eq!(s.config().unwrap().get("toml"), Some("rate_hz = 1000\n"));
    assert_eq!(
        s.config().unwrap().json("json").unwrap().unwrap()["rate_hz"],
        1000
    );
    assert!(s.library.starts_with("vsa-log/"), "{}", s.library);
    assert_eq!(s.chunk_count, summary.chunk_indexes.len() as u64);
    // The chunks with messages, as the mcap crate's index lists them.
    let indexed: Vec<_> = summary
        .chunk_indexes
        .iter()
        .filter(|c| !c.message_index_offsets.is_empty())
        .map(|c| {
            (
                c.chunk_start_offset,
                (c.message_start_time, c.message_end_time),
            )
        })
        .collect();
    let ours: Vec<_> = s
        .chunks
        .iter()
        .map(|c| (c.offset, c.log_time_range_ns))
        .collect();
    assert_eq!(ours, indexed);
    assert!(
        s.chunks
            .iter()
            .all(|c| c.log_time_range_ns.1 - c.log_time_range_ns.0 < 1_000_000_000)
    );
}

/// The time bound: no chunk spans a second of log time or more, and a run that starts again at
/// t = 0 starts a new chunk.
#[test]
fn a_chunk_is_finished_every_second_of_log_time() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("chunks.mcap");
    let mut rec = Recorder::create(&path).unwrap();
    let a = rec.channel::<JointStates>("/a/joint_states").unwrap();
    let b = rec.channel::<JointStates>("/b/joint_states").unwrap();
    // 10.5 s on /a, then 2.5 s on /b from t = 0 again; 3 messages per ms as 3 cubes would.
    for i in 0..10_500 {
        for _ in 0..3 {
            rec.write(a, i * 1_000_000, &joint_states(i)).unwrap();
        }
    }
    for i in 0..2500 {
        rec.write(b, i * 1_000_000, &joint_states(i)).unwrap();
    }
    let stats = rec.finish().unwrap();
    // 10 boundaries in run a, 1 at the restart, 2 in run b.
    assert_eq!(stats.checkpoints, 13);
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    // Opening a channel finishes the chunk defining it (so a run killed in its first second
    // still has its topics): two chunks of definitions, then 14 of messages.
    let with_messages: Vec<_> = summary
        .chunk_indexes
        .iter()
        .filter(|c| !c.message_index_offsets.is_empty())
        .collect();
    assert_eq!(summary.chunk_indexes.len(), 16);
    assert_eq!(with_messages.len(), 14);
    for c in with_messages {
        assert!(
            c.message_end_time - c.message_start_time < 1_000_000_000,
            "{c:?}"
        );
        let topics: std::collections::BTreeSet<String> = summary
            .stream_chunk(&bytes, c)
            .unwrap()
            .map(|m| m.unwrap().channel.topic.clone())
            .collect();
        assert_eq!(topics.len(), 1, "one run per chunk: {topics:?}");
    }
}

#[test]
fn recorder_can_move_to_a_logging_thread() {
    fn assert_send<T: Send>() {}
    assert_send::<Recorder>();
    assert_send::<WriteError>();
    assert_send::<Channel<JointStates>>();
}

fn assert_readable(path: &Path, topic: &str, expected: u64) {
    let bytes = std::fs::read(path).unwrap();
    mcap::read::footer(&bytes).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let ch = summary
        .channels
        .values()
        .find(|c| c.topic == topic)
        .unwrap();
    assert_eq!(
        summary.stats.as_ref().unwrap().channel_message_counts[&ch.id],
        expected
    );
    let streamed = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .count();
    assert_eq!(streamed as u64, expected);
    let ours = vsa_log::read_topic::<JointStates>(path, topic).unwrap();
    assert!(ours.truncated.is_none());
    assert_eq!(ours.messages.len() as u64, expected);
}

#[test]
fn drop_without_finish_leaves_a_complete_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dropped.mcap");
    {
        let mut rec = Recorder::create(&path).unwrap();
        let ch = rec.channel(JOINTS).unwrap();
        for i in 0..500 {
            rec.write(ch, i * 1_000_000, &joint_states(i)).unwrap();
        }
    }
    assert_readable(&path, JOINTS, 500);
}

#[test]
fn panic_mid_recording_leaves_a_complete_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("panicked.mcap");
    let p = path.clone();
    let result = std::panic::catch_unwind(move || {
        let mut rec = Recorder::create(&p).unwrap();
        let ch = rec.channel(JOINTS).unwrap();
        for i in 0..10_000 {
            if i == 777 {
                panic!("controller diverged (test)");
            }
            rec.write(ch, i * 1_000_000, &joint_states(i)).unwrap();
        }
    });
    assert!(result.is_err());
    assert_readable(&path, JOINTS, 777);
}

#[test]
fn small_chunks_and_no_compression() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("plain.mcap");
    let options = RecorderOptions {
        compression: Compression::None,
        chunk_size_bytes: 4096,
        ..RecorderOptions::default()
    };
    let mut rec = Recorder::create_with_options(&path, &options).unwrap();
    let ch = rec.channel(JOINTS).unwrap();
    for i in 0..1000 {
        rec.write(ch, i * 1_000_000, &joint_states(i)).unwrap();
        if i == 500 {
            rec.flush().unwrap();
        }
    }
    let stats = rec.finish().unwrap();
    assert_eq!(stats.topics[JOINTS].message_count, 1000);
    assert_eq!(stats.checkpoints, 1);
    assert_readable(&path, JOINTS, 1000);
    let bytes = std::fs::read(&path).unwrap();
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
    let WriteError::Create {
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
        Err(WriteError::Create { .. })
    ));
}

/// A type claiming a Foxglove schema name with another schema.
#[derive(Serialize, Deserialize)]
struct Impostor {}

impl Message for Impostor {
    const SCHEMA_NAME: &'static str = "foxglove.JointStates";
    const SCHEMA_VERSION: u32 = 1;
    const JSON_SCHEMA: &'static str = r#"{"type": "object"}"#;
}

#[test]
fn channels_and_schemas_are_registered_once() {
    let dir = tempfile::tempdir().unwrap();
    let mut rec = Recorder::create(dir.path().join("c.mcap")).unwrap();
    let a = rec.channel::<JointStates>("/a/joint_states").unwrap();
    let b = rec.channel::<JointStates>("/b/joint_states").unwrap();
    assert_ne!(a, b);
    assert_eq!(rec.channel::<JointStates>("/a/joint_states").unwrap(), a);
    let err = rec.channel::<Log>("/a/joint_states").unwrap_err();
    assert!(
        matches!(
            err,
            WriteError::TopicConflict {
                existing: "foxglove.JointStates",
                requested: "foxglove.Log",
                ..
            }
        ),
        "{err:?}"
    );
    assert!(matches!(
        rec.channel::<Impostor>("/c"),
        Err(WriteError::SchemaConflict {
            schema_name: "foxglove.JointStates"
        })
    ));
    // A channel of another recorder is refused, not written to a channel with the same number.
    let mut other = Recorder::create(dir.path().join("other.mcap")).unwrap();
    let foreign = other.channel::<JointStates>("/a/joint_states").unwrap();
    let err = rec.write(foreign, 0, &joint_states(0)).unwrap_err();
    assert!(matches!(err, WriteError::ForeignChannel { .. }), "{err:?}");
    assert_eq!(rec.message_count(foreign), None);
    let stats = rec.finish().unwrap();
    assert_eq!(stats.topics.len(), 2);
    let bytes = std::fs::read(&stats.path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.schemas.len(), 1);
    assert_eq!(summary.channels.len(), 2);
}

#[test]
fn a_message_with_a_null_field_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut rec = Recorder::create(dir.path().join("n.mcap")).unwrap();
    let ch = rec.channel(STIFFNESS).unwrap();
    let bad = Stiffness {
        actual_stiffness_nm_per_rad: f64::NAN,
        ..stiffness(0)
    };
    let err = rec.write(ch, 0, &bad).unwrap_err();
    assert!(
        matches!(err, WriteError::Null { ref topic, schema_name: "vsa.Stiffness" } if topic == STIFFNESS),
        "{err:?}"
    );
    assert!(err.to_string().contains(STIFFNESS), "{err}");
    assert_eq!(rec.message_count(ch), Some(0));
    rec.write(ch, 0, &stiffness(0)).unwrap();
    assert_eq!(rec.finish().unwrap().message_count, 1);
}

#[test]
fn metadata_is_never_silently_empty() {
    let dir = tempfile::tempdir().unwrap();
    let mut rec = Recorder::create(dir.path().join("m.mcap")).unwrap();
    let err = rec.config(&ConfigRecord::new()).unwrap_err();
    assert!(
        matches!(err, WriteError::EmptyMetadata { ref name, key: None } if name == "config"),
        "{err:?}"
    );
    let err = rec
        .config(&ConfigRecord::new().with("toml", "").with("json", "{}"))
        .unwrap_err();
    assert!(err.to_string().contains("key toml"), "{err}");
    // A value that cannot be serialized is an error, not an empty string.
    let unserializable = BTreeMap::from([((1, 2), 3)]);
    let err = ConfigRecord::new()
        .with_json("json", &unserializable)
        .unwrap_err();
    assert!(
        matches!(err, WriteError::Encode { ref what, .. } if what.contains("key json")),
        "{err:?}"
    );
    assert!(rec.finish().unwrap().metadata_names.is_empty());
}
