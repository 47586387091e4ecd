//! The [`Message`] trait: what ties a Rust type to its schema, and the [`Timestamp`] every
//! message carries.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// The MCAP schema encoding of every schema this crate writes.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// The MCAP message encoding of every channel this crate writes.
pub const MESSAGE_ENCODING: &str = "json";
/// The channel metadata key holding a channel's [`Message::SCHEMA_VERSION`].
pub const SCHEMA_VERSION_KEY: &str = "schema_version";

/// A message type of the log: a Rust type, its schema name and its JSON Schema, in one place.
///
/// A [`Channel<T>`](crate::Channel) only takes `T`, and the writer registers `T::JSON_SCHEMA`
/// under `T::SCHEMA_NAME`, so the schema in a file is always the one of the type that wrote its
/// messages (the model is foxglove-sdk's `Channel<T: Encode>`). The conformance tests
/// (`tests/conformance.rs`) validate serialized messages of every type against
/// `JSON_SCHEMA` with a JSON Schema validator, so the two cannot drift apart unnoticed.
///
/// Rules every implementation follows (the writer enforces the last one):
/// - fields are SI with the unit in the name (`deflection_rad`), flat, so a Foxglove plot path
///   reads `/topic.field`;
/// - an optional field is an `Option` with `#[serde(skip_serializing_if = "Option::is_none")]`:
///   left out when absent, never `null`;
/// - no field serializes as `null`: the writer refuses such a message
///   ([`WriteError::Null`](crate::WriteError::Null)), which also catches a NaN or infinity in a
///   plain `f64` field (serde_json writes those as `null`).
///
/// Implementing it for a new type: put its schema in `schemas/vsa/<Name>.json` with a `$id`
/// ending in `/v<SCHEMA_VERSION>`, `include_str!` it, and add the type to the conformance tests.
pub trait Message: Serialize + DeserializeOwned {
    /// The MCAP schema name, e.g. `foxglove.JointStates` or `vsa.Stiffness`.
    const SCHEMA_NAME: &'static str;
    /// The version of this type's schema, written into each channel's metadata under
    /// [`SCHEMA_VERSION_KEY`]. Bump it when a field is removed, renamed or changes meaning; a
    /// reader refuses a channel whose version is newer than the one it was built with
    /// ([`ReadError::NewerSchema`](crate::ReadError::NewerSchema)).
    const SCHEMA_VERSION: u32;
    /// The JSON Schema, exactly as written into the file (for the `foxglove.*` types, the
    /// official file, unmodified).
    const JSON_SCHEMA: &'static str;
}

/// A time stamp as Foxglove schemas write it: seconds and nanoseconds since an epoch (for logs
/// of this project, the run's start; the wall clock is never read).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
pub struct Timestamp {
    /// Whole seconds.
    pub sec: u32,
    /// Nanoseconds within the second, `0..1_000_000_000`.
    pub nsec: u32,
}

impl Timestamp {
    /// Splits `t_ns` nanoseconds into seconds and nanoseconds. Times past `u32::MAX` seconds
    /// (year 2106 for a Unix epoch) saturate to `u32::MAX` s, 999 999 999 ns.
    pub fn from_ns(t_ns: u64) -> Self {
        match u32::try_from(t_ns / 1_000_000_000) {
            // The remainder is below 1e9 < u32::MAX, so the cast is exact.
            Ok(sec) => Self {
                sec,
                nsec: (t_ns % 1_000_000_000) as u32,
            },
            Err(_) => Self {
                sec: u32::MAX,
                nsec: 999_999_999,
            },
        }
    }

    /// The time in nanoseconds.
    pub fn to_ns(self) -> u64 {
        u64::from(self.sec) * 1_000_000_000 + u64::from(self.nsec)
    }
}

/// `skip_serializing_if` for optional numbers: leaves out `None` and non-finite values (JSON
/// has no NaN; Foxglove's "NaN when not available" becomes "absent").
pub(crate) fn absent(v: &Option<f64>) -> bool {
    !v.is_some_and(f64::is_finite)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_split_and_saturate() {
        assert_eq!(Timestamp::from_ns(0), Timestamp { sec: 0, nsec: 0 });
        let t = Timestamp::from_ns(12_345_678_901);
        assert_eq!(
            t,
            Timestamp {
                sec: 12,
                nsec: 345_678_901
            }
        );
        assert_eq!(t.to_ns(), 12_345_678_901);
        assert_eq!(
            Timestamp::from_ns(u64::MAX),
            Timestamp {
                sec: u32::MAX,
                nsec: 999_999_999
            }
        );
    }
}
