//! Parsing of the MCAP record bodies the reader needs, with every length checked against the
//! bytes that are there (nothing is allocated for a length the record cannot hold).
//!
//! The framing of records, chunk decompression and the chunk, data and summary CRCs are left
//! to `mcap::sans_io::LinearReader`; only the bodies are parsed here, so that a damaged body
//! is an error and never a panic or a huge allocation.

use std::collections::BTreeMap;

/// Opcodes (MCAP spec).
pub(crate) mod op {
    pub const HEADER: u8 = 0x01;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const ATTACHMENT: u8 = 0x09;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
}

/// The size of a message record's fixed header: channel id, sequence, log and publish time.
pub(crate) const MESSAGE_HEADER_LEN: usize = 2 + 4 + 8 + 8;

/// What is wrong with a record body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct BodyError {
    /// The record type.
    pub record: &'static str,
    /// The field that did not fit or parse.
    pub field: &'static str,
    /// What is wrong.
    pub problem: &'static str,
}

impl std::fmt::Display for BodyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} record: field `{}` {}", self.record, self.field, self.problem)
    }
}

/// A cursor over one record body.
struct Body<'a> {
    buf: &'a [u8],
    record: &'static str,
}

impl<'a> Body<'a> {
    fn new(buf: &'a [u8], record: &'static str) -> Self {
        Self { buf, record }
    }

    fn err(&self, field: &'static str, problem: &'static str) -> BodyError {
        BodyError { record: self.record, field, problem }
    }

    fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], BodyError> {
        if n > self.buf.len() {
            return Err(self.err(field, "runs past the end of the record"));
        }
        let (head, rest) = self.buf.split_at(n);
        self.buf = rest;
        Ok(head)
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], BodyError> {
        let bytes = self.take(N, field)?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        Ok(out)
    }

    fn u16(&mut self, field: &'static str) -> Result<u16, BodyError> {
        Ok(u16::from_le_bytes(self.array(field)?))
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, BodyError> {
        Ok(u32::from_le_bytes(self.array(field)?))
    }

    fn u64(&mut self, field: &'static str) -> Result<u64, BodyError> {
        Ok(u64::from_le_bytes(self.array(field)?))
    }

    fn len_u32(&mut self, field: &'static str) -> Result<usize, BodyError> {
        usize::try_from(self.u32(field)?).map_err(|_| self.err(field, "length does not fit in memory"))
    }

    fn len_u64(&mut self, field: &'static str) -> Result<usize, BodyError> {
        usize::try_from(self.u64(field)?).map_err(|_| self.err(field, "length does not fit in memory"))
    }

    fn string(&mut self, field: &'static str) -> Result<String, BodyError> {
        let len = self.len_u32(field)?;
        let bytes = self.take(len, field)?;
        String::from_utf8(bytes.to_vec()).map_err(|_| self.err(field, "is not UTF-8"))
    }

    fn bytes_u32(&mut self, field: &'static str) -> Result<&'a [u8], BodyError> {
        let len = self.len_u32(field)?;
        self.take(len, field)
    }

    fn bytes_u64(&mut self, field: &'static str) -> Result<&'a [u8], BodyError> {
        let len = self.len_u64(field)?;
        self.take(len, field)
    }

    fn string_map(&mut self, field: &'static str) -> Result<BTreeMap<String, String>, BodyError> {
        let bytes = self.bytes_u32(field)?;
        let mut inner = Body::new(bytes, self.record);
        let mut map = BTreeMap::new();
        while !inner.buf.is_empty() {
            let key = inner.string(field)?;
            let value = inner.string(field)?;
            map.insert(key, value);
        }
        Ok(map)
    }

    fn rest(&mut self) -> &'a [u8] {
        std::mem::take(&mut self.buf)
    }
}

/// Header record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct HeaderBody {
    pub profile: String,
    pub library: String,
}

pub(crate) fn header(buf: &[u8]) -> Result<HeaderBody, BodyError> {
    let mut b = Body::new(buf, "header");
    Ok(HeaderBody { profile: b.string("profile")?, library: b.string("library")? })
}

/// Schema record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct SchemaBody {
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

pub(crate) fn schema(buf: &[u8]) -> Result<SchemaBody, BodyError> {
    let mut b = Body::new(buf, "schema");
    Ok(SchemaBody {
        id: b.u16("id")?,
        name: b.string("name")?,
        encoding: b.string("encoding")?,
        data: b.bytes_u32("data")?.to_vec(),
    })
}

/// Channel record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ChannelBody {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

pub(crate) fn channel(buf: &[u8]) -> Result<ChannelBody, BodyError> {
    let mut b = Body::new(buf, "channel");
    Ok(ChannelBody {
        id: b.u16("id")?,
        schema_id: b.u16("schema_id")?,
        topic: b.string("topic")?,
        message_encoding: b.string("message_encoding")?,
        metadata: b.string_map("metadata")?,
    })
}

/// Message record header; the data follows at [`MESSAGE_HEADER_LEN`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct MessageBody {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
}

pub(crate) fn message(buf: &[u8]) -> Result<MessageBody, BodyError> {
    let mut b = Body::new(buf, "message");
    Ok(MessageBody {
        channel_id: b.u16("channel_id")?,
        sequence: b.u32("sequence")?,
        log_time: b.u64("log_time")?,
        publish_time: b.u64("publish_time")?,
    })
}

/// The part of a chunk header the reader needs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ChunkHead {
    pub uncompressed_size: u64,
    pub compression: String,
}

pub(crate) fn chunk_head(buf: &[u8]) -> Result<ChunkHead, BodyError> {
    let mut b = Body::new(buf, "chunk");
    let _start = b.u64("message_start_time")?;
    let _end = b.u64("message_end_time")?;
    let uncompressed_size = b.u64("uncompressed_size")?;
    let _crc = b.u32("uncompressed_crc")?;
    let compression = b.string("compression")?;
    let _records = b.bytes_u64("records")?;
    Ok(ChunkHead { uncompressed_size, compression })
}

/// Attachment record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct AttachmentBody {
    pub log_time: u64,
    pub create_time: u64,
    pub name: String,
    pub media_type: String,
    pub data: Vec<u8>,
}

pub(crate) fn attachment(buf: &[u8]) -> Result<AttachmentBody, BodyError> {
    let mut b = Body::new(buf, "attachment");
    let log_time = b.u64("log_time")?;
    let create_time = b.u64("create_time")?;
    let name = b.string("name")?;
    let media_type = b.string("media_type")?;
    let data = b.bytes_u64("data")?;
    let covered = buf.len() - b.buf.len();
    let saved = b.u32("crc")?;
    if saved != 0 {
        let calculated = crc32fast::hash(&buf[..covered]);
        if calculated != saved {
            return Err(b.err("crc", "does not match the attachment"));
        }
    }
    Ok(AttachmentBody { log_time, create_time, name, media_type, data: data.to_vec() })
}

/// Metadata record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct MetadataBody {
    pub name: String,
    pub metadata: BTreeMap<String, String>,
}

pub(crate) fn metadata(buf: &[u8]) -> Result<MetadataBody, BodyError> {
    let mut b = Body::new(buf, "metadata");
    Ok(MetadataBody { name: b.string("name")?, metadata: b.string_map("metadata")? })
}

/// The message count of a statistics record.
pub(crate) fn statistics_message_count(buf: &[u8]) -> Result<u64, BodyError> {
    Body::new(buf, "statistics").u64("message_count")
}

/// The message data of a message record (what follows its header).
pub(crate) fn message_data(buf: &[u8]) -> &[u8] {
    let mut b = Body::new(buf, "message");
    match b.take(MESSAGE_HEADER_LEN, "header") {
        Ok(_) => b.rest(),
        Err(_) => &[],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &str) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s.as_bytes());
        v
    }

    #[test]
    fn short_and_overlong_fields_are_errors() {
        assert!(header(&[]).is_err());
        let mut h = string("p");
        h.extend_from_slice(&u32::MAX.to_le_bytes());
        let e = header(&h).unwrap_err();
        assert_eq!(e.field, "library");
        assert!(channel(&[1, 0, 0]).is_err());
        assert!(message(&[0; MESSAGE_HEADER_LEN - 1]).is_err());
        assert!(message(&[0; MESSAGE_HEADER_LEN]).is_ok());
        assert!(statistics_message_count(&[1, 2, 3]).is_err());
    }

    #[test]
    fn attachment_crc_is_checked() {
        let mut a = Vec::new();
        a.extend_from_slice(&5u64.to_le_bytes());
        a.extend_from_slice(&6u64.to_le_bytes());
        a.extend(string("loch.urdf"));
        a.extend(string("application/xml"));
        a.extend_from_slice(&3u64.to_le_bytes());
        a.extend_from_slice(b"abc");
        let crc = crc32fast::hash(&a);
        let mut good = a.clone();
        good.extend_from_slice(&crc.to_le_bytes());
        let parsed = attachment(&good).unwrap();
        assert_eq!((parsed.name.as_str(), parsed.data.as_slice()), ("loch.urdf", &b"abc"[..]));
        let mut bad = good.clone();
        bad[a.len() - 1] ^= 1;
        assert_eq!(attachment(&bad).unwrap_err().field, "crc");
        // No CRC bytes at all (where the mcap crate's own parser would slice out of bounds).
        assert!(attachment(&a).is_err());
    }

    #[test]
    fn maps_must_be_whole() {
        let mut m = string("name");
        let mut pairs = string("k");
        pairs.extend(string("v"));
        pairs.push(0);
        m.extend_from_slice(&(pairs.len() as u32).to_le_bytes());
        m.extend(pairs);
        assert!(metadata(&m).is_err());
    }
}
