//! Configuration shared by the experiments: the simulated plant ([`plant`]), the disturbance
//! ([`impact`]), the device to run on ([`device`]) and the safety envelope of hardware runs
//! ([`safety`]); and the machinery every experiment's configuration uses: loading TOML with
//! errors that name the key with its table prefix ([`from_toml`]), range errors with the same
//! prefixes ([`Invalid`]), and comparison by value ([`approx_eq`]).
//!
//! # One declaration per field
//! Each experiment's configuration is one struct that is both `serde::Deserialize` (the TOML
//! file) and, with the `cli` feature, `clap::Args` (the flags): the field's doc comment is the
//! flag's help and the rustdoc, its clap `id` is its TOML key path (`plant.inertia_kg_m2`), and
//! its default is the struct's `Default` (the binary injects it into the flags, so `--help`
//! shows it). A flag given on the command line overrides the file's key of the same path.
//! Unknown keys are errors (every table is `deny_unknown_fields`; no `#[serde(flatten)]`, which
//! would silently disable that).

pub mod chain;
pub mod device;
pub mod impact;
pub mod plant;
pub mod safety;

use std::fmt;

use serde::de::DeserializeOwned;

/// A configuration value that cannot be used: the key with its table prefix, the value as
/// given, and what is allowed. Nothing has been run or touched when one is returned.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct Invalid {
    /// The key with its table prefix, as in the TOML file (`plant.inertia_kg_m2`).
    pub key: String,
    /// The value as given (shortest round-trip formatting for numbers).
    pub value: String,
    /// What is wrong or allowed, e.g. `is out of range: must be a finite number > 0`.
    pub problem: String,
}

impl fmt::Display for Invalid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.value.is_empty() {
            write!(f, "{}: {}", self.key, self.problem)
        } else {
            write!(f, "{} = {} {}", self.key, self.value, self.problem)
        }
    }
}

impl Invalid {
    /// An `is out of range` error from the core's [`vsa_core::ConfigError`], its field named
    /// under `prefix` (`"plant"` turns `k_min_nm_per_rad` into `plant.k_min_nm_per_rad`; a field
    /// that already carries a prefix keeps it).
    pub fn from_core(prefix: &str, e: vsa_core::ConfigError) -> Self {
        let key = if prefix.is_empty() || e.field.contains('.') {
            e.field.to_owned()
        } else {
            format!("{prefix}.{}", e.field)
        };
        Self {
            key,
            value: e.value.to_string(),
            problem: format!("is out of range: {}", e.allowed),
        }
    }

    /// Any other problem with `key = value`.
    pub fn new(
        key: impl Into<String>,
        value: impl fmt::Display,
        problem: impl Into<String>,
    ) -> Self {
        Self {
            key: key.into(),
            value: value.to_string(),
            problem: problem.into(),
        }
    }
}

impl From<vsa_core::ConfigError> for Invalid {
    fn from(e: vsa_core::ConfigError) -> Self {
        Self::from_core("", e)
    }
}

/// Why a configuration file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file could not be read.
    #[error("reading the configuration {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The TOML is malformed, or a key is unknown or of the wrong type.
    #[error("{origin}: {key}: {message}{}", line.map(|l| format!(" (line {l})")).unwrap_or_default())]
    Toml {
        /// The file (or `flags`).
        origin: String,
        /// The key with its table prefix (`plant.inertia`), or `.` for the document itself.
        key: String,
        /// The parser's message, e.g. ``unknown field `inertia`, expected one of …``.
        message: String,
        /// The 1-based line, when the error points into a file.
        line: Option<usize>,
    },
}

/// Deserialize `T` from TOML `text` (from `origin`, a path or `flags`), naming the key with its
/// table prefix and the line on error.
pub fn from_toml<T: DeserializeOwned>(text: &str, origin: &str) -> Result<T, FileError> {
    let located = |e: &toml::de::Error| {
        e.span()
            .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
    };
    let de = toml::Deserializer::parse(text).map_err(|e| FileError::Toml {
        origin: origin.to_owned(),
        key: ".".into(),
        message: e.message().to_owned(),
        line: located(&e),
    })?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        let inner = e.into_inner();
        FileError::Toml {
            origin: origin.to_owned(),
            key,
            message: inner.message().to_owned(),
            line: located(&inner),
        }
    })
}

/// Deserialize `T` from a TOML table (a file with flags laid over it), naming the key on error.
pub fn from_table<T: DeserializeOwned>(table: toml::Table, origin: &str) -> Result<T, FileError> {
    // Through text, so the errors carry the same key paths as a file's.
    let text = toml::to_string(&table).map_err(|e| FileError::Toml {
        origin: origin.to_owned(),
        key: ".".into(),
        message: e.to_string(),
        line: None,
    })?;
    from_toml(&text, origin)
}

/// The value at a dotted key path (`plant.inertia_kg_m2`) of a TOML table.
pub fn lookup_key<'a>(table: &'a toml::Table, path: &str) -> Option<&'a toml::Value> {
    let mut parts = path.split('.').peekable();
    let mut t = table;
    while let Some(p) = parts.next() {
        let v = t.get(p)?;
        if parts.peek().is_none() {
            return Some(v);
        }
        t = v.as_table()?;
    }
    None
}

/// Set the value at a dotted key path, creating the tables on the way; an error when a part of
/// the path is a value, not a table.
pub fn set_key(table: &mut toml::Table, path: &str, value: toml::Value) -> Result<(), String> {
    let mut parts: Vec<&str> = path.split('.').collect();
    let last = parts.pop().ok_or("names no key")?;
    let mut t = table;
    for p in parts {
        let entry = t
            .entry(p.to_owned())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| format!("cannot be set: `{p}` is not a table"))?;
    }
    t.insert(last.to_owned(), value);
    Ok(())
}

/// Whether two configuration numbers are the same value: equal within a relative `1e-9` (so a
/// typed `0.00326` and the default computed as `0.001 + 0.226·0.1²` compare equal).
pub fn approx_eq(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

/// [`approx_eq`] for optional values (both absent, or both present and equal).
pub fn approx_eq_opt(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => approx_eq(a, b),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        inertia_kg_m2: f64,
    }
    #[derive(Debug, serde::Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Outer {
        rate_hz: f64,
        plant: Inner,
    }

    #[test]
    fn toml_errors_name_the_key_with_its_table_and_the_line() {
        let e = from_toml::<Outer>("rate_hz = 1.0\n[plant]\ninertia = 1\n", "x.toml")
            .expect_err("unknown key");
        let text = e.to_string();
        assert!(
            text.starts_with("x.toml: plant.inertia: unknown field `inertia`"),
            "{text}"
        );
        assert!(text.ends_with("(line 3)"), "{text}");
        let e = from_toml::<Outer>("rate_hz = 1.0\n[plant]\ninertia_kg_m2 = \"a\"\n", "x.toml")
            .expect_err("wrong type");
        assert!(
            e.to_string()
                .contains("plant.inertia_kg_m2: invalid type: string"),
            "{e}"
        );
        let e = from_toml::<Outer>("rate_hz = = 1", "x.toml").expect_err("malformed");
        assert!(e.to_string().starts_with("x.toml: .: "), "{e}");
    }

    #[test]
    fn core_errors_get_their_table_prefix() {
        let core = vsa_core::error::positive("k_min_nm_per_rad", -1.0).expect_err("negative");
        let e = Invalid::from_core("plant", core);
        assert_eq!(
            e.to_string(),
            "plant.k_min_nm_per_rad = -1 is out of range: must be a finite number > 0"
        );
        let core = vsa_core::error::positive("plant.inertia_kg_m2", 0.0).expect_err("zero");
        assert_eq!(Invalid::from_core("plant", core).key, "plant.inertia_kg_m2");
    }

    #[test]
    fn numbers_compare_by_value() {
        assert!(approx_eq(0.001 + 0.226 * 0.1 * 0.1, 0.00326));
        assert!(!approx_eq(0.00326, 0.003261));
        assert!(approx_eq_opt(None, None) && !approx_eq_opt(Some(1.0), None));
    }
}
