//! [`TraceReader`]: opens a trace, complete or cut short, lists what is in it and replays its
//! messages in log-time order.
//!
//! The file is read linearly, record by record, with or without a summary section: a file
//! that was killed part-way reads up to its last whole chunk and reports
//! [`TraceEnd::Truncated`]; damage (a bad CRC, a record that does not parse) stops reading
//! there and reports [`TraceEnd::Corrupt`] with the byte offset. Nothing in a file, however
//! broken, makes the reader panic, and no allocation is larger than the file (or, inside a
//! chunk, than the chunk's stated size, at most [`MAX_CHUNK_BYTES`]).

use crate::error::TraceError;
use crate::parse::{self, BodyError, MessageBody, op};
use crate::record::Record;
use crate::topic::{MESSAGE_ENCODING, Topic};
use mcap::McapError;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::fs::File;
use std::io::{self, BufReader, Cursor, Read};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The largest uncompressed chunk the reader takes (B).
pub const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// Bytes of the file asked for at a time.
const READ_STEP: usize = 64 << 10;

/// The opcode and length in front of every record.
const RECORD_PREFIX: u64 = 9;

/// How a trace file ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TraceEnd {
    /// Footer and end magic: the recording stopped normally.
    Complete,
    /// The file stops part-way through a record (a recording that was killed, or a copy that
    /// was cut short); everything before that record was read.
    Truncated {
        /// Where the incomplete record starts.
        at_byte: u64,
        /// Messages read before it.
        after_messages: u64,
    },
    /// The file is damaged; everything before the damaged record was read.
    Corrupt {
        /// Where the damaged record starts (for a record inside a chunk: the chunk).
        at_byte: u64,
        /// Messages read before it.
        after_messages: u64,
        /// What is wrong.
        detail: String,
    },
}

impl TraceEnd {
    /// Whether the file is whole.
    #[must_use]
    pub fn is_complete(&self) -> bool {
        matches!(self, TraceEnd::Complete)
    }
}

impl fmt::Display for TraceEnd {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TraceEnd::Complete => f.write_str("complete"),
            TraceEnd::Truncated { at_byte, after_messages } => {
                write!(f, "truncated in the record at byte {at_byte}, after {after_messages} messages")
            }
            TraceEnd::Corrupt { at_byte, after_messages, detail } => {
                write!(
                    f,
                    "corrupt in the record at byte {at_byte}, after {after_messages} messages: {detail}"
                )
            }
        }
    }
}

/// The MCAP header of a trace.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct TraceHeader {
    /// The MCAP profile ("" for LOCH traces).
    pub profile: String,
    /// The library that wrote the file.
    pub library: String,
}

/// A channel of the trace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// The MCAP channel id.
    pub id: u16,
    /// The channel name (`loch/sensor`, ...).
    pub name: String,
    /// The LOCH topic, `None` for a channel that is not one.
    pub topic: Option<Topic>,
    /// The message encoding (`json`).
    pub message_encoding: String,
    /// The schema name (`loch.SensorFrame`, ...), "" without a schema.
    pub schema_name: String,
    /// The schema encoding (`jsonschema`), "" without a schema.
    pub schema_encoding: String,
    /// The channel metadata.
    pub metadata: BTreeMap<String, String>,
    /// Messages read on it.
    pub message_count: u64,
}

/// A file stored in the trace (the URDF, the config).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TraceAttachment {
    /// The name, e.g. `loch.urdf`.
    pub name: String,
    /// The media type, e.g. `application/xml`.
    pub media_type: String,
    /// Log time it was attached at (ns).
    pub log_time_ns: u64,
    /// Creation time (ns).
    pub create_time_ns: u64,
    /// The bytes.
    pub data: Vec<u8>,
}

/// A metadata record of the trace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TraceMetadata {
    /// The record name, e.g. `loch.trace`.
    pub name: String,
    /// Its pairs.
    pub entries: BTreeMap<String, String>,
}

/// One message as read back.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceMessage {
    /// The topic.
    pub topic: Topic,
    /// The MCAP channel id.
    pub channel_id: u16,
    /// The MCAP message sequence (the low 32 bits of the record's `seq`).
    pub sequence: u32,
    /// When the recorder got it (ns).
    pub log_time_ns: u64,
    /// When its publisher sent it (ns).
    pub publish_time_ns: u64,
    /// The decoded record.
    pub record: Record,
}

/// Where the bytes come from.
#[derive(Clone)]
enum Source {
    File(PathBuf),
    Memory(Arc<[u8]>),
}

impl Source {
    fn open(&self, name: &Path) -> Result<(Box<dyn Read + Send>, u64), TraceError> {
        match self {
            Source::File(path) => {
                let open_err = |source| TraceError::Open { path: name.to_path_buf(), source };
                let file = File::open(path).map_err(open_err)?;
                let len = file.metadata().map_err(open_err)?.len();
                Ok((Box::new(BufReader::with_capacity(READ_STEP, file)), len))
            }
            Source::Memory(bytes) => Ok((Box::new(Cursor::new(Arc::clone(bytes))), bytes.len() as u64)),
        }
    }
}

/// A trace opened for reading.
///
/// [`open`](Self::open) reads the whole file once, without decoding messages, to list the
/// channels, attachments and metadata and to find how the file ends; [`messages`] reads it
/// again and decodes. Files written by [`TraceWriter`](crate::TraceWriter) are in log-time
/// order, so file order is log-time order; [`in_log_time_order`] says whether that holds for
/// this file, and [`messages_sorted`] sorts a file that is not.
///
/// [`messages`]: Self::messages
/// [`in_log_time_order`]: Self::in_log_time_order
/// [`messages_sorted`]: Self::messages_sorted
pub struct TraceReader {
    name: PathBuf,
    source: Source,
    file_len: u64,
    header: TraceHeader,
    channels: Vec<ChannelInfo>,
    attachments: Vec<TraceAttachment>,
    metadata: Vec<TraceMetadata>,
    message_count: u64,
    log_time_range: Option<(u64, u64)>,
    in_order: bool,
    end: TraceEnd,
}

impl fmt::Debug for TraceReader {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("TraceReader")
            .field("name", &self.name)
            .field("file_len", &self.file_len)
            .field("channels", &self.channels.len())
            .field("attachments", &self.attachments.len())
            .field("message_count", &self.message_count)
            .field("end", &self.end)
            .finish_non_exhaustive()
    }
}

impl TraceReader {
    /// Opens a trace file and reads it through once.
    ///
    /// # Errors
    /// [`TraceError::Open`] when it cannot be opened, [`TraceError::NotMcap`] when it does not
    /// start with the MCAP magic, [`TraceError::Read`] on a read error part-way. Damage
    /// inside the file is not an error here: see [`end`](Self::end).
    pub fn open(path: impl AsRef<Path>) -> Result<Self, TraceError> {
        let path = path.as_ref().to_path_buf();
        Self::from_source(path.clone(), Source::File(path))
    }

    /// As [`open`](Self::open), for a trace held in memory; `name` stands for the file in
    /// errors.
    ///
    /// # Errors
    /// As [`open`](Self::open).
    pub fn from_bytes(name: impl Into<PathBuf>, bytes: impl Into<Arc<[u8]>>) -> Result<Self, TraceError> {
        Self::from_source(name.into(), Source::Memory(bytes.into()))
    }

    fn from_source(name: PathBuf, source: Source) -> Result<Self, TraceError> {
        let (mut input, file_len) = source.open(&name)?;
        let mut magic = [0u8; 8];
        let got = read_full(&mut input, &mut magic)
            .map_err(|source| TraceError::Open { path: name.clone(), source })?;
        if got < magic.len() {
            return Err(TraceError::NotMcap {
                path: name,
                detail: format!("{file_len} bytes, shorter than the 8-byte MCAP magic"),
            });
        }
        if magic != mcap::MAGIC {
            return Err(TraceError::NotMcap {
                path: name,
                detail: format!("starts with {magic:02x?}, not the MCAP magic"),
            });
        }
        let (input, _) = source.open(&name)?;
        let mut walker = Walker::new(input, file_len);
        let mut header = TraceHeader::default();
        let mut attachments = Vec::new();
        let mut metadata = Vec::new();
        let end = loop {
            match walker.next_item() {
                Ok(Some(Item::Header(h))) => header = TraceHeader { profile: h.profile, library: h.library },
                Ok(Some(Item::Attachment(a))) => attachments.push(TraceAttachment {
                    name: a.name,
                    media_type: a.media_type,
                    log_time_ns: a.log_time,
                    create_time_ns: a.create_time,
                    data: a.data,
                }),
                Ok(Some(Item::Metadata(m))) => {
                    metadata.push(TraceMetadata { name: m.name, entries: m.metadata })
                }
                Ok(Some(Item::Message { .. })) => {}
                Ok(None) => break TraceEnd::Complete,
                Err(stop) => match walker.end_of(stop) {
                    Ok(end) => break end,
                    Err((at_byte, source)) => return Err(TraceError::Read { path: name, at_byte, source }),
                },
            }
        };
        Ok(Self {
            name,
            source,
            file_len,
            header,
            channels: walker.channels,
            attachments,
            metadata,
            message_count: walker.messages,
            log_time_range: walker.log_time_range,
            in_order: walker.in_order,
            end,
        })
    }

    /// The file (or the name given to [`from_bytes`](Self::from_bytes)).
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.name
    }

    /// The file's size (B).
    #[must_use]
    pub fn file_len(&self) -> u64 {
        self.file_len
    }

    /// The MCAP header.
    #[must_use]
    pub fn header(&self) -> &TraceHeader {
        &self.header
    }

    /// The channels, in the order they were defined, with their message counts.
    #[must_use]
    pub fn channels(&self) -> &[ChannelInfo] {
        &self.channels
    }

    /// The channel of a topic.
    #[must_use]
    pub fn channel(&self, topic: Topic) -> Option<&ChannelInfo> {
        self.channels.iter().find(|c| c.topic == Some(topic))
    }

    /// The attachments, in file order.
    #[must_use]
    pub fn attachments(&self) -> &[TraceAttachment] {
        &self.attachments
    }

    /// The first attachment with this name.
    #[must_use]
    pub fn attachment(&self, name: &str) -> Option<&TraceAttachment> {
        self.attachments.iter().find(|a| a.name == name)
    }

    /// The metadata records, in file order.
    #[must_use]
    pub fn metadata(&self) -> &[TraceMetadata] {
        &self.metadata
    }

    /// Messages in the readable part of the file, on every channel.
    #[must_use]
    pub fn message_count(&self) -> u64 {
        self.message_count
    }

    /// Log times of the first and last message (ns), `None` without messages.
    #[must_use]
    pub fn log_time_range(&self) -> Option<(u64, u64)> {
        self.log_time_range
    }

    /// Whether the messages are in non-decreasing log time in the file (always so for files
    /// written by [`TraceWriter`](crate::TraceWriter)).
    #[must_use]
    pub fn in_log_time_order(&self) -> bool {
        self.in_order
    }

    /// How the file ended.
    #[must_use]
    pub fn end(&self) -> &TraceEnd {
        &self.end
    }

    /// `Ok` for a complete file; else the [`TraceError::Truncated`] or
    /// [`TraceError::Corrupt`] that names the file and the offset.
    ///
    /// # Errors
    /// As above.
    pub fn require_complete(&self) -> Result<(), TraceError> {
        match &self.end {
            TraceEnd::Complete => Ok(()),
            TraceEnd::Truncated { at_byte, after_messages } => Err(TraceError::Truncated {
                path: self.name.clone(),
                at_byte: *at_byte,
                after_messages: *after_messages,
            }),
            TraceEnd::Corrupt { at_byte, after_messages, detail } => Err(TraceError::Corrupt {
                path: self.name.clone(),
                at_byte: *at_byte,
                after_messages: *after_messages,
                detail: detail.clone(),
            }),
        }
    }

    /// Reads the file again and yields its messages on LOCH channels, decoded, in file order
    /// (log-time order, see [`in_log_time_order`](Self::in_log_time_order)), up to where the
    /// file ends or is damaged. Messages on other channels are skipped.
    ///
    /// # Errors
    /// [`TraceError::Open`] when the file cannot be opened again.
    pub fn messages(&self) -> Result<Messages, TraceError> {
        let (input, file_len) = self.source.open(&self.name)?;
        Ok(Messages { name: self.name.clone(), walker: Walker::new(input, file_len), end: None, skipped: 0 })
    }

    /// Every message, decoded, sorted by log time (stable, so file order among equal times).
    /// Holds the whole trace in memory.
    ///
    /// # Errors
    /// The first error [`messages`](Self::messages) yields.
    pub fn messages_sorted(&self) -> Result<Vec<TraceMessage>, TraceError> {
        let mut all = self.messages()?.collect::<Result<Vec<_>, _>>()?;
        all.sort_by_key(|m| m.log_time_ns);
        Ok(all)
    }
}

/// The messages of a trace, decoded; see [`TraceReader::messages`].
pub struct Messages {
    name: PathBuf,
    walker: Walker,
    end: Option<TraceEnd>,
    skipped: u64,
}

impl Messages {
    /// How the file ended, once the iterator has returned `None`.
    #[must_use]
    pub fn end(&self) -> Option<&TraceEnd> {
        self.end.as_ref()
    }

    /// Messages skipped so far because their channel is not a LOCH topic.
    #[must_use]
    pub fn skipped(&self) -> u64 {
        self.skipped
    }
}

impl fmt::Debug for Messages {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Messages").field("name", &self.name).field("end", &self.end).finish_non_exhaustive()
    }
}

impl Iterator for Messages {
    type Item = Result<TraceMessage, TraceError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.end.is_some() {
            return None;
        }
        loop {
            match self.walker.next_item() {
                Ok(Some(Item::Message { channel, header, at })) => {
                    let info = &self.walker.channels[channel];
                    let data = self.walker.message_data();
                    let Some(topic) = info.topic else {
                        self.skipped += 1;
                        continue;
                    };
                    let decoded = if info.message_encoding == MESSAGE_ENCODING {
                        Record::from_json(topic.kind(), data)
                    } else {
                        Err(serde::de::Error::custom(format!(
                            "message encoding is {:?}, not {MESSAGE_ENCODING:?}",
                            info.message_encoding
                        )))
                    };
                    return Some(match decoded {
                        Ok(record) => Ok(TraceMessage {
                            topic,
                            channel_id: header.channel_id,
                            sequence: header.sequence,
                            log_time_ns: header.log_time,
                            publish_time_ns: header.publish_time,
                            record,
                        }),
                        Err(source) => Err(TraceError::Decode {
                            path: self.name.clone(),
                            channel: info.name.clone(),
                            sequence: header.sequence,
                            log_time_ns: header.log_time,
                            at_byte: at,
                            source,
                        }),
                    });
                }
                Ok(Some(_)) => {}
                Ok(None) => {
                    self.end = Some(TraceEnd::Complete);
                    return None;
                }
                Err(stop) => {
                    return match self.walker.end_of(stop) {
                        Ok(end) => {
                            self.end = Some(end);
                            None
                        }
                        Err((at_byte, source)) => {
                            self.end = Some(TraceEnd::Corrupt {
                                at_byte,
                                after_messages: self.walker.messages,
                                detail: format!("read error: {source}"),
                            });
                            Some(Err(TraceError::Read { path: self.name.clone(), at_byte, source }))
                        }
                    };
                }
            }
        }
    }
}

/// Why the scan stopped without an item.
#[derive(Debug)]
enum Stop {
    /// Footer, end magic, nothing after.
    Complete,
    /// The file ends in the record at this offset.
    Truncated { at: u64 },
    /// The record at this offset is damaged.
    Corrupt { at: u64, detail: String },
    /// Reading the input failed.
    Io { at: u64, source: io::Error },
}

/// Where a record is.
#[derive(Debug, Clone, Copy)]
enum Loc {
    /// A top-level record at this offset.
    File(u64),
    /// The `index`-th record (from 0) inside the chunk at offset `at`.
    Chunk { at: u64, index: u32 },
}

impl Loc {
    fn at(self) -> u64 {
        match self {
            Loc::File(at) | Loc::Chunk { at, .. } => at,
        }
    }

    fn in_chunk(self) -> bool {
        matches!(self, Loc::Chunk { .. })
    }
}

impl fmt::Display for Loc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Loc::File(_) => Ok(()),
            Loc::Chunk { index, .. } => write!(f, "record {index} in the chunk: "),
        }
    }
}

/// Walks the records of a file, top-level and inside chunks, each body copied into `body`.
struct Scanner {
    input: Box<dyn Read + Send>,
    file_len: u64,
    outer: LinearReader,
    inner: Option<LinearReader>,
    /// The chunk record being read (opcode, length, body), fed to `inner`.
    chunk: Vec<u8>,
    chunk_fed: usize,
    chunk_at: u64,
    chunk_index: u32,
    /// Offset of the next top-level record.
    offset: u64,
    /// Bytes read from the input.
    read: u64,
    /// The body of the last record returned.
    body: Vec<u8>,
}

impl Scanner {
    fn new(input: Box<dyn Read + Send>, file_len: u64) -> Self {
        let limit = usize::try_from(file_len).unwrap_or(usize::MAX);
        let options = LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_check_finishes_after_end_magic(true)
            .with_record_length_limit(limit);
        Self {
            input,
            file_len,
            outer: LinearReader::new_with_options(options),
            inner: None,
            chunk: Vec::new(),
            chunk_fed: 0,
            chunk_at: 0,
            chunk_index: 0,
            offset: mcap::MAGIC.len() as u64,
            read: 0,
            body: Vec::new(),
        }
    }

    /// The next record: its opcode and place; the body is in `self.body`.
    fn next(&mut self) -> Result<(u8, Loc), Stop> {
        loop {
            if let Some(inner) = &mut self.inner {
                match inner.next_event() {
                    None => {
                        self.inner = None;
                        continue;
                    }
                    Some(Ok(LinearReadEvent::ReadRequest(n))) => {
                        let rest = self.chunk.get(self.chunk_fed..).unwrap_or(&[]);
                        let k = n.min(rest.len());
                        inner.insert(k).copy_from_slice(&rest[..k]);
                        inner.notify_read(k);
                        self.chunk_fed += k;
                        continue;
                    }
                    Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                        let loc = Loc::Chunk { at: self.chunk_at, index: self.chunk_index };
                        self.chunk_index = self.chunk_index.saturating_add(1);
                        if opcode == op::CHUNK {
                            return Err(Stop::Corrupt {
                                at: self.chunk_at,
                                detail: format!("{loc}a chunk inside a chunk"),
                            });
                        }
                        self.body.clear();
                        self.body.extend_from_slice(data);
                        return Ok((opcode, loc));
                    }
                    Some(Err(e)) => {
                        let loc = Loc::Chunk { at: self.chunk_at, index: self.chunk_index };
                        return Err(Stop::Corrupt { at: self.chunk_at, detail: format!("{loc}{e}") });
                    }
                }
            }
            match self.outer.next_event() {
                None => return Err(Stop::Complete),
                Some(Ok(LinearReadEvent::ReadRequest(n))) => {
                    let buf = self.outer.insert(n.clamp(1, READ_STEP));
                    let got = match read_some(&mut self.input, buf) {
                        Ok(got) => got,
                        Err(source) => return Err(Stop::Io { at: self.read, source }),
                    };
                    self.read += got as u64;
                    self.outer.notify_read(got);
                }
                Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                    let at = self.offset;
                    self.offset = at.saturating_add(RECORD_PREFIX).saturating_add(data.len() as u64);
                    if opcode != op::CHUNK {
                        self.body.clear();
                        self.body.extend_from_slice(data);
                        return Ok((opcode, Loc::File(at)));
                    }
                    let head = match parse::chunk_head(data) {
                        Ok(head) => head,
                        Err(e) => return Err(Stop::Corrupt { at, detail: e.to_string() }),
                    };
                    if head.uncompressed_size > MAX_CHUNK_BYTES {
                        return Err(Stop::Corrupt {
                            at,
                            detail: format!(
                                "chunk of {} B uncompressed, more than the {MAX_CHUNK_BYTES} B the reader takes",
                                head.uncompressed_size
                            ),
                        });
                    }
                    // Records in the chunk cannot be longer than the chunk (with room for an
                    // uncompressed chunk's own header and the decompressor's input buffer).
                    let limit = head.uncompressed_size.max(data.len() as u64).saturating_add(4096);
                    let options = LinearReaderOptions::default()
                        .with_skip_start_magic(true)
                        .with_skip_end_magic(true)
                        // Check the whole chunk's CRC before handing out any of its
                        // records: a damaged chunk yields nothing, not damaged messages.
                        .with_prevalidate_chunk_crcs(true)
                        .with_record_length_limit(usize::try_from(limit).unwrap_or(usize::MAX));
                    self.chunk.clear();
                    self.chunk.push(op::CHUNK);
                    self.chunk.extend_from_slice(&(data.len() as u64).to_le_bytes());
                    self.chunk.extend_from_slice(data);
                    self.chunk_fed = 0;
                    self.chunk_at = at;
                    self.chunk_index = 0;
                    self.inner = Some(LinearReader::new_with_options(options));
                }
                Some(Err(e)) => return Err(self.classify(e)),
            }
        }
    }

    /// Turns an error of the top-level reader into where and how the file ends.
    fn classify(&self, e: McapError) -> Stop {
        let at = self.offset;
        match e {
            McapError::UnexpectedEof => Stop::Truncated { at },
            McapError::RecordTooLarge { len, .. }
                if at.saturating_add(RECORD_PREFIX).saturating_add(len) > self.file_len =>
            {
                Stop::Truncated { at }
            }
            McapError::Io(source) => Stop::Io { at, source },
            McapError::BadMagic if at > mcap::MAGIC.len() as u64 => {
                Stop::Corrupt { at, detail: "bad MCAP magic at the end of the file".to_string() }
            }
            other => Stop::Corrupt { at, detail: other.to_string() },
        }
    }
}

/// A schema as defined in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
struct SchemaDef {
    name: String,
    encoding: String,
    data: Vec<u8>,
}

/// A channel as defined in the file (for checking redefinitions).
#[derive(Debug, Clone, PartialEq, Eq)]
struct ChannelDef {
    schema_id: u16,
    topic: String,
    message_encoding: String,
    metadata: BTreeMap<String, String>,
}

/// What the walker hands out.
enum Item {
    Header(parse::HeaderBody),
    Attachment(parse::AttachmentBody),
    Metadata(parse::MetadataBody),
    Message {
        /// Index into `Walker::channels`.
        channel: usize,
        header: MessageBody,
        at: u64,
    },
}

/// Links schemas, channels and messages as the scanner finds them, and checks them.
struct Walker {
    scanner: Scanner,
    schemas: HashMap<u16, SchemaDef>,
    channel_defs: HashMap<u16, (usize, ChannelDef)>,
    channels: Vec<ChannelInfo>,
    seen_header: bool,
    messages: u64,
    log_time_range: Option<(u64, u64)>,
    in_order: bool,
    statistics_count: Option<u64>,
}

impl Walker {
    fn new(input: Box<dyn Read + Send>, file_len: u64) -> Self {
        Self {
            scanner: Scanner::new(input, file_len),
            schemas: HashMap::new(),
            channel_defs: HashMap::new(),
            channels: Vec::new(),
            seen_header: false,
            messages: 0,
            log_time_range: None,
            in_order: true,
            statistics_count: None,
        }
    }

    /// Turns a stop into the file's end, or the read error (with its offset).
    fn end_of(&self, stop: Stop) -> Result<TraceEnd, (u64, io::Error)> {
        let after_messages = self.messages;
        Ok(match stop {
            Stop::Complete => TraceEnd::Complete,
            Stop::Truncated { at } => TraceEnd::Truncated { at_byte: at, after_messages },
            Stop::Corrupt { at, detail } => TraceEnd::Corrupt { at_byte: at, after_messages, detail },
            Stop::Io { at, source } => return Err((at, source)),
        })
    }

    /// The data of the message [`next_item`](Self::next_item) returned last.
    fn message_data(&self) -> &[u8] {
        parse::message_data(&self.scanner.body)
    }

    fn next_item(&mut self) -> Result<Option<Item>, Stop> {
        let (channel, header, at) = loop {
            let (opcode, loc) = match self.scanner.next() {
                Ok(next) => next,
                Err(Stop::Complete) => return self.check_statistics().map(|()| None),
                Err(stop) => return Err(stop),
            };
            let body = &self.scanner.body;
            let corrupt = |detail: String| Stop::Corrupt { at: loc.at(), detail: format!("{loc}{detail}") };
            let bad_body = |e: BodyError| corrupt(e.to_string());
            if !self.seen_header {
                if opcode != op::HEADER || loc.in_chunk() {
                    return Err(corrupt(format!("the first record is opcode {opcode:#04x}, not a header")));
                }
                self.seen_header = true;
                return parse::header(body).map(|h| Some(Item::Header(h))).map_err(bad_body);
            }
            match opcode {
                op::SCHEMA => {
                    let s = parse::schema(body).map_err(bad_body)?;
                    if s.id == 0 {
                        return Err(corrupt("schema with id 0".to_string()));
                    }
                    let def = SchemaDef { name: s.name, encoding: s.encoding, data: s.data };
                    match self.schemas.get(&s.id) {
                        Some(old) if *old != def => {
                            return Err(corrupt(format!("schema {} redefined differently", s.id)));
                        }
                        Some(_) => {}
                        None => {
                            self.schemas.insert(s.id, def);
                        }
                    }
                }
                op::CHANNEL => {
                    let c = parse::channel(body).map_err(bad_body)?;
                    let schema = match c.schema_id {
                        0 => None,
                        id => match self.schemas.get(&id) {
                            Some(s) => Some(s),
                            None => {
                                return Err(corrupt(format!(
                                    "channel {:?} refers to schema {id}, which is not defined before it",
                                    c.topic
                                )));
                            }
                        },
                    };
                    let def = ChannelDef {
                        schema_id: c.schema_id,
                        topic: c.topic,
                        message_encoding: c.message_encoding,
                        metadata: c.metadata,
                    };
                    match self.channel_defs.get(&c.id) {
                        Some((_, old)) if *old != def => {
                            return Err(corrupt(format!("channel {} redefined differently", c.id)));
                        }
                        Some(_) => {}
                        None => {
                            let info = ChannelInfo {
                                id: c.id,
                                name: def.topic.clone(),
                                topic: Topic::from_channel(&def.topic),
                                message_encoding: def.message_encoding.clone(),
                                schema_name: schema.map(|s| s.name.clone()).unwrap_or_default(),
                                schema_encoding: schema.map(|s| s.encoding.clone()).unwrap_or_default(),
                                metadata: def.metadata.clone(),
                                message_count: 0,
                            };
                            self.channels.push(info);
                            self.channel_defs.insert(c.id, (self.channels.len() - 1, def));
                        }
                    }
                }
                op::MESSAGE => {
                    let m = parse::message(body).map_err(bad_body)?;
                    let Some(&(index, _)) = self.channel_defs.get(&m.channel_id) else {
                        return Err(corrupt(format!(
                            "message on channel {}, which is not defined",
                            m.channel_id
                        )));
                    };
                    self.messages += 1;
                    self.channels[index].message_count += 1;
                    self.log_time_range = Some(match self.log_time_range {
                        None => (m.log_time, m.log_time),
                        Some((first, last)) => {
                            if m.log_time < last {
                                self.in_order = false;
                            }
                            (first.min(m.log_time), last.max(m.log_time))
                        }
                    });
                    break (index, m, loc.at());
                }
                op::ATTACHMENT if !loc.in_chunk() => {
                    return parse::attachment(body).map(|a| Some(Item::Attachment(a))).map_err(bad_body);
                }
                op::METADATA if !loc.in_chunk() => {
                    return parse::metadata(body).map(|m| Some(Item::Metadata(m))).map_err(bad_body);
                }
                op::STATISTICS if !loc.in_chunk() => {
                    self.statistics_count = Some(parse::statistics_message_count(body).map_err(bad_body)?);
                }
                // Footer, data end, indexes, summary offsets, private records.
                _ => {}
            }
        };
        Ok(Some(Item::Message { channel, header, at }))
    }

    /// A complete file whose statistics count other messages than it holds is corrupt.
    fn check_statistics(&self) -> Result<(), Stop> {
        match self.statistics_count {
            Some(count) if count != self.messages => Err(Stop::Corrupt {
                at: self.scanner.offset,
                detail: format!("the statistics count {count} messages, the file holds {}", self.messages),
            }),
            _ => Ok(()),
        }
    }
}

/// Reads once, retrying when interrupted.
fn read_some(input: &mut dyn Read, buf: &mut [u8]) -> io::Result<usize> {
    loop {
        match input.read(buf) {
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            other => return other,
        }
    }
}

/// Reads until `buf` is full or the input ends; returns the bytes read.
fn read_full(input: &mut dyn Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match read_some(input, &mut buf[filled..])? {
            0 => break,
            n => filled += n,
        }
    }
    Ok(filled)
}
