//! The resolved configuration of a run, as the MCAP metadata record `config`.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::WriteError;

/// The resolved configuration of a run (file + flags + defaults), written as the MCAP
/// metadata record [`ConfigRecord::NAME`] (`config`) by
/// [`Recorder::config`](crate::Recorder::config) and read back by
/// [`LogSummary::config`](crate::LogSummary::config).
///
/// A metadata record is a string → string map. It is never silently empty: a value that cannot
/// be serialized is an error here ([`with_json`](Self::with_json)), and the recorder refuses a
/// record without entries or with an empty value ([`WriteError::EmptyMetadata`]).
///
/// Keys written by the CLI: `vsa damp`: `toml`, `json`, `experiment`, `vsa_version`;
/// `vsa read`: `port`, `ids`, `rate_hz`, `vsa_version` (see `docs/log-topics.md`).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ConfigRecord {
    entries: BTreeMap<String, String>,
}

impl ConfigRecord {
    /// The MCAP metadata record name.
    pub const NAME: &'static str = "config";

    /// An empty record; add entries with [`with`](Self::with) and [`with_json`](Self::with_json).
    pub fn new() -> Self {
        Self::default()
    }

    /// A record holding `entries` (as read from a file).
    pub fn from_entries(entries: BTreeMap<String, String>) -> Self {
        Self { entries }
    }

    /// With `key` set to the text `value` (e.g. the configuration as TOML).
    pub fn with(mut self, key: impl Into<String>, value: impl Into<String>) -> Self {
        self.entries.insert(key.into(), value.into());
        self
    }

    /// With `key` set to `value` serialized as compact JSON; a serialization failure is
    /// [`WriteError::Encode`] naming the key, never an empty entry.
    pub fn with_json<T: Serialize + ?Sized>(
        self,
        key: impl Into<String>,
        value: &T,
    ) -> Result<Self, WriteError> {
        let key = key.into();
        let text = serde_json::to_string(value).map_err(|source| WriteError::Encode {
            what: format!("metadata {} key {key}", Self::NAME),
            source,
        })?;
        Ok(self.with(key, text))
    }

    /// Every entry.
    pub fn entries(&self) -> &BTreeMap<String, String> {
        &self.entries
    }

    /// The text of `key`.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.entries.get(key).map(String::as_str)
    }

    /// The entry `key` parsed as JSON; `None` without such an entry.
    pub fn json(&self, key: &str) -> Option<Result<serde_json::Value, serde_json::Error>> {
        self.get(key).map(serde_json::from_str)
    }
}
