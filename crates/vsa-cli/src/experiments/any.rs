//! Any experiment from its configuration: the experiment file's text (`vsa run FILE`), or a
//! TOML table of experiment `kind` (a sweep's point, a Python dict), parsed, resolved and run
//! in this process, returning the summary `vsa <exp> --json` prints. What `vsa sweep` and the
//! Python module (`vsa.run`) run.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use serde_json::Value;

use super::catalog::{ExperimentKind, strip_experiment_key};
use crate::config::device::Target;
use crate::config::{FileError, Invalid, from_table, from_toml};

/// Why an experiment did not run.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The configuration: malformed TOML, an unknown key, a value out of range, a device the
    /// experiment does not support. Nothing ran and nothing was written.
    #[error("{message}")]
    Config {
        /// The key at fault (`plant.inertia_kg_m2`, `experiment`, `.` for the document).
        key: String,
        /// The whole message (the file, the key, the value, what is allowed, the line).
        message: String,
    },
    /// A run on real cubes that was not confirmed (`confirm`): nothing was opened.
    #[error(
        "device.kind = \"serial\": a run on real cubes moves them; confirm it (vsa.run(..., confirm=True), vsa run --yes) or use the virtual bus (kind = \"virtual\")"
    )]
    NotConfirmed,
    /// The run started and failed (its log is finalized with what it holds).
    #[error("{0}")]
    Run(String),
}

impl From<FileError> for ExperimentError {
    fn from(e: FileError) -> Self {
        let key = match &e {
            FileError::Toml { key, .. } => key.clone(),
            FileError::Read { .. } => ".".into(),
        };
        ExperimentError::Config {
            key,
            message: e.to_string(),
        }
    }
}

impl From<Invalid> for ExperimentError {
    fn from(e: Invalid) -> Self {
        ExperimentError::Config {
            key: e.key.clone(),
            message: e.to_string(),
        }
    }
}

/// Run an experiment file's `text` (from `origin`, for messages): its `experiment` key names the
/// experiment ([`strip_experiment_key`]). `out`, when given, replaces the file's output path.
/// `confirm` must be set for a run on real cubes. Returns the experiment and its summary.
pub fn run_text(
    text: &str,
    origin: &str,
    out: Option<&Path>,
    confirm: bool,
    stop: &AtomicBool,
) -> Result<(ExperimentKind, Value), ExperimentError> {
    let (kind, rest) = strip_experiment_key(text, origin, None)?;
    let kind = kind.ok_or_else(|| ExperimentError::Config {
        key: "experiment".into(),
        message: format!("{origin}: experiment: missing"),
    })?;
    // The experiment's own parser on the text first: its errors name the file's lines (the
    // table below goes through text again, without them).
    parse(kind, &rest, origin)?;
    let mut table: toml::Table = from_toml(&rest, origin)?;
    if let Some(out) = out {
        table.insert("out".into(), toml::Value::String(out.display().to_string()));
    }
    Ok((kind, run_table(kind, table, origin, confirm, stop)?))
}

/// Parse `text` as experiment `kind`'s configuration (and drop it).
fn parse(kind: ExperimentKind, text: &str, origin: &str) -> Result<(), FileError> {
    use super::{damp, energy, ilc, kick, throw};
    match kind {
        ExperimentKind::Damp => from_toml::<damp::DampConfig>(text, origin).map(drop),
        ExperimentKind::Kick => from_toml::<kick::KickConfig>(text, origin).map(drop),
        ExperimentKind::Ilc => from_toml::<ilc::IlcConfig>(text, origin).map(drop),
        ExperimentKind::Energy => from_toml::<energy::EnergyConfig>(text, origin).map(drop),
        ExperimentKind::Throw => from_toml::<throw::ThrowConfig>(text, origin).map(drop),
    }
}

/// Run experiment `kind` from its configuration `table` (without the `experiment` key).
pub fn run_table(
    kind: ExperimentKind,
    table: toml::Table,
    origin: &str,
    confirm: bool,
    stop: &AtomicBool,
) -> Result<Value, ExperimentError> {
    use super::{damp, energy, ilc, kick, throw};
    let run = |e: &dyn std::fmt::Display| ExperimentError::Run(e.to_string());
    let json =
        |v: Result<Value, serde_json::Error>| v.map_err(|e| ExperimentError::Run(e.to_string()));
    match kind {
        ExperimentKind::Damp => {
            let c: damp::DampConfig = from_table(table, origin)?;
            let r = c.resolve(false)?;
            if matches!(r.target, Target::Serial { .. }) && !confirm {
                return Err(ExperimentError::NotConfirmed);
            }
            json(serde_json::to_value(
                damp::run(&r, stop, &mut ()).map_err(|e| run(&e))?,
            ))
        }
        ExperimentKind::Kick => {
            let r = from_table::<kick::KickConfig>(table, origin)?.resolve()?;
            json(serde_json::to_value(
                kick::run(&r, stop, &mut ()).map_err(|e| run(&e))?,
            ))
        }
        ExperimentKind::Ilc => {
            let r = from_table::<ilc::IlcConfig>(table, origin)?.resolve()?;
            json(serde_json::to_value(
                ilc::run(&r, stop, &mut ()).map_err(|e| run(&e))?,
            ))
        }
        ExperimentKind::Energy => {
            let r = from_table::<energy::EnergyConfig>(table, origin)?.resolve()?;
            json(serde_json::to_value(
                energy::run(&r, stop, &mut ()).map_err(|e| run(&e))?,
            ))
        }
        ExperimentKind::Throw => {
            let r = from_table::<throw::ThrowConfig>(table, origin)?.resolve()?;
            json(serde_json::to_value(
                throw::run(&r, stop, &mut |_| {}).map_err(|e| run(&e))?,
            ))
        }
    }
}
