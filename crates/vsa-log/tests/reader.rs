//! The reader on logs cut short and on bad input: a process killed at any log time loses at most
//! the last second; a file truncated anywhere gives a prefix of its messages and says where it
//! was cut; corrupted bytes, wrong types and newer schema versions give typed errors naming the
//! file, the record and the offset; nothing panics.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use vsa_log::{
    Compression, Corruption, Cut, JointState, JointStates, Log, ReadError, Recorder,
    RecorderOptions, Stiffness, Timestamp, read_summary, read_topic,
};

const TOPIC: &str = "/qbmove/1/joint_states";

fn joint_states(i: u64) -> JointStates {
    JointStates {
        timestamp: Timestamp::from_ns(i * 1_000_000),
        joints: vec![
            JointState::named("shaft")
                .position((i as f64 * 1e-3).sin())
                .velocity(1.0),
            JointState::named("motor_1").position(0.1).effort(0.2),
            JointState::named("motor_2").position(-0.1).effort(0.3),
        ],
    }
}

/// Writes `n_ms` ms of joint states at 1 kHz plus a log line per 100 ms; returns the recorder
/// unfinished.
fn record(path: &Path, options: &RecorderOptions, n_ms: u64) -> Recorder {
    let mut rec = Recorder::create_with_options(path, options).unwrap();
    rec.config(&vsa_log::ConfigRecord::new().with("experiment", "test"))
        .unwrap();
    let ch = rec.channel(TOPIC).unwrap();
    let log = rec.channel(vsa_log::topics::log()).unwrap();
    for i in 0..n_ms {
        rec.write(ch, i * 1_000_000, &joint_states(i)).unwrap();
        if i % 100 == 0 {
            rec.write(log, i * 1_000_000, &Log::default()).unwrap();
        }
    }
    rec
}

/// What a SIGKILL does to the recorder: no destructor runs, and what sits in the process's
/// buffers (the BufWriter, the open chunk) never reaches the file.
fn kill(rec: Recorder) {
    std::mem::forget(rec);
}

#[test]
fn a_killed_recorder_loses_at_most_the_last_second() {
    let dir = tempfile::tempdir().unwrap();
    for (i, n_ms) in [1, 500, 999, 1000, 1001, 2345, 4000, 7999]
        .into_iter()
        .enumerate()
    {
        for compression in [Compression::Zstd, Compression::None] {
            let path = dir.path().join(format!("killed-{i}-{compression:?}.mcap"));
            let options = RecorderOptions {
                compression,
                ..RecorderOptions::default()
            };
            kill(record(&path, &options, n_ms));
            let last_written_ns = (n_ms - 1) * 1_000_000;
            let got = read_topic::<JointStates>(&path, TOPIC).unwrap();
            let cut = got
                .truncated
                .clone()
                .expect("a killed file is reported as cut short");
            assert_eq!(cut.path, path);
            assert!(
                matches!(cut.cut, Cut::UnfinishedChunk | Cut::NoFooter),
                "{cut}"
            );
            // Everything up to at most 1 s before the last message written is there, in order.
            let recovered_ns = got.messages.last().map_or(0, |m| m.log_time_ns + 1_000_000);
            assert!(
                recovered_ns + 1_000_000_000 > last_written_ns,
                "{n_ms} ms written, recovered up to {recovered_ns} ns"
            );
            for (k, m) in got.messages.iter().enumerate() {
                assert_eq!(m.sequence as usize, k);
                assert_eq!(m.log_time_ns, k as u64 * 1_000_000);
                assert_eq!(m.message, joint_states(k as u64));
            }
            // Whole seconds were finished.
            assert_eq!(
                got.messages.len() as u64,
                (n_ms - 1) / 1000 * 1000,
                "{n_ms}"
            );
            let s = read_summary(&path).unwrap();
            assert!(s.truncated.is_some());
            assert_eq!(s.topics[TOPIC].message_count, got.messages.len() as u64);
            assert_eq!(s.config().unwrap().get("experiment"), Some("test"));
            let text = cut.to_string();
            assert!(
                text.contains(&*path.to_string_lossy()) && text.contains("byte"),
                "{text}"
            );
        }
    }
}

/// Messages in the reference file: 1.2 s at 1 kHz (a second's chunk boundary and many
/// size-bound chunks) when compressed; uncompressed files are five times larger, so 0.3 s.
fn n_ref(compression: Compression) -> u64 {
    match compression {
        Compression::None => 300,
        _ => 1200,
    }
}

/// A finished reference file, its bytes and its messages.
fn reference(dir: &Path, compression: Compression) -> (PathBuf, Vec<u8>, Vec<JointStates>) {
    let path = dir.join(format!("ref-{compression:?}.mcap"));
    let options = RecorderOptions {
        compression,
        // Small chunks, so that cuts land in many different chunks and between them.
        chunk_size_bytes: 4 * 1024,
        ..RecorderOptions::default()
    };
    record(&path, &options, n_ref(compression))
        .finish()
        .unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let all = read_topic::<JointStates>(&path, TOPIC).unwrap();
    assert!(all.truncated.is_none());
    assert_eq!(all.messages.len() as u64, n_ref(compression));
    let msgs = all.messages.into_iter().map(|m| m.message).collect();
    (path, bytes, msgs)
}

/// Reads a copy of `bytes` cut to `len` bytes: a prefix of the messages, reported as cut. With
/// `decode`, also decodes every message and compares it (slower); returns the message count.
fn check_cut(dir: &Path, bytes: &[u8], len: usize, all: &[JointStates], decode: bool) -> usize {
    let path = dir.join("cut.mcap");
    std::fs::write(&path, &bytes[..len]).unwrap();
    let summary = read_summary(&path).unwrap_or_else(|e| panic!("cut at {len}: {e}"));
    let complete = len == bytes.len();
    assert_eq!(summary.truncated.is_none(), complete, "cut at {len}");
    if let Some(t) = &summary.truncated {
        assert!(t.offset <= len as u64, "cut at {len}: {t}");
    }
    let n = summary.topics.get(TOPIC).map_or(0, |t| t.message_count) as usize;
    if !decode {
        return n;
    }
    match read_topic::<JointStates>(&path, TOPIC) {
        Ok(got) => {
            assert_eq!(got.truncated.is_none(), complete);
            for (k, m) in got.messages.iter().enumerate() {
                assert_eq!(m.message, all[k], "cut at {len}, message {k}");
            }
            assert_eq!(got.messages.len(), n);
            n
        }
        // The cut came before the channel was defined.
        Err(ReadError::NoSuchTopic { truncated, .. }) => {
            assert!(truncated, "cut at {len}");
            0
        }
        Err(e) => panic!("cut at {len}: {e}"),
    }
}

/// A small deterministic generator (xorshift), so failures reproduce.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

#[test]
fn a_file_truncated_anywhere_reads_up_to_the_cut() {
    let dir = tempfile::tempdir().unwrap();
    for compression in [Compression::Zstd, Compression::None] {
        let (_, bytes, all) = reference(dir.path(), compression);
        let mut counts = Vec::new();
        for (k, len) in (0..bytes.len())
            .step_by(97)
            .chain([bytes.len()])
            .enumerate()
        {
            counts.push(check_cut(dir.path(), &bytes, len, &all, k % 7 == 0));
        }
        // More bytes never give fewer messages, and the whole file gives all.
        assert!(counts.windows(2).all(|w| w[0] <= w[1]));
        assert_eq!(counts.last(), Some(&(n_ref(compression) as usize)));
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for _ in 0..100 {
            let len = rng.below(bytes.len() + 1);
            check_cut(dir.path(), &bytes, len, &all, true);
        }
    }
}

#[test]
fn flipped_bytes_give_typed_errors_or_data_never_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flipped.mcap");
    for compression in [Compression::Zstd, Compression::None] {
        let (_, bytes, _) = reference(dir.path(), compression);
        let mut rng = Rng(42);
        let mut errors = 0;
        let positions: Vec<usize> = (0..bytes.len())
            .step_by(97)
            .chain((0..100).map(|_| rng.below(bytes.len())))
            .collect();
        for pos in positions {
            let mut bad = bytes.clone();
            bad[pos] ^= 1 << (rng.next() % 8);
            std::fs::write(&path, &bad).unwrap();
            let mut results = vec![read_summary(&path).map(|_| ())];
            if pos % 5 == 0 {
                results.push(read_topic::<JointStates>(&path, TOPIC).map(|_| ()));
            }
            for result in results {
                if let Err(e) = result {
                    errors += 1;
                    let text = e.to_string();
                    assert!(text.contains(&*path.to_string_lossy()), "{text}");
                    if let ReadError::Corrupt { offset, .. } = &e {
                        assert!(*offset <= pos as u64, "flip at {pos}: {text}");
                        assert!(text.contains("byte") && text.contains("opcode"), "{text}");
                    }
                }
            }
        }
        assert!(
            errors > 10,
            "{compression:?}: corruption is noticed ({errors})"
        );
    }
}

#[test]
fn a_bad_chunk_crc_names_the_chunk_and_its_offset() {
    let dir = tempfile::tempdir().unwrap();
    let (path, mut bytes, _) = reference(dir.path(), Compression::None);
    // The payload of a message in the first chunk: change a digit, keep the JSON valid.
    let at = bytes.windows(7).position(|w| w == b"\"shaft\"").unwrap();
    bytes[at + 2] = b'S';
    std::fs::write(&path, &bytes).unwrap();
    let err = read_topic::<JointStates>(&path, TOPIC).unwrap_err();
    let ReadError::Corrupt {
        offset,
        record,
        ref source,
        ..
    } = err
    else {
        panic!("{err:?}");
    };
    assert_eq!(record, vsa_log::RecordKind::CHUNK);
    assert!(offset < at as u64);
    assert!(matches!(source, Corruption::Chunk(_)), "{source:?}");
    let text = err.to_string();
    assert!(text.contains("chunk record (opcode 0x06)"), "{text}");
    assert!(text.contains(&format!("byte {offset}")), "{text}");
}

#[test]
fn not_mcap_and_empty_files() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.mcap");
    std::fs::write(&path, b"{\"not\": \"mcap\"}").unwrap();
    assert!(matches!(
        read_summary(&path),
        Err(ReadError::NotMcap { .. })
    ));
    std::fs::write(&path, b"").unwrap();
    let s = read_summary(&path).unwrap();
    assert_eq!(s.truncated.unwrap().cut, Cut::InMagic);
    // A power loss can leave zeros where the tail was.
    let (_, mut bytes, _) = reference(dir.path(), Compression::Zstd);
    let keep = bytes.len() / 2;
    bytes[keep..].fill(0);
    std::fs::write(&path, &bytes).unwrap();
    let s = read_summary(&path).unwrap();
    let t = s.truncated.unwrap();
    assert!(
        matches!(t.cut, Cut::ZeroTail | Cut::RecordPastEnd { .. }),
        "{t}"
    );
    assert!(s.message_count > 0);
    let missing = dir.path().join("missing.mcap");
    let err = read_summary(&missing).unwrap_err();
    assert!(matches!(err, ReadError::Open { .. }));
    assert!(err.to_string().contains("missing.mcap"));
}

/// Writes a file with the mcap crate directly, with a channel's metadata and payloads of our
/// choosing.
fn raw_file(path: &Path, schema_version: &str, payload: &[u8]) {
    let metadata = BTreeMap::from([("schema_version".to_owned(), schema_version.to_owned())]);
    raw_file_with(path, &metadata, payload);
}

fn raw_file_with(path: &Path, metadata: &BTreeMap<String, String>, payload: &[u8]) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::Writer::new(file).unwrap();
    let schema = w
        .add_schema(
            "foxglove.JointStates",
            "jsonschema",
            <JointStates as vsa_log::Message>::JSON_SCHEMA.as_bytes(),
        )
        .unwrap();
    let ch = w.add_channel(schema, TOPIC, "json", metadata).unwrap();
    for seq in 0..3 {
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: seq,
                log_time: u64::from(seq),
                publish_time: u64::from(seq),
            },
            payload,
        )
        .unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn a_newer_schema_version_is_refused_naming_the_file_and_record() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v2.mcap");
    let good = serde_json::to_vec(&joint_states(1)).unwrap();
    raw_file(&path, "2", &good);
    let err = read_topic::<JointStates>(&path, TOPIC).unwrap_err();
    let ReadError::NewerSchema {
        ref topic,
        found,
        supported,
        offset,
        ..
    } = err
    else {
        panic!("{err:?}");
    };
    assert_eq!((topic.as_str(), found, supported), (TOPIC, 2, 1));
    assert!(offset > 8);
    let text = err.to_string();
    assert!(
        text.contains("v2.mcap") && text.contains(&format!("byte {offset}")),
        "{text}"
    );
    // The summary still reports it.
    assert_eq!(
        read_summary(&path).unwrap().topics[TOPIC].schema_version,
        Some(2)
    );
    // The same version reads; a version that is not a number is an error too.
    raw_file(&path, "1", &good);
    assert_eq!(
        read_topic::<JointStates>(&path, TOPIC)
            .unwrap()
            .messages
            .len(),
        3
    );
    raw_file(&path, "one", &good);
    assert!(matches!(
        read_topic::<JointStates>(&path, TOPIC),
        Err(ReadError::BadSchemaVersion { .. })
    ));
}

#[test]
fn a_wrong_type_or_a_bad_payload_is_a_typed_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.mcap");
    raw_file(
        &path,
        "1",
        br#"{"timestamp": {"sec": 0, "nsec": 0}, "joints": 7}"#,
    );
    let err = read_topic::<JointStates>(&path, TOPIC).unwrap_err();
    assert!(
        matches!(err, ReadError::Decode { sequence: 0, ref topic, .. } if topic == TOPIC),
        "{err:?}"
    );
    let err = read_topic::<Stiffness>(&path, TOPIC).unwrap_err();
    assert!(
        matches!(
            err,
            ReadError::SchemaMismatch {
                expected: "vsa.Stiffness",
                ref found,
                ..
            } if found == "foxglove.JointStates"
        ),
        "{err:?}"
    );
    let err = read_topic::<JointStates>(&path, "/nope").unwrap_err();
    assert!(
        matches!(err, ReadError::NoSuchTopic { ref topics, truncated: false, .. } if topics == &[TOPIC]),
        "{err:?}"
    );
}

#[test]
fn logs_of_the_old_recorder_still_read() {
    // No schema_version, and `null` where a value was not available.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("old.mcap");
    let payload = br#"{"timestamp":{"sec":1,"nsec":2},"joints":[{"name":"shaft","position":0.5,"velocity":null,"effort":null}]}"#;
    raw_file_with(&path, &BTreeMap::new(), payload);
    let got = read_topic::<JointStates>(&path, TOPIC).unwrap();
    assert_eq!(got.schema_version, None);
    assert_eq!(got.messages.len(), 3);
    let j = &got.messages[0].message.joints[0];
    assert_eq!((j.position, j.velocity, j.effort), (Some(0.5), None, None));
}

#[test]
fn read_topics_reads_every_selected_topic_in_one_pass_like_read_topic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("many.mcap");
    let mut rec = Recorder::create(&path).unwrap();
    let a = rec.channel::<JointStates>("/a/joint_states").unwrap();
    let b = rec.channel::<JointStates>("/b/joint_states").unwrap();
    let s = rec.channel::<Stiffness>("/a/stiffness").unwrap();
    for i in 0..2500_u64 {
        rec.write(a, i * 1_000_000, &joint_states(i)).unwrap();
        if i % 2 == 0 {
            rec.write(b, i * 1_000_000, &joint_states(i)).unwrap();
        }
        rec.write(s, i * 1_000_000, &Stiffness::default()).unwrap();
    }
    rec.finish().unwrap();
    let got = vsa_log::read_topics::<JointStates>(&path, |t| t.ends_with("/joint_states")).unwrap();
    let names: Vec<&str> = got.iter().map(|t| t.topic.as_str()).collect();
    assert_eq!(names, ["/a/joint_states", "/b/joint_states"]);
    assert_eq!(
        got[0],
        read_topic::<JointStates>(&path, "/a/joint_states").unwrap()
    );
    assert_eq!(
        got[1],
        read_topic::<JointStates>(&path, "/b/joint_states").unwrap()
    );
    assert_eq!(got[1].messages.len(), 1250);
    // Nothing selected: an empty list; a selected topic of another type: the typed error.
    assert!(
        vsa_log::read_topics::<JointStates>(&path, |t| t == "/c")
            .unwrap()
            .is_empty()
    );
    match vsa_log::read_topics::<JointStates>(&path, |t| t.starts_with("/a/")) {
        Err(ReadError::SchemaMismatch { topic, found, .. }) => {
            assert_eq!(topic, "/a/stiffness");
            assert_eq!(found, "vsa.Stiffness");
        }
        other => panic!("{other:?}"),
    }
    // Cut short: every topic says so.
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let got = vsa_log::read_topics::<JointStates>(&cut, |t| t.ends_with("/joint_states")).unwrap();
    assert!(got.iter().all(|t| t.truncated.is_some()));
    assert!(got[0].messages.len() < 2500);
}
