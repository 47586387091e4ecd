//! `vsa report`: an experiment's log read back and shown: its summary as tables, PNG plots of
//! what the experiment is about, and one self-contained HTML page (`docs/report.md`).
//!
//! Everything comes from the log, through `vsa_log`'s reader (typed messages; nothing is
//! recomputed from a configuration):
//!
//! 1. [`load`] reads the `config` metadata record for the experiment (`damp`, `kick`, `ilc`,
//!    `energy`, `throw`, and `vsa play`'s playbacks), refuses a log of anything else and any channel written with a newer
//!    schema version than this build knows, and hands the file to the experiment's module, which
//!    reads its topics into summary [`Table`]s and [`Figure`]s (data series with their axes,
//!    legends, bands and markers, e.g. the paper's settling time).
//! 2. A log cut short (the run was killed: no summary section, an unfinished chunk) or
//!    interrupted is reported with what it holds, and [`Report::warnings`] says so.
//! 3. [`write_pngs`] draws each figure (plotters, bitmap backend, the vendored font) and returns
//!    where each panel's plotting area is in its image; [`write_html`] embeds the PNGs as
//!    base64 data URIs in one page with the tables and the warnings.

mod damp;
mod draw;
mod energy;
pub mod html;
mod ilc;
mod kick;
mod play;
mod throw;

use std::path::{Path, PathBuf};

use serde::Serialize;
use vsa_log::messages::KNOWN_SCHEMAS;
use vsa_log::{ReadError, TopicMessages};

pub use draw::{PixelRect, PlotFile, write_pngs};
pub use html::{HtmlLayout, write_html};

/// The experiments `vsa report` knows, as named in the log's `config` record (`experiment`).
pub const EXPERIMENTS: [&str; 6] = ["damp", "kick", "ilc", "energy", "throw", "play"];

/// Why a report could not be made. Each variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// The reader refused the file (cannot open it, not MCAP, corrupt, a newer schema, …).
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The log has no `config` metadata record: not written by a `vsa` experiment.
    #[error("{}: no `config` metadata record: not the log of a vsa experiment (one of {})", path.display(), EXPERIMENTS.join(", "))]
    NoConfig {
        /// The file.
        path: PathBuf,
    },
    /// The `config` record names no experiment (e.g. a `vsa read` log).
    #[error("{}: the `config` metadata record has no `experiment` (keys: {}): not the log of an experiment (one of {}); a `vsa read` log has nothing to report", path.display(), keys.join(", "), EXPERIMENTS.join(", "))]
    NoExperiment {
        /// The file.
        path: PathBuf,
        /// The keys the record has.
        keys: Vec<String>,
    },
    /// The `config` record names an experiment this build does not report.
    #[error("{}: experiment = {found:?} is not one vsa report knows (one of {})", path.display(), EXPERIMENTS.join(", "))]
    UnknownExperiment {
        /// The file.
        path: PathBuf,
        /// The name found.
        found: String,
    },
    /// A channel's schema is newer than this build knows (checked for every topic up front).
    #[error("{}: topic {topic} has {schema_name} schema version {found}; this vsa knows versions up to {supported}: update vsa", path.display())]
    NewerSchema {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The schema.
        schema_name: String,
        /// The version in the file.
        found: u32,
        /// The newest version known.
        supported: u32,
    },
    /// A value the report needs from the `config` record is missing or malformed.
    #[error("{}: config record: {key} {problem}", path.display())]
    Config {
        /// The file.
        path: PathBuf,
        /// The key (`json`, `config.band_rad`).
        key: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// Drawing a plot failed.
    #[error("drawing {}: {message}", path.display())]
    Plot {
        /// The PNG.
        path: PathBuf,
        /// plotters' error.
        message: String,
    },
    /// Writing an output failed.
    #[error("writing {}: {source}", path.display())]
    Write {
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

impl ReportError {
    /// Whether the error is about the input the user gave (exit code 2 in `vsa report`): a file
    /// that cannot be opened, is not MCAP, is not an experiment's log, or needs a newer vsa.
    /// Otherwise (a corrupt log, a plot or write failure) it is an error of the run (exit 1).
    pub fn is_usage(&self) -> bool {
        match self {
            Self::Read(e) => matches!(
                e,
                ReadError::Open { .. } | ReadError::NotMcap { .. } | ReadError::NewerSchema { .. }
            ),
            Self::NoConfig { .. }
            | Self::NoExperiment { .. }
            | Self::UnknownExperiment { .. }
            | Self::NewerSchema { .. } => true,
            Self::Config { .. } | Self::Plot { .. } | Self::Write { .. } => false,
        }
    }
}

/// A summary table: a title, column names and rows of cells (already formatted, with units in
/// the column names).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Table {
    /// What the rows are (`settling per law`).
    pub title: String,
    /// Column names.
    pub columns: Vec<String>,
    /// Rows, each as long as `columns`.
    pub rows: Vec<Vec<String>>,
    /// In the text form, numbers right-aligned (a table of columns) or every cell left-aligned
    /// (a list of key/value pairs).
    #[serde(skip)]
    pub numbers_right: bool,
}

impl Table {
    fn new(title: impl Into<String>, columns: &[&str]) -> Self {
        Self {
            title: title.into(),
            columns: columns.iter().map(|c| (*c).to_owned()).collect(),
            rows: Vec::new(),
            numbers_right: true,
        }
    }

    /// A two-column table of ordered key/value pairs.
    fn pairs(title: impl Into<String>, pairs: Vec<(&str, String)>) -> Self {
        let mut t = Self::new(title, &["quantity", "value"]);
        t.numbers_right = false;
        t.rows = pairs
            .into_iter()
            .map(|(k, v)| vec![k.to_owned(), v])
            .collect();
        t
    }

    /// The table as aligned text (title line, header, rows).
    pub fn to_text(&self) -> String {
        let mut widths: Vec<usize> = self.columns.iter().map(|c| c.chars().count()).collect();
        for r in &self.rows {
            for (w, c) in widths.iter_mut().zip(r) {
                *w = (*w).max(c.chars().count());
            }
        }
        let line = |cells: &[String]| {
            let mut s = String::new();
            for (i, (c, w)) in cells.iter().zip(&widths).enumerate() {
                if i > 0 {
                    s.push_str("  ");
                }
                let pad = w.saturating_sub(c.chars().count());
                // Numbers right-aligned, words (and the first column) left-aligned.
                let numeric = c
                    .chars()
                    .next()
                    .is_some_and(|ch| ch.is_ascii_digit() || ch == '-' || ch == '+');
                if i == 0 || !numeric || !self.numbers_right {
                    s.push_str(c);
                    s.extend(std::iter::repeat_n(' ', pad));
                } else {
                    s.extend(std::iter::repeat_n(' ', pad));
                    s.push_str(c);
                }
            }
            s.trim_end().to_owned() + "\n"
        };
        let mut out = format!("{}\n", self.title);
        out.push_str(&line(&self.columns));
        for r in &self.rows {
            out.push_str(&line(r));
        }
        out
    }
}

/// A colour of the plots' palette (matplotlib's `tab10`), by index.
pub type Colour = usize;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stroke {
    /// A solid line.
    Solid,
    /// A dashed line.
    Dashed,
    /// Dots at the points, joined by a line.
    Dots,
}

/// One data series of a [`Panel`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Series {
    /// The legend's label.
    pub label: String,
    /// The points (x, y), in the panel's units.
    #[serde(skip)]
    pub points: Vec<(f64, f64)>,
    /// The palette colour.
    pub colour: Colour,
    /// How it is drawn.
    pub stroke: Stroke,
}

/// A vertical or horizontal line or a point marked on a [`Panel`] (a switch time, the paper's
/// value, an optimum).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Marker {
    /// A vertical line at `x`.
    VLine {
        /// Where.
        x: f64,
        /// The legend's label (one entry per distinct label).
        label: String,
        /// The palette colour.
        colour: Colour,
        /// Dashed (the paper's values) or solid.
        dashed: bool,
    },
    /// A horizontal line at `y`.
    HLine {
        /// Where.
        y: f64,
        /// The legend's label.
        label: String,
        /// The palette colour.
        colour: Colour,
        /// Dashed or solid.
        dashed: bool,
    },
    /// A filled circle at `(x, y)`.
    Point {
        /// Where (x).
        x: f64,
        /// Where (y).
        y: f64,
        /// The legend's label.
        label: String,
        /// The palette colour.
        colour: Colour,
    },
}

/// A horizontal band `[lo, hi]` shaded across a panel (the settling band).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Band {
    /// Lower edge.
    pub lo: f64,
    /// Upper edge.
    pub hi: f64,
    /// The legend's label.
    pub label: String,
}

/// One chart of a [`Figure`]: axes with units, series, markers and a band.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Panel {
    /// The caption.
    pub title: String,
    /// The x axis label, with its unit (`time t (s)`).
    pub x_label: String,
    /// The y axis label, with its unit.
    pub y_label: String,
    /// The data.
    pub series: Vec<Series>,
    /// Lines and points marked.
    pub markers: Vec<Marker>,
    /// A shaded band.
    pub band: Option<Band>,
    /// A logarithmic y axis (the ILC error per iteration).
    pub log_y: bool,
    /// A logarithmic x axis (a stiffness over decades).
    pub log_x: bool,
    /// An x axis of whole numbers (iterations): ticks only at integers.
    pub x_integers: bool,
}

impl Panel {
    fn new(title: impl Into<String>, x_label: &str, y_label: &str) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.to_owned(),
            y_label: y_label.to_owned(),
            series: Vec::new(),
            markers: Vec::new(),
            band: None,
            log_y: false,
            log_x: false,
            x_integers: false,
        }
    }

    fn line(&mut self, label: impl Into<String>, points: Vec<(f64, f64)>, colour: Colour) {
        self.push(label, points, colour, Stroke::Solid);
    }

    fn push(
        &mut self,
        label: impl Into<String>,
        points: Vec<(f64, f64)>,
        colour: Colour,
        stroke: Stroke,
    ) {
        self.series.push(Series {
            label: label.into(),
            points,
            colour,
            stroke,
        });
    }

    /// Whether the panel has anything to draw.
    pub fn has_data(&self) -> bool {
        self.series.iter().any(|s| !s.points.is_empty())
    }
}

/// One PNG: a title over panels stacked vertically.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Figure {
    /// The file's stem (`damp_response` gives `damp_response.png`).
    pub name: String,
    /// The title above the panels.
    pub title: String,
    /// The panels, top to bottom.
    pub panels: Vec<Panel>,
}

/// An experiment's log, read back.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// The log.
    pub path: PathBuf,
    /// The experiment (`damp`, …).
    pub experiment: String,
    /// `vsa --version` of the run that wrote it, when recorded.
    pub vsa_version: Option<String>,
    /// The summary tables, in order.
    pub tables: Vec<Table>,
    /// The experiment's summary messages as they are in the log (`vsa.DampSummary`, …).
    pub summaries: Vec<serde_json::Value>,
    /// The plots.
    pub figures: Vec<Figure>,
    /// What the reader should know: a log cut short, an interrupted or failed run, a plot left
    /// out for lack of data.
    pub warnings: Vec<String>,
    /// Whether the log was cut short (killed: no summary section or footer).
    pub truncated: bool,
    /// Messages read, over all topics.
    pub message_count: u64,
}

impl Report {
    /// Every table as text, separated by blank lines.
    pub fn tables_text(&self) -> String {
        self.tables
            .iter()
            .map(Table::to_text)
            .collect::<Vec<_>>()
            .join("\n")
    }
}

/// What an experiment module gets to build its part of the report.
struct Context<'a> {
    path: &'a Path,
    config: vsa_log::ConfigRecord,
    warnings: Vec<String>,
}

impl Context<'_> {
    /// Notes a topic that a complete log has but this one does not (cut short, or the run
    /// stopped before it).
    fn missing(&mut self, what: &str) {
        self.warnings.push(format!(
            "{what}: not in the log; its plot or table is left out"
        ));
    }

    /// The `json` entry of the config record, parsed.
    fn config_json(&self) -> Result<serde_json::Value, ReportError> {
        let text = self.config.get("json").ok_or_else(|| ReportError::Config {
            path: self.path.to_owned(),
            key: "json",
            problem: "is missing".into(),
        })?;
        serde_json::from_str(text).map_err(|e| ReportError::Config {
            path: self.path.to_owned(),
            key: "json",
            problem: format!("is not JSON: {e}"),
        })
    }
}

/// What an experiment module returns.
struct Part {
    tables: Vec<Table>,
    summaries: Vec<serde_json::Value>,
    figures: Vec<Figure>,
}

/// Reads the log at `path` into a [`Report`] (see the [module docs](self)).
pub fn load(path: impl AsRef<Path>) -> Result<Report, ReportError> {
    let path = path.as_ref();
    let summary = vsa_log::read_summary(path)?;
    let config = summary.config().ok_or_else(|| ReportError::NoConfig {
        path: path.to_owned(),
    })?;
    let experiment =
        config
            .get("experiment")
            .map(str::to_owned)
            .ok_or_else(|| ReportError::NoExperiment {
                path: path.to_owned(),
                keys: config.entries().keys().cloned().collect(),
            })?;
    if !EXPERIMENTS.contains(&experiment.as_str()) {
        return Err(ReportError::UnknownExperiment {
            path: path.to_owned(),
            found: experiment,
        });
    }
    for (topic, t) in &summary.topics {
        if let Some(found) = t.schema_version
            && let Some((_, supported)) = KNOWN_SCHEMAS.iter().find(|(n, _)| *n == t.schema_name)
            && found > *supported
        {
            return Err(ReportError::NewerSchema {
                path: path.to_owned(),
                topic: topic.clone(),
                schema_name: t.schema_name.clone(),
                found,
                supported: *supported,
            });
        }
    }
    let mut ctx = Context {
        path,
        config,
        warnings: Vec::new(),
    };
    if let Some(t) = &summary.truncated {
        ctx.warnings.push(format!(
            "log cut short (the run was killed?): {t}; {} messages read, the report shows what they hold",
            summary.message_count
        ));
    }
    let mut part = match experiment.as_str() {
        "damp" => damp::part(&mut ctx)?,
        "kick" => kick::part(&mut ctx)?,
        "ilc" => ilc::part(&mut ctx)?,
        "energy" => energy::part(&mut ctx)?,
        "play" => play::part(&mut ctx)?,
        _ => throw::part(&mut ctx)?,
    };
    if let Some(t) = loop_timing_table(&ctx, &summary)? {
        part.tables.push(t);
    }
    if part.summaries.is_empty() {
        ctx.warnings.push(format!(
            "no summary message in the log ({} messages read): the run did not finish writing it",
            summary.message_count
        ));
    }
    for f in &part.figures {
        for p in &f.panels {
            if !p.has_data() {
                ctx.warnings.push(format!(
                    "{}: panel \"{}\" has no data in the log",
                    f.name, p.title
                ));
            }
        }
    }
    Ok(Report {
        path: path.to_owned(),
        vsa_version: ctx.config.get("vsa_version").map(str::to_owned),
        experiment,
        tables: part.tables,
        summaries: part.summaries,
        figures: part.figures,
        warnings: ctx.warnings,
        truncated: summary.truncated.is_some(),
        message_count: summary.message_count,
    })
}

/// The control loops' timing, one row per `…/loop_timing` topic (`vsa.LoopTiming`): ticks, the
/// period's mean and largest value, the largest lateness against the deadline, the mean time in
/// read / control / write, and the overruns. `None` when the log has no such topic.
fn loop_timing_table(
    ctx: &Context<'_>,
    summary: &vsa_log::LogSummary,
) -> Result<Option<Table>, ReportError> {
    let is_timing = |topic: &str| {
        topic.ends_with("/loop_timing")
            && summary
                .topics
                .get(topic)
                .is_some_and(|t| t.schema_name == "vsa.LoopTiming")
    };
    let topics = vsa_log::read_topics::<vsa_log::LoopTiming>(ctx.path, is_timing)?;
    if topics.is_empty() {
        return Ok(None);
    }
    let mut table = Table::new(
        "Loop timing (vsa.LoopTiming; on the device's clock)",
        &[
            "topic",
            "ticks",
            "mean period (ms)",
            "max period (ms)",
            "max late (ms)",
            "mean read (ms)",
            "mean control (ms)",
            "mean write (ms)",
            "overruns",
        ],
    );
    let ms = |v: Option<f64>| fixed(v.map(|s| s * 1e3), 3);
    for t in &topics {
        let m: Vec<&vsa_log::LoopTiming> = t.messages.iter().map(|m| &m.message).collect();
        let n = m.len();
        let mean = |f: &dyn Fn(&vsa_log::LoopTiming) -> f64| {
            (n > 0).then(|| m.iter().map(|x| f(x)).sum::<f64>() / n as f64)
        };
        let periods: Vec<f64> = m.iter().filter_map(|x| x.period_secs).collect();
        let max = |v: &mut dyn Iterator<Item = f64>| v.reduce(f64::max);
        table.rows.push(vec![
            t.topic.clone(),
            n.to_string(),
            ms((!periods.is_empty()).then(|| periods.iter().sum::<f64>() / periods.len() as f64)),
            ms(max(&mut periods.iter().copied())),
            ms(max(&mut m.iter().map(|x| x.late_secs))),
            ms(mean(&|x| x.read_secs)),
            ms(mean(&|x| x.control_secs)),
            ms(mean(&|x| x.write_secs)),
            m.iter().filter(|x| x.overrun).count().to_string(),
        ]);
    }
    Ok(Some(table))
}

/// The messages of a typed topic read in one pass, as `(topic, messages)`, or a warning when
/// the log does not have it.
fn topic_or_warn<T: vsa_log::Message>(
    ctx: &mut Context<'_>,
    topic: &str,
) -> Result<Option<TopicMessages<T>>, ReportError> {
    match vsa_log::read_topic::<T>(ctx.path, topic) {
        Ok(m) => Ok(Some(m)),
        Err(ReadError::NoSuchTopic { .. }) => {
            ctx.missing(topic);
            Ok(None)
        }
        Err(e) => Err(e.into()),
    }
}

/// A message serialized for [`Report::summaries`].
fn to_value<T: Serialize>(m: &T) -> serde_json::Value {
    serde_json::to_value(m).unwrap_or(serde_json::Value::Null)
}

/// Seconds from a log time in ns.
fn secs(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// A number for a table: `-` when absent, else `digits` decimals.
fn fixed(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_owned(), |x| format!("{x:.digits$}"))
}

/// A number for a table in scientific notation: `-` when absent.
fn sci(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_owned(), |x| format!("{x:.3e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_align_numbers_right_and_pairs_left() {
        let mut t = Table::new("laws", &["law", "settling (s)", "stop"]);
        t.rows
            .push(vec!["kmin".into(), "2.240".into(), "completed".into()]);
        t.rows
            .push(vec!["switching".into(), "-".into(), "interrupted".into()]);
        assert_eq!(
            t.to_text(),
            "laws\nlaw        settling (s)  stop\nkmin              2.240  completed\nswitching             -  interrupted\n"
        );
        let p = Table::pairs(
            "kick",
            vec![("rate (Hz)", "1000".into()), ("stop", "completed".into())],
        );
        assert_eq!(
            p.to_text(),
            "kick\nquantity   value\nrate (Hz)  1000\nstop       completed\n"
        );
    }

    #[test]
    fn a_log_that_is_not_an_experiments_is_a_usage_error() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("read.mcap");
        let mut rec = vsa_log::Recorder::create(&path).expect("create");
        rec.config(&vsa_log::ConfigRecord::new().with("port", "/dev/ttyUSB0"))
            .expect("config");
        rec.finish().expect("finish");
        let e = load(&path).expect_err("no experiment");
        assert!(e.is_usage());
        assert!(matches!(&e, ReportError::NoExperiment { keys, .. } if keys == &["port"]));
        assert!(e.to_string().contains(&*path.to_string_lossy()));
        let e = load(dir.path().join("none.mcap")).expect_err("no file");
        assert!(e.is_usage(), "{e}");
    }
}
