//! The flags of an experiment are its configuration struct (`clap::Args` + `serde`): this puts
//! the struct's `Default` into the flags (so `--help` shows the real defaults and they are
//! declared once, in the library) and lays the flags given on the command line over a TOML file.

use std::path::Path;

use clap::parser::ValueSource;
use clap::{ArgMatches, Command};
use serde::Serialize;
use serde::de::DeserializeOwned;
use vsa_cli::config::{FileError, from_table, from_toml, lookup_key, set_key};
use vsa_cli::experiments::catalog::{ExperimentKind, strip_experiment_key};

/// `table`'s leaves by dotted path (`plant.inertia_kg_m2`).
fn leaves(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in table {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => leaves(&path, t, out),
            other => out.push((path, other.clone())),
        }
    }
}

/// A flag's text for a TOML value: numbers in shortest round-trip form, lists comma-separated.
fn render(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(x) => x.to_string(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::Array(a) => a.iter().map(render).collect::<Vec<_>>().join(","),
        other => other.to_string(),
    }
}

/// Set the default of every flag of `cmd` whose id is a key path of `defaults` to that value.
pub fn with_defaults<T: Serialize>(mut cmd: Command, defaults: &T) -> Command {
    let Ok(table) = toml::Table::try_from(defaults) else {
        return cmd;
    };
    let mut flat = Vec::new();
    leaves("", &table, &mut flat);
    for (path, value) in flat {
        if cmd.get_arguments().any(|a| a.get_id().as_str() == path) {
            let text = render(&value);
            cmd = cmd.mut_arg(path.as_str(), |a| a.default_value(text).required(false));
        }
    }
    cmd
}

/// The configuration: the file at `file` (or the defaults), with every flag given on the
/// command line (`matches`, parsed into `given`) laid over the key of the same path. Unknown
/// keys and wrong types name the key with its table prefix (and the file's line).
///
/// An experiment's file may name its experiment (`experiment = "damp"`, what `--print-config`
/// prints and `vsa run` reads): with `experiment` given, that key is checked and dropped.
pub fn merge<T: Serialize + DeserializeOwned>(
    file: Option<&Path>,
    given: &T,
    matches: &ArgMatches,
    experiment: Option<ExperimentKind>,
) -> Result<(T, toml::Table), FileError> {
    let mut table = match file {
        Some(path) => {
            let origin = path.display().to_string();
            let text = std::fs::read_to_string(path).map_err(|source| FileError::Read {
                path: origin.clone(),
                source,
            })?;
            let text = match experiment {
                Some(kind) => strip_experiment_key(&text, &origin, Some(kind))?.1,
                None => text,
            };
            // Checked as typed first, for errors with the file's lines.
            from_toml::<T>(&text, &origin)?;
            text.parse::<toml::Table>().map_err(|e| FileError::Toml {
                origin,
                key: ".".into(),
                message: e.message().to_owned(),
                line: None,
            })?
        }
        None => toml::Table::new(),
    };
    let flags = toml::Table::try_from(given).map_err(|e| FileError::Toml {
        origin: "flags".into(),
        key: ".".into(),
        message: e.to_string(),
        line: None,
    })?;
    for id in matches.ids() {
        let id = id.as_str();
        if matches.value_source(id) == Some(ValueSource::CommandLine)
            && let Some(v) = lookup_key(&flags, id)
        {
            // A path through a value is the file's type error, reported when it is parsed.
            let _ = set_key(&mut table, id, v.clone());
        }
    }
    let config = from_table::<T>(table.clone(), "flags")?;
    Ok((config, table))
}

/// Whether the flag `id` was given on the command line.
pub fn given(matches: &ArgMatches, id: &str) -> bool {
    matches.try_get_raw(id).is_ok_and(|v| v.is_some())
        && matches.value_source(id) == Some(ValueSource::CommandLine)
}
