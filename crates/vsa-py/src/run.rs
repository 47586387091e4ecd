//! `vsa.run(experiment)`: any experiment of the runner's TOML schema (docs/experiments.md), run
//! by the Rust library (`vsa_cli::experiments::any`, what `vsa run` and `vsa sweep` run), its
//! MCAP written, its summary and logged arrays returned.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use vsa_cli::experiments::any::{ExperimentError, run_table, run_text};
use vsa_cli::experiments::catalog::ExperimentKind;

use crate::errors::{self, Kind};
use crate::log::{collect, read_error, to_dict};

fn experiment_error(e: ExperimentError) -> PyErr {
    match e {
        ExperimentError::Config { key, message } => errors::config(&key, message),
        ExperimentError::NotConfirmed => errors::error(
            Kind::Unsupported,
            Some("device.kind"),
            ExperimentError::NotConfirmed.to_string(),
        ),
        ExperimentError::Run(message) => errors::error(Kind::Other, None, message),
    }
}

/// The configuration `experiment` names: a path to an experiment file, the file's text, or a
/// dict of its keys.
enum Source {
    Text { text: String, origin: String },
    Table(toml::Table),
}

fn source(py: Python<'_>, experiment: &Bound<'_, PyAny>) -> PyResult<Source> {
    if let Ok(d) = experiment.cast::<PyDict>() {
        // Through JSON: a dict of numbers, strings, booleans, lists and dicts is a TOML table.
        let text: String = py.import("json")?.call_method1("dumps", (d,))?.extract()?;
        let value: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| errors::config("experiment", format!("the dict is not JSON-like: {e}")))?;
        let table = toml::Table::try_from(value).map_err(|e| {
            errors::config("experiment", format!("the dict is not a TOML table: {e}"))
        })?;
        return Ok(Source::Table(table));
    }
    if let Ok(s) = experiment.cast::<PyString>() {
        let s = s.to_str()?;
        if s.contains('\n') || s.contains('=') {
            return Ok(Source::Text {
                text: s.to_owned(),
                origin: "<string>".into(),
            });
        }
    }
    let path: PathBuf = experiment.extract().map_err(|_| {
        errors::config(
            "experiment",
            "must be a path to an experiment file, the file's TOML text, or a dict of its keys",
        )
    })?;
    let text = std::fs::read_to_string(&path).map_err(|e| {
        pyo3::exceptions::PyFileNotFoundError::new_err(format!("{}: {e}", path.display()))
    })?;
    Ok(Source::Text {
        text,
        origin: path.display().to_string(),
    })
}

/// Run an experiment of the runner's schema (docs/experiments.md) with the Rust runner.
///
/// Parameters
/// ----------
/// experiment : str, os.PathLike or dict
///     An experiment file (``examples/experiments/damp.toml``), its TOML text, or a dict of its
///     keys, e.g. ``{"experiment": "damp", "law": "switching", "plant": {"inertia_kg_m2":
///     0.004}}``. The ``experiment`` key names the experiment (damp, kick, ilc, energy, throw).
/// out : str or os.PathLike, optional
///     Where the MCAP log goes; default the configuration's ``out`` (else the experiment's
///     default file name in the working directory).
/// confirm : bool, default False
///     Must be True for a run on real cubes (``[device] kind = "serial"``): they move.
/// arrays : bool, default True
///     Also read every logged topic but ``/log`` back into numpy arrays.
///
/// Returns
/// -------
/// dict
///     ``experiment`` (its name), ``out`` (the log's path), ``summary`` (what ``vsa <exp>
///     --json`` prints), and with ``arrays`` ``topics``: ``{topic: {field: numpy.ndarray}}``
///     as :func:`read_topic` gives them.
///
/// Raises
/// ------
/// ConfigError
///     Malformed TOML, an unknown key, a value out of range, an unsupported device (the message
///     names the key and, for a file, its line). Nothing runs.
/// UnsupportedError
///     A run on real cubes without ``confirm=True``.
/// VsaError
///     The run failed (its log is finalized with what it holds).
#[pyfunction]
#[pyo3(signature = (experiment, *, out = None, confirm = false, arrays = true))]
pub fn run<'py>(
    py: Python<'py>,
    experiment: &Bound<'py, PyAny>,
    out: Option<PathBuf>,
    confirm: bool,
    arrays: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let src = source(py, experiment)?;
    let stop = AtomicBool::new(false);
    let (kind, summary) = py
        .detach(|| match src {
            Source::Text { text, origin } => {
                run_text(&text, &origin, out.as_deref(), confirm, &stop)
            }
            Source::Table(mut table) => {
                let kind = match table.remove("experiment") {
                    Some(toml::Value::String(name)) => ExperimentKind::from_name(&name).ok_or_else(|| {
                        ExperimentError::Config {
                            key: "experiment".into(),
                            message: format!(
                                "experiment = \"{name}\" is not an experiment: must be one of {}",
                                vsa_cli::experiments::catalog::names()
                            ),
                        }
                    })?,
                    _ => {
                        return Err(ExperimentError::Config {
                            key: "experiment".into(),
                            message: format!(
                                "the dict has no \"experiment\" key naming the experiment (one of {})",
                                vsa_cli::experiments::catalog::names()
                            ),
                        });
                    }
                };
                if let Some(out) = &out {
                    table.insert("out".into(), toml::Value::String(out.display().to_string()));
                }
                Ok((kind, run_table(kind, table, "<dict>", confirm, &stop)?))
            }
        })
        .map_err(experiment_error)?;
    let log_path = summary
        .get("out")
        .and_then(|v| v.as_str())
        .map(PathBuf::from);
    let result = PyDict::new(py);
    result.set_item("experiment", kind.name())?;
    result.set_item("out", log_path.as_ref().map(|p| p.display().to_string()))?;
    let text = serde_json::to_string(&summary)
        .map_err(|e| errors::error(Kind::Other, None, e.to_string()))?;
    result.set_item(
        "summary",
        py.import("json")?.call_method1("loads", (text,))?,
    )?;
    if arrays && let Some(path) = log_path {
        let (_, topics) = py
            .detach(|| collect(&path, |t| t != "/log"))
            .map_err(read_error)?;
        let d = PyDict::new(py);
        for (topic, t) in topics {
            let cols = to_dict(py, &path, &topic, t)?;
            d.set_item(topic, cols)?;
        }
        result.set_item("topics", d)?;
    }
    Ok(result)
}
