//! Logs: `vsa.read_topic(path, topic)` (one numpy array per field) and `vsa.read_log(path)`
//! (topics, metadata, the configuration, the summary message), through vsa-log's reader
//! ([`vsa_log::for_each_message`]), so a study reads any run's MCAP into numpy in one line.
//!
//! # Columns
//! A topic's JSON messages are flattened into columns, one entry per message:
//! - `log_time_ns` (uint64) and `time_secs` (float64): each message's log time (for our logs,
//!   since the run's start); the messages' own Foxglove `timestamp {sec, nsec}` is the same
//!   instant and is not repeated;
//! - a number is a float64 column named by its path (`commanded_stiffness_nm_per_rad`,
//!   `loop.period_secs`), a boolean a bool column, a string an object column;
//! - an array of objects that name themselves (`foxglove.JointStates`' `joints`, each with a
//!   `name`) gives `<array>.<name>.<field>` (`joints.shaft.position`); other arrays give
//!   `<array>.<index>`;
//! - a field a message leaves out (an optional value that was not measured) is NaN in a float64
//!   column and `None` in an object column; a boolean column with gaps becomes an object column.

use std::collections::BTreeMap;
use std::path::PathBuf;

use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::Value;
use vsa_log::ReadError;

use crate::errors::{self, Kind};

/// One column while it is being filled.
enum Column {
    Number(Vec<f64>),
    Bool(Vec<Option<bool>>),
    Text(Vec<Option<String>>),
}

impl Column {
    fn len(&self) -> usize {
        match self {
            Column::Number(v) => v.len(),
            Column::Bool(v) => v.len(),
            Column::Text(v) => v.len(),
        }
    }

    /// Pad with "missing" up to `n` entries.
    fn pad(&mut self, n: usize) {
        match self {
            Column::Number(v) => v.resize(n, f64::NAN),
            Column::Bool(v) => v.resize(n, None),
            Column::Text(v) => v.resize(n, None),
        }
    }
}

/// The columns of one topic.
#[derive(Default)]
struct Columns {
    rows: usize,
    columns: BTreeMap<String, Column>,
    /// Columns in first-seen order.
    order: Vec<String>,
    /// A value whose type differs from its column's.
    conflict: Option<String>,
}

impl Columns {
    fn push_row(&mut self, v: &Value) {
        self.flatten("", v);
        self.rows += 1;
        for c in self.columns.values_mut() {
            c.pad(self.rows);
        }
    }

    fn put(&mut self, key: String, value: &Value) {
        let row = self.rows;
        if !self.columns.contains_key(&key) {
            let mut column = match value {
                Value::Bool(_) => Column::Bool(Vec::new()),
                Value::Number(_) => Column::Number(Vec::new()),
                _ => Column::Text(Vec::new()),
            };
            column.pad(row);
            self.columns.insert(key.clone(), column);
            self.order.push(key.clone());
        }
        let Some(column) = self.columns.get_mut(&key) else {
            return;
        };
        if column.len() > row {
            // Two values for one column in one message (a repeated name): keep the first.
            return;
        }
        match (column, value) {
            (Column::Number(v), Value::Number(x)) => v.push(x.as_f64().unwrap_or(f64::NAN)),
            (Column::Bool(v), Value::Bool(b)) => v.push(Some(*b)),
            (Column::Text(v), Value::String(s)) => v.push(Some(s.clone())),
            (_, other) => {
                self.conflict.get_or_insert(format!("{key} = {other}"));
            }
        }
    }

    fn flatten(&mut self, prefix: &str, v: &Value) {
        let join = |k: &str| {
            if prefix.is_empty() {
                k.to_owned()
            } else {
                format!("{prefix}.{k}")
            }
        };
        match v {
            Value::Object(map) => {
                for (k, x) in map {
                    if prefix.is_empty() && k == "timestamp" {
                        continue;
                    }
                    self.flatten(&join(k), x);
                }
            }
            Value::Array(items) => {
                for (i, x) in items.iter().enumerate() {
                    let name = match x {
                        Value::Object(m) => match m.get("name") {
                            Some(Value::String(n)) => n.clone(),
                            _ => i.to_string(),
                        },
                        _ => i.to_string(),
                    };
                    match x {
                        Value::Object(m) => {
                            for (k, y) in m {
                                if k != "name" {
                                    self.flatten(&format!("{}.{k}", join(&name)), y);
                                }
                            }
                        }
                        other => self.flatten(&join(&name), other),
                    }
                }
            }
            Value::Null => {}
            scalar => self.put(prefix.to_owned(), scalar),
        }
    }
}

/// Map a reader error to its exception: a file that cannot be opened is `FileNotFoundError` /
/// `OSError` (with the path); a newer schema `UnsupportedError`; anything else `VsaError`.
pub fn read_error(e: ReadError) -> PyErr {
    let message = e.to_string();
    match &e {
        ReadError::Open { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            pyo3::exceptions::PyFileNotFoundError::new_err(message)
        }
        ReadError::Open { .. } | ReadError::Io { .. } => {
            pyo3::exceptions::PyOSError::new_err(message)
        }
        ReadError::NewerSchema { .. } => errors::error(Kind::Unsupported, None, message),
        _ => errors::error(Kind::Other, None, message),
    }
}

/// One topic's log times and columns.
pub(crate) struct TopicColumns {
    times: Vec<u64>,
    columns: Columns,
    bad: Option<String>,
}

/// Every topic `want` accepts, read in one pass (without the GIL: no Python object is touched).
pub(crate) fn collect(
    path: &std::path::Path,
    want: impl Fn(&str) -> bool,
) -> Result<(vsa_log::LogSummary, BTreeMap<String, TopicColumns>), ReadError> {
    let mut topics: BTreeMap<String, TopicColumns> = BTreeMap::new();
    let summary = vsa_log::for_each_message(path, |m| {
        if !want(m.topic) {
            return;
        }
        let t = topics
            .entry(m.topic.to_owned())
            .or_insert_with(|| TopicColumns {
                times: Vec::new(),
                columns: Columns::default(),
                bad: None,
            });
        if t.bad.is_some() {
            return;
        }
        match serde_json::from_slice::<Value>(m.data) {
            Ok(v) => {
                t.times.push(m.log_time_ns);
                t.columns.push_row(&v);
            }
            Err(e) => t.bad = Some(format!("message {} is not JSON: {e}", m.sequence)),
        }
    })?;
    Ok((summary, topics))
}

/// One topic's columns as a dict of numpy arrays (see the [module docs](self)).
pub(crate) fn to_dict<'py>(
    py: Python<'py>,
    file: &std::path::Path,
    topic: &str,
    t: TopicColumns,
) -> PyResult<Bound<'py, PyDict>> {
    let TopicColumns {
        times,
        columns,
        bad,
    } = t;
    if let Some(e) = bad.or(columns.conflict.clone()) {
        return Err(errors::error(
            Kind::Other,
            Some("topic"),
            format!("{}: {topic}: {e}", file.display()),
        ));
    }
    let out = PyDict::new(py);
    let secs: Vec<f64> = times.iter().map(|&t| t as f64 * 1e-9).collect();
    out.set_item("log_time_ns", times.into_pyarray(py))?;
    out.set_item("time_secs", secs.into_pyarray(py))?;
    let Columns {
        mut columns, order, ..
    } = columns;
    let numpy = py.import("numpy")?;
    for key in order {
        let Some(column) = columns.remove(&key) else {
            continue;
        };
        match column {
            Column::Number(v) => out.set_item(&key, v.into_pyarray(py))?,
            Column::Bool(v) if v.iter().all(Option::is_some) => {
                let v: Vec<bool> = v.into_iter().map(|b| b.unwrap_or(false)).collect();
                out.set_item(&key, v.into_pyarray(py))?
            }
            Column::Bool(v) => {
                let list = PyList::new(py, v)?;
                out.set_item(&key, numpy.call_method1("array", (list, "object"))?)?
            }
            Column::Text(v) => {
                let list = PyList::new(py, v)?;
                out.set_item(&key, numpy.call_method1("array", (list, "object"))?)?
            }
        }
    }
    Ok(out)
}

/// The messages of one topic of an MCAP log, as numpy arrays.
///
/// Parameters
/// ----------
/// path : str or os.PathLike
///     The log (any MCAP file vsa writes; a file cut short by SIGKILL gives what it holds).
/// topic : str
///     The topic, e.g. ``"/damp/switching/sim/joint_1/joint_states"``.
///
/// Returns
/// -------
/// dict[str, numpy.ndarray]
///     ``log_time_ns`` (uint64) and ``time_secs`` (float64), shape (N,), then one array of
///     shape (N,) per field, named by its path (``joints.shaft.position``; numbers float64
///     with NaN where a message leaves the field out, booleans bool, strings object).
///
/// Raises
/// ------
/// ConfigError
///     The log has no such topic (the message lists the topics it has).
/// FileNotFoundError
///     No such file.
/// VsaError
///     Not an MCAP file, or one too damaged to read.
#[pyfunction]
#[pyo3(signature = (path, topic))]
pub fn read_topic<'py>(
    py: Python<'py>,
    path: PathBuf,
    topic: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let (summary, mut topics) = py
        .detach(|| collect(&path, |t| t == topic))
        .map_err(read_error)?;
    if !summary.topics.contains_key(topic) {
        let have: Vec<&str> = summary.topics.keys().map(String::as_str).collect();
        return Err(errors::config(
            "topic",
            format!(
                "{}: no topic {topic:?}; the log has {}",
                summary.path.display(),
                if have.is_empty() {
                    "none".to_owned()
                } else {
                    have.join(", ")
                }
            ),
        ));
    }
    let t = topics.remove(topic).unwrap_or(TopicColumns {
        times: Vec::new(),
        columns: Columns::default(),
        bad: None,
    });
    to_dict(py, &path, topic, t)
}

/// What a log holds: its topics, metadata, configuration and summary message.
///
/// Parameters
/// ----------
/// path : str or os.PathLike
///     The log.
///
/// Returns
/// -------
/// dict
///     ``topics``: ``{topic: {"schema": str, "schema_version": int | None, "message_count":
///     int}}``; ``metadata``: ``{name: {key: value}}``; ``config``: the resolved configuration
///     (the ``config`` record's ``json``, parsed) or ``None``; ``config_toml``: the same as the
///     experiment file that repeats the run, or ``None``; ``summaries``: every message on the
///     experiment's ``…/summary`` topic, parsed (``vsa damp`` writes one per law), ``summary``
///     the last of them or ``None``, ``summary_topic`` its topic; ``message_count`` (int);
///     ``truncated``: ``None``, or why the file ends early (a log cut short).
#[pyfunction]
#[pyo3(signature = (path))]
pub fn read_log<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let (summary, last_summary) = py
        .detach(|| {
            let mut all: Vec<(String, Vec<u8>)> = Vec::new();
            let s = vsa_log::for_each_message(&path, |m| {
                if m.topic.ends_with("/summary") {
                    all.push((m.topic.to_owned(), m.data.to_vec()));
                }
            })?;
            Ok::<_, ReadError>((s, all))
        })
        .map_err(read_error)?;
    let json = py.import("json")?;
    let out = PyDict::new(py);
    let topics = PyDict::new(py);
    for (name, t) in &summary.topics {
        let d = PyDict::new(py);
        d.set_item("schema", &t.schema_name)?;
        d.set_item("schema_version", t.schema_version)?;
        d.set_item("message_count", t.message_count)?;
        topics.set_item(name, d)?;
    }
    out.set_item("topics", topics)?;
    let metadata = PyDict::new(py);
    for m in &summary.metadata {
        metadata.set_item(&m.name, m.entries.clone())?;
    }
    out.set_item("metadata", metadata)?;
    let config = summary.metadata("config");
    match config.and_then(|c| c.get("json")) {
        Some(text) => out.set_item("config", json.call_method1("loads", (text,))?)?,
        None => out.set_item("config", py.None())?,
    }
    out.set_item("config_toml", config.and_then(|c| c.get("toml")).cloned())?;
    let summaries = PyList::empty(py);
    for (_, data) in &last_summary {
        let text = String::from_utf8_lossy(data).into_owned();
        summaries.append(json.call_method1("loads", (text,))?)?;
    }
    match last_summary.last() {
        Some((topic, _)) => {
            out.set_item("summary", summaries.get_item(summaries.len() - 1)?)?;
            out.set_item("summary_topic", topic)?;
        }
        None => {
            out.set_item("summary", py.None())?;
            out.set_item("summary_topic", py.None())?;
        }
    }
    out.set_item("summaries", summaries)?;
    out.set_item("message_count", summary.message_count)?;
    out.set_item(
        "truncated",
        summary.truncated.as_ref().map(ToString::to_string),
    )?;
    Ok(out)
}
