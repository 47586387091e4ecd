//! Bounds-checked parsing of the MCAP records the reader needs (little-endian fields, strings
//! and maps prefixed by their length). Every length is checked against the bytes of its record
//! before anything is allocated, so a corrupted length is an error, never a panic or a huge
//! allocation.

use std::collections::BTreeMap;
use std::fmt;

/// An MCAP record's kind, by its opcode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RecordKind(pub u8);

impl RecordKind {
    /// Header.
    pub const HEADER: Self = Self(0x01);
    /// Footer.
    pub const FOOTER: Self = Self(0x02);
    /// Schema.
    pub const SCHEMA: Self = Self(0x03);
    /// Channel.
    pub const CHANNEL: Self = Self(0x04);
    /// Message.
    pub const MESSAGE: Self = Self(0x05);
    /// Chunk.
    pub const CHUNK: Self = Self(0x06);
    /// Metadata.
    pub const METADATA: Self = Self(0x0C);
    /// Data end.
    pub const DATA_END: Self = Self(0x0F);

    /// The opcode.
    pub fn opcode(self) -> u8 {
        self.0
    }

    /// The record's name in the MCAP specification (`chunk`, `message index`, …).
    pub fn name(self) -> &'static str {
        match self.0 {
            0x01 => "header",
            0x02 => "footer",
            0x03 => "schema",
            0x04 => "channel",
            0x05 => "message",
            0x06 => "chunk",
            0x07 => "message index",
            0x08 => "chunk index",
            0x09 => "attachment",
            0x0A => "attachment index",
            0x0B => "statistics",
            0x0C => "metadata",
            0x0D => "metadata index",
            0x0E => "summary offset",
            0x0F => "data end",
            _ => "unknown",
        }
    }
}

impl fmt::Display for RecordKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} record (opcode 0x{:02x})", self.name(), self.0)
    }
}

/// What is wrong with a record.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Corruption {
    /// A field runs past the end of its record.
    #[error("field {field} needs {need} bytes, the record has {available} left")]
    Field {
        /// The field (`topic`, `data`, `metadata`, …).
        field: &'static str,
        /// Bytes the field declares or needs.
        need: u64,
        /// Bytes left in the record.
        available: u64,
    },
    /// A string field is not UTF-8.
    #[error("field {field} is not UTF-8")]
    Utf8 {
        /// The field.
        field: &'static str,
    },
    /// A map has the same key twice.
    #[error("field {field} has the key {key:?} twice")]
    DuplicateKey {
        /// The field.
        field: &'static str,
        /// The key.
        key: String,
    },
    /// Opcode 0x00, which MCAP reserves, followed by bytes that are not all zero.
    #[error("opcode 0x00 is not a record")]
    InvalidOpcode,
    /// The footer is followed by bytes that are not the MCAP magic.
    #[error("the footer is not followed by the MCAP magic")]
    BadEndMagic,
    /// A message on a channel that no channel record defined before it.
    #[error("message on channel id {channel_id}, which no channel record defines")]
    UnknownChannel {
        /// The channel id.
        channel_id: u16,
    },
    /// A channel whose schema id no schema record defined before it.
    #[error("channel refers to schema id {schema_id}, which no schema record defines")]
    UnknownSchema {
        /// The schema id.
        schema_id: u16,
    },
    /// The chunk could not be decompressed or its CRC does not match (mcap's error says which:
    /// e.g. `BadChunkCrc { saved, calculated }`).
    #[error("bad chunk")]
    Chunk(#[source] mcap::McapError),
}

/// A cursor over a record's bytes.
pub(crate) struct Fields<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Fields<'a> {
    pub(crate) fn new(data: &'a [u8]) -> Self {
        Self { data, pos: 0 }
    }

    fn left(&self) -> usize {
        self.data.len() - self.pos
    }

    fn take(&mut self, field: &'static str, n: u64) -> Result<&'a [u8], Corruption> {
        let available = self.left();
        match usize::try_from(n) {
            Ok(n) if n <= available => {
                let s = &self.data[self.pos..self.pos + n];
                self.pos += n;
                Ok(s)
            }
            _ => Err(Corruption::Field {
                field,
                need: n,
                available: available as u64,
            }),
        }
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], Corruption> {
        let s = self.take(field, N as u64)?;
        let mut a = [0; N];
        a.copy_from_slice(s);
        Ok(a)
    }

    pub(crate) fn u16(&mut self, field: &'static str) -> Result<u16, Corruption> {
        self.array(field).map(u16::from_le_bytes)
    }

    pub(crate) fn u32(&mut self, field: &'static str) -> Result<u32, Corruption> {
        self.array(field).map(u32::from_le_bytes)
    }

    pub(crate) fn u64(&mut self, field: &'static str) -> Result<u64, Corruption> {
        self.array(field).map(u64::from_le_bytes)
    }

    /// A `uint32` length and that many bytes.
    pub(crate) fn bytes(&mut self, field: &'static str) -> Result<&'a [u8], Corruption> {
        let n = self.u32(field)?;
        self.take(field, u64::from(n))
    }

    pub(crate) fn str(&mut self, field: &'static str) -> Result<&'a str, Corruption> {
        std::str::from_utf8(self.bytes(field)?).map_err(|_| Corruption::Utf8 { field })
    }

    /// A `Map<string, string>`: a `uint32` byte length, then key/value strings.
    pub(crate) fn map(
        &mut self,
        field: &'static str,
    ) -> Result<BTreeMap<String, String>, Corruption> {
        let bytes = self.bytes(field)?;
        let mut inner = Fields::new(bytes);
        let mut map = BTreeMap::new();
        while inner.left() > 0 {
            let k = inner.str(field)?;
            let v = inner.str(field)?;
            if map.insert(k.to_owned(), v.to_owned()).is_some() {
                return Err(Corruption::DuplicateKey {
                    field,
                    key: k.to_owned(),
                });
            }
        }
        Ok(map)
    }

    pub(crate) fn rest(&mut self) -> &'a [u8] {
        let s = &self.data[self.pos..];
        self.pos = self.data.len();
        s
    }
}

/// A schema record.
pub(crate) struct SchemaRecord<'a> {
    pub(crate) id: u16,
    pub(crate) name: &'a str,
    pub(crate) encoding: &'a str,
    pub(crate) data: &'a [u8],
}

pub(crate) fn schema(body: &[u8]) -> Result<SchemaRecord<'_>, Corruption> {
    let mut f = Fields::new(body);
    Ok(SchemaRecord {
        id: f.u16("id")?,
        name: f.str("name")?,
        encoding: f.str("encoding")?,
        data: f.bytes("data")?,
    })
}

/// A channel record.
pub(crate) struct ChannelRecord<'a> {
    pub(crate) id: u16,
    pub(crate) schema_id: u16,
    pub(crate) topic: &'a str,
    pub(crate) message_encoding: &'a str,
    pub(crate) metadata: BTreeMap<String, String>,
}

pub(crate) fn channel(body: &[u8]) -> Result<ChannelRecord<'_>, Corruption> {
    let mut f = Fields::new(body);
    Ok(ChannelRecord {
        id: f.u16("id")?,
        schema_id: f.u16("schema_id")?,
        topic: f.str("topic")?,
        message_encoding: f.str("message_encoding")?,
        metadata: f.map("metadata")?,
    })
}

/// A message record.
pub(crate) struct MessageRecord<'a> {
    pub(crate) channel_id: u16,
    pub(crate) sequence: u32,
    pub(crate) log_time: u64,
    pub(crate) publish_time: u64,
    pub(crate) data: &'a [u8],
}

pub(crate) fn message(body: &[u8]) -> Result<MessageRecord<'_>, Corruption> {
    let mut f = Fields::new(body);
    Ok(MessageRecord {
        channel_id: f.u16("channel_id")?,
        sequence: f.u32("sequence")?,
        log_time: f.u64("log_time")?,
        publish_time: f.u64("publish_time")?,
        data: f.rest(),
    })
}

/// A metadata record.
pub(crate) fn metadata(body: &[u8]) -> Result<(String, BTreeMap<String, String>), Corruption> {
    let mut f = Fields::new(body);
    let name = f.str("name")?.to_owned();
    Ok((name, f.map("metadata")?))
}

/// A header record: the writing library.
pub(crate) fn header(body: &[u8]) -> Result<String, Corruption> {
    let mut f = Fields::new(body);
    let _profile = f.str("profile")?;
    Ok(f.str("library")?.to_owned())
}

/// Checks that a chunk record's header fields fit its body (the records are checked while
/// decompressing).
pub(crate) fn chunk_header(body: &[u8]) -> Result<(), Corruption> {
    let mut f = Fields::new(body);
    f.u64("message_start_time")?;
    f.u64("message_end_time")?;
    f.u64("uncompressed_size")?;
    f.u32("uncompressed_crc")?;
    f.str("compression")?;
    let n = f.u64("records")?;
    f.take("records", n)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn lengths_past_the_record_are_errors() {
        // A channel whose topic claims 4 GB.
        let mut body = vec![1, 0, 1, 0];
        body.extend(u32::MAX.to_le_bytes());
        body.extend(b"/x");
        let Err(Corruption::Field {
            field,
            need,
            available,
        }) = channel(&body)
        else {
            panic!("expected a field error");
        };
        assert_eq!((field, need, available), ("topic", u64::from(u32::MAX), 2));
        assert!(matches!(
            message(&[1, 0, 0]),
            Err(Corruption::Field {
                field: "sequence",
                ..
            })
        ));
        let mut bad = vec![];
        bad.extend(1u32.to_le_bytes());
        bad.push(0xff);
        assert!(matches!(header(&bad), Err(Corruption::Utf8 { .. })));
    }
}
